#pragma once
// A tiny RAII UDP endpoint (POSIX sockets, IPv4) for the link backend: one socket, one datagram
// per control cycle, no middleware. It binds to 127.0.0.1 by default, or to an explicitly given
// IPv4 address; the caller is responsible for that address being loopback or an interface of a
// test network namespace. The wildcard 0.0.0.0, broadcast and multicast are refused, and only
// numeric addresses are accepted (no name resolution).
//
// Construction throws std::runtime_error naming address:port and strerror. In the cycle,
// send_to() and receive() never throw and never block beyond their timeout: they return a
// UdpResult. The socket is non-blocking; receive() waits with poll (ppoll on Linux, for
// sub-millisecond timeouts).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace consensus::plant {

/// An IPv4 address and port, in host byte order (resolved once, outside the cycle).
struct UdpAddress {
  std::uint32_t ip = 0;    ///< e.g. 0x7F000001 for 127.0.0.1
  std::uint16_t port = 0;  ///< 0 only for "any port" when binding

  /// Parses a dotted quad ("127.0.0.1"); throws std::invalid_argument otherwise.
  static UdpAddress parse(const std::string& ip, std::uint16_t port);
  static UdpAddress loopback(std::uint16_t port) { return {0x7F000001u, port}; }
  /// Parses "a.b.c.d:port" with a port in 1..65535; nothing for anything else.
  static std::optional<UdpAddress> parse_endpoint(const std::string& text);
  /// "a.b.c.d:port".
  std::string to_string() const;
  bool operator==(const UdpAddress& other) const { return ip == other.ip && port == other.port; }
  bool operator!=(const UdpAddress& other) const { return !(*this == other); }
};

enum class UdpStatus : std::uint8_t {
  Ok,
  Timeout,     ///< receive: nothing arrived within the timeout
  Truncated,   ///< receive: the datagram was larger than the buffer (its tail is lost)
  WouldBlock,  ///< send: the socket buffer is full (the datagram was not sent)
  Error,       ///< a socket error; UdpResult::error holds errno
};
const char* to_string(UdpStatus status) noexcept;

struct UdpResult {
  UdpStatus status = UdpStatus::Ok;
  std::size_t size = 0;  ///< bytes sent / received (Truncated: the datagram's full size)
  int error = 0;         ///< errno when status == Error
  bool ok() const { return status == UdpStatus::Ok; }
  /// "ok", "timeout", or "error: <strerror>" (allocates: not for the hot path's good case).
  std::string message() const;
};

class UdpEndpoint {
 public:
  /// Binds a UDP socket to `local` (port 0: an ephemeral port, see local()). Throws
  /// std::runtime_error for 0.0.0.0, broadcast, multicast, or when socket()/bind() fail.
  explicit UdpEndpoint(const UdpAddress& local = UdpAddress::loopback(0));
  /// The same with a dotted-quad address.
  UdpEndpoint(const std::string& ip, std::uint16_t port);
  ~UdpEndpoint();
  UdpEndpoint(const UdpEndpoint&) = delete;
  UdpEndpoint& operator=(const UdpEndpoint&) = delete;
  UdpEndpoint(UdpEndpoint&& other) noexcept;
  UdpEndpoint& operator=(UdpEndpoint&& other) noexcept;

  /// The bound address, with the actual port (the ephemeral one when 0 was asked for).
  const UdpAddress& local() const { return local_; }
  std::uint16_t port() const { return local_.port; }
  int native_handle() const { return fd_; }

  /// Sends one datagram to `peer`. Never blocks.
  UdpResult send_to(const UdpAddress& peer, const std::uint8_t* data, std::size_t size) noexcept;
  /// Waits at most `timeout` (<= 0: just looks) for one datagram and copies it to buffer; the
  /// sender's address goes to *from when given. Retries after EINTR within the same deadline.
  UdpResult receive(std::uint8_t* buffer, std::size_t capacity, std::chrono::nanoseconds timeout,
                    UdpAddress* from = nullptr) noexcept;

 private:
  void close() noexcept;
  int fd_ = -1;
  UdpAddress local_;
};

}  // namespace consensus::plant
