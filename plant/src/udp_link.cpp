#include "consensus/plant/udp_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "consensus/net/ipv4.hpp"

namespace consensus::plant {
namespace {

sockaddr_in to_sockaddr(const UdpAddress& address) {
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(address.ip);
  sa.sin_port = htons(address.port);
  return sa;
}

UdpAddress from_sockaddr(const sockaddr_in& sa) {
  return UdpAddress{ntohl(sa.sin_addr.s_addr), ntohs(sa.sin_port)};
}

[[noreturn]] void fail(const UdpAddress& address, const char* what, int error) {
  throw std::runtime_error("UdpEndpoint " + address.to_string() + ": " + what + ": " +
                           std::strerror(error));
}

// Waits for POLLIN at most `timeout`; returns > 0 ready, 0 timeout, < 0 error (errno set).
int wait_readable(int fd, std::chrono::nanoseconds timeout) {
  pollfd pfd{fd, POLLIN, 0};
  if (timeout.count() < 0) timeout = std::chrono::nanoseconds(0);
#ifdef __linux__
  timespec ts{};
  ts.tv_sec = time_t(timeout.count() / 1000000000);
  ts.tv_nsec = long(timeout.count() % 1000000000);
  return ::ppoll(&pfd, 1, &ts, nullptr);
#else
  // poll() counts milliseconds: round up so a short timeout still waits.
  const auto ms = std::chrono::ceil<std::chrono::milliseconds>(timeout).count();
  return ::poll(&pfd, 1, int(ms > 1000000 ? 1000000 : ms));
#endif
}

}  // namespace

UdpAddress UdpAddress::parse(const std::string& ip, std::uint16_t port) {
  in_addr addr{};
  if (::inet_pton(AF_INET, ip.c_str(), &addr) != 1)
    throw std::invalid_argument("UdpAddress: \"" + ip + "\" is not a dotted-quad IPv4 address");
  return UdpAddress{ntohl(addr.s_addr), port};
}

std::optional<UdpAddress> UdpAddress::parse_endpoint(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon + 1 >= text.size()) return std::nullopt;
  const std::string port_text = text.substr(colon + 1);
  if (port_text.find_first_not_of("0123456789") != std::string::npos || port_text.size() > 5)
    return std::nullopt;
  const unsigned long port = std::stoul(port_text);
  if (port < 1 || port > 65535) return std::nullopt;
  in_addr addr{};
  if (::inet_pton(AF_INET, text.substr(0, colon).c_str(), &addr) != 1) return std::nullopt;
  return UdpAddress{ntohl(addr.s_addr), std::uint16_t(port)};
}

std::string UdpAddress::to_string() const {
  return std::to_string((ip >> 24) & 0xFF) + "." + std::to_string((ip >> 16) & 0xFF) + "." +
         std::to_string((ip >> 8) & 0xFF) + "." + std::to_string(ip & 0xFF) + ":" +
         std::to_string(port);
}

const char* to_string(UdpStatus status) noexcept {
  switch (status) {
    case UdpStatus::Ok:
      return "ok";
    case UdpStatus::Timeout:
      return "timeout";
    case UdpStatus::Truncated:
      return "truncated";
    case UdpStatus::WouldBlock:
      return "would_block";
    case UdpStatus::Error:
      return "error";
  }
  return "unknown";
}

std::string UdpResult::message() const {
  if (status == UdpStatus::Error) return std::string("error: ") + std::strerror(error);
  return to_string(status);
}

UdpEndpoint::UdpEndpoint(const std::string& ip, std::uint16_t port)
    : UdpEndpoint(UdpAddress::parse(ip, port)) {}

UdpEndpoint::UdpEndpoint(const UdpAddress& local) : local_(local) {
  if (local.ip == 0)
    throw std::runtime_error("UdpEndpoint " + local.to_string() +
                             ": refusing the wildcard address 0.0.0.0 (it listens on every "
                             "interface); bind 127.0.0.1 or one explicit address");
  if (local.ip == 0xFFFFFFFFu || net::is_multicast(local.ip))
    throw std::runtime_error("UdpEndpoint " + local.to_string() +
                             ": refusing a broadcast or multicast address; the link is unicast");
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) fail(local, "socket()", errno);
  const int flags = ::fcntl(fd_, F_GETFL, 0);
  if (flags < 0 || ::fcntl(fd_, F_SETFL, flags | O_NONBLOCK) < 0) {
    const int error = errno;
    close();
    fail(local, "fcntl(O_NONBLOCK)", error);
  }
  const sockaddr_in sa = to_sockaddr(local);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) < 0) {
    const int error = errno;
    close();
    fail(local, "bind()", error);
  }
  sockaddr_in bound{};
  socklen_t length = sizeof bound;
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &length) < 0) {
    const int error = errno;
    close();
    fail(local, "getsockname()", error);
  }
  local_ = from_sockaddr(bound);
}

UdpEndpoint::~UdpEndpoint() { close(); }

UdpEndpoint::UdpEndpoint(UdpEndpoint&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), local_(other.local_) {}

UdpEndpoint& UdpEndpoint::operator=(UdpEndpoint&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = std::exchange(other.fd_, -1);
    local_ = other.local_;
  }
  return *this;
}

void UdpEndpoint::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

UdpResult UdpEndpoint::send_to(const UdpAddress& peer, const std::uint8_t* data,
                               std::size_t size) noexcept {
  if (fd_ < 0) return {UdpStatus::Error, 0, EBADF};
  if (peer.ip == 0 || peer.port == 0 || peer.ip == 0xFFFFFFFFu || net::is_multicast(peer.ip))
    return {UdpStatus::Error, 0, EINVAL};  // only unicast peers with a port
  const sockaddr_in sa = to_sockaddr(peer);
  for (;;) {
    const ssize_t sent = ::sendto(fd_, data, size, MSG_DONTWAIT | MSG_NOSIGNAL,
                                  reinterpret_cast<const sockaddr*>(&sa), sizeof sa);
    if (sent >= 0) return {UdpStatus::Ok, std::size_t(sent), 0};
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return {UdpStatus::WouldBlock, 0, errno};
    return {UdpStatus::Error, 0, errno};
  }
}

UdpResult UdpEndpoint::receive(std::uint8_t* buffer, std::size_t capacity,
                               std::chrono::nanoseconds timeout, UdpAddress* from) noexcept {
  if (fd_ < 0) return {UdpStatus::Error, 0, EBADF};
  using Clock = std::chrono::steady_clock;
  // A bound on the bound: no overflow of the deadline, and never a wait without end.
  timeout = std::min<std::chrono::nanoseconds>(timeout, std::chrono::hours(24));
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    sockaddr_in sa{};
    iovec iov{buffer, capacity};
    msghdr msg{};
    msg.msg_name = &sa;
    msg.msg_namelen = sizeof sa;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
#ifdef MSG_TRUNC
    const int recv_flags = MSG_DONTWAIT | MSG_TRUNC;  // Linux: returns the full datagram size
#else
    const int recv_flags = MSG_DONTWAIT;
#endif
    const ssize_t got = ::recvmsg(fd_, &msg, recv_flags);
    if (got >= 0) {
      if (from != nullptr) *from = from_sockaddr(sa);
      const bool truncated = (msg.msg_flags & MSG_TRUNC) != 0 || std::size_t(got) > capacity;
      return {truncated ? UdpStatus::Truncated : UdpStatus::Ok, std::size_t(got), 0};
    }
    if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
      return {UdpStatus::Error, 0, errno};
    // Nothing queued: wait for the rest of the time, then look once more.
    const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - Clock::now());
    if (left.count() <= 0) return {UdpStatus::Timeout, 0, 0};
    const int ready = wait_readable(fd_, left);
    if (ready < 0 && errno != EINTR) return {UdpStatus::Error, 0, errno};
    if (ready == 0) return {UdpStatus::Timeout, 0, 0};
  }
}

}  // namespace consensus::plant
