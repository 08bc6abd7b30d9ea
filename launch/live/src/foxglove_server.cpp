#include "consensus/live/foxglove_server.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "consensus/net/ipv4.hpp"

using consensus::net::parse_ipv4;

namespace consensus::live {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = net::ip::tcp;

namespace {
constexpr const char* kSubprotocol = "foxglove.websocket.v1";
// Binary opcodes of server messages (github.com/foxglove/ws-protocol/blob/main/docs/spec.md).
constexpr std::uint8_t kMessageData = 0x01;
constexpr std::uint8_t kTime = 0x02;
/// A client that keeps losing messages hears of it at most this often.
constexpr auto kDropReportInterval = std::chrono::seconds(1);
/// A write to a client that has waited this long: its socket's buffers are full, the client
/// takes less than it is sent (one that reads on takes a frame within microseconds).
constexpr auto kClientBehind = std::chrono::milliseconds(100);
constexpr int kSendBuffer = 64 * 1024;  // [bytes]

template <class T>
void put(std::string& out, T value) {
  static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the protocol is little-endian");
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

std::string status_json(int level, const std::string& message, const std::string& id = "") {
  nlohmann::json j = {{"op", "status"}, {"level", level}, {"message", message}};
  if (!id.empty()) j["id"] = id;
  return j.dump();
}

struct Frame {
  bool text = false;
  bool droppable = true;  ///< data and time; never the protocol's own messages
  std::string bytes;
  bool drop_report = false;  ///< a status whose text is made when it is sent (the count then)
};
}  // namespace

void parse_listen_address(const std::string& text, ServerOptions& options) {
  const std::size_t colon = text.rfind(':');
  const std::string address = colon == std::string::npos ? text : text.substr(0, colon);
  if (!address.empty()) {
    if (!parse_ipv4(address))
      throw std::invalid_argument("--live " + text + ": '" + address + "' is not an IPv4 address");
    options.address = address;
  }
  if (colon != std::string::npos) {
    const std::string port = text.substr(colon + 1);
    char* end = nullptr;
    const long value = port.empty() ? -1 : std::strtol(port.c_str(), &end, 10);
    if (port.empty() || *end != '\0' || value < 0 || value > 65535)
      throw std::invalid_argument("--live " + text + ": '" + port + "' is not a port (0..65535)");
    options.port = std::uint16_t(value);
  }
}

struct FoxgloveServer::State {
  ServerOptions options;
  std::vector<recording::ChannelSpec> channels;
  std::string server_info, advertise;
  net::io_context io;
  tcp::acceptor acceptor{io};
  std::uint16_t port = 0;
  std::thread thread;

  struct Session : std::enable_shared_from_this<Session> {
    Session(tcp::socket socket, State& state) : ws(std::move(socket)), state(state) {}
    websocket::stream<tcp::socket> ws;
    beast::flat_buffer buffer;
    http::request<http::string_body> request;
    State& state;
    Frame current;  ///< being written (io thread only)
    // Guarded by state.mutex.
    std::deque<Frame> queue;
    std::map<std::uint32_t, std::uint16_t> subscriptions;  ///< subscription id -> channel
    bool open = false, writing = false, kick_posted = false, report_queued = false;
    std::uint64_t dropped = 0, dropped_reported = 0;
    /// Of `dropped`, those lost while the client kept up (beyond burst_limit).
    std::uint64_t dropped_keeping_up = 0, dropped_keeping_up_reported = 0;
    std::chrono::steady_clock::time_point last_report{}, write_started{};

    /// Queues `frame` (state.mutex held), dropping the oldest droppable frame when full: at
    /// queue_limit for a client that is behind, at burst_limit for one that keeps up.
    void enqueue(Frame frame) {
      const auto now = std::chrono::steady_clock::now();
      const bool behind = writing && now - write_started >= kClientBehind;
      if (frame.droppable && queue.size() >= state.options.queue_limit &&
          (behind || queue.size() >= state.options.burst_limit)) {
        for (auto it = queue.begin(); it != queue.end(); ++it)
          if (it->droppable) {
            queue.erase(it);
            ++dropped;
            if (!behind) ++dropped_keeping_up;
            break;
          }
      }
      queue.push_back(std::move(frame));
      if (dropped > dropped_reported && !report_queued &&
          now - last_report >= kDropReportInterval) {
        queue.push_back({true, false, "", true});
        report_queued = true;
      }
      if (!writing && !kick_posted && open) {
        kick_posted = true;
        net::post(state.io, [self = shared_from_this()] { self->kick(); });
      }
    }

    void start() {
      http::async_read(ws.next_layer(), buffer, request,
                       [self = shared_from_this()](beast::error_code ec, std::size_t) {
                         if (!ec) self->on_request();
                       });
    }

    void on_request() {
      const std::string offered(request[http::field::sec_websocket_protocol]);
      if (!websocket::is_upgrade(request) || offered.find(kSubprotocol) == std::string::npos) {
        http::response<http::string_body> refusal{http::status::bad_request, request.version()};
        refusal.set(http::field::content_type, "text/plain");
        refusal.body() = "this is a Foxglove WebSocket server: use subprotocol " +
                         std::string(kSubprotocol) + "\n";
        refusal.prepare_payload();
        beast::error_code ignored;
        http::write(ws.next_layer(), refusal, ignored);
        ws.next_layer().close(ignored);
        return;
      }
      ws.set_option(websocket::stream_base::decorator([](websocket::response_type& response) {
        response.set(http::field::sec_websocket_protocol, kSubprotocol);
        response.set(http::field::server, "consensus-launch");
      }));
      ws.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
        if (ec) return;
        {
          std::lock_guard<std::mutex> lock(self->state.mutex);
          self->open = true;
          self->queue.push_front({true, false, self->state.advertise});
          self->queue.push_front({true, false, self->state.server_info});
          self->state.sessions.push_back(self);
        }
        self->buffer.clear();
        self->kick();
        self->read();
      });
    }

    void read() {
      ws.async_read(buffer, [self = shared_from_this()](beast::error_code ec, std::size_t) {
        if (ec) return self->close();
        const std::string text = beast::buffers_to_string(self->buffer.data());
        self->buffer.consume(self->buffer.size());
        if (self->ws.got_text()) self->handle(text);
        self->read();
      });
    }

    /// A client message: subscribe or unsubscribe; anything else is answered with a status.
    void handle(const std::string& text) {
      std::lock_guard<std::mutex> lock(state.mutex);
      nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
      const std::string op = j.is_object() && j.contains("op") && j["op"].is_string()
                                 ? j["op"].get<std::string>()
                                 : "";
      if (op == "subscribe" && j.contains("subscriptions") && j["subscriptions"].is_array()) {
        for (const auto& s : j["subscriptions"]) {
          if (!s.is_object() || !s.contains("id") || !s.contains("channelId") ||
              !s["id"].is_number_unsigned() || !s["channelId"].is_number_unsigned()) {
            enqueue({true, false, status_json(2, "a subscription needs an id and a channelId")});
            continue;
          }
          const auto channel = s["channelId"].get<std::uint64_t>();
          if (channel == 0 || channel > state.channels.size()) {
            enqueue({true, false,
                     status_json(1, "no channel " + std::to_string(channel) + " to subscribe to")});
            continue;
          }
          subscriptions[s["id"].get<std::uint32_t>()] = std::uint16_t(channel);
        }
      } else if (op == "unsubscribe" && j.contains("subscriptionIds") &&
                 j["subscriptionIds"].is_array()) {
        for (const auto& id : j["subscriptionIds"])
          if (id.is_number_unsigned()) subscriptions.erase(id.get<std::uint32_t>());
      } else {
        enqueue({true, false,
                 status_json(1, "not served here: " + (op.empty() ? text.substr(0, 80) : op))});
      }
    }

    /// Writes the next queued frame unless one is being written (io thread).
    void kick() {
      {
        std::lock_guard<std::mutex> lock(state.mutex);
        kick_posted = false;
        if (writing || queue.empty() || !open) return;
        current = std::move(queue.front());
        queue.pop_front();
        writing = true;
        write_started = std::chrono::steady_clock::now();
        if (current.drop_report) {  // what was lost until now, not when it was queued
          // Named by the cause of the drops since the last report.
          const bool client_behind =
              dropped - dropped_reported > dropped_keeping_up - dropped_keeping_up_reported;
          current.bytes = status_json(
              1,
              "dropped " + std::to_string(dropped) + " messages so far: " +
                  (client_behind
                       ? "this client reads slower than the run (the oldest go first; " +
                             std::to_string(state.options.queue_limit) +
                             " queued per client that is behind)"
                       : "the run published faster than they could be sent to this client "
                         "(the oldest go first; " +
                             std::to_string(state.options.burst_limit) + " queued per client)"),
              "dropped-messages");
          dropped_reported = dropped;
          dropped_keeping_up_reported = dropped_keeping_up;
          report_queued = false;
          last_report = std::chrono::steady_clock::now();
        }
      }
      ws.text(current.text);
      ws.async_write(net::buffer(current.bytes),
                     [self = shared_from_this()](beast::error_code ec, std::size_t) {
                       {
                         std::lock_guard<std::mutex> lock(self->state.mutex);
                         self->writing = false;
                       }
                       if (ec) return self->close();
                       self->kick();
                     });
    }

    void close() {
      std::lock_guard<std::mutex> lock(state.mutex);
      open = false;
      queue.clear();
      auto& all = state.sessions;
      for (auto it = all.begin(); it != all.end(); ++it)
        if (it->get() == this) {
          all.erase(it);
          break;
        }
    }
  };

  std::mutex mutex;
  std::vector<std::shared_ptr<Session>> sessions;

  void accept() {
    acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
      if (ec) return;  // the acceptor closed: the server is going
      // A small send buffer: a client that stops reading fills it quickly, so its own queue
      // (and the drops it is told about) take over instead of seconds of stale data in the
      // kernel.
      beast::error_code ignored;
      socket.set_option(net::socket_base::send_buffer_size(kSendBuffer), ignored);
      socket.set_option(tcp::no_delay(true), ignored);
      std::make_shared<Session>(std::move(socket), *this)->start();
      accept();
    });
  }
};

FoxgloveServer::FoxgloveServer(ServerOptions options, std::vector<recording::ChannelSpec> channels)
    : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.options = std::move(options);
  s.channels = std::move(channels);
  s.server_info = nlohmann::json{{"op", "serverInfo"},
                                 {"name", s.options.name},
                                 {"capabilities", {"time"}},
                                 {"supportedEncodings", nlohmann::json::array()},
                                 {"metadata", nlohmann::json::object()}}
                      .dump();
  nlohmann::json list = nlohmann::json::array();
  for (const recording::ChannelSpec& c : s.channels)
    list.push_back({{"id", c.id},
                    {"topic", c.topic},
                    {"encoding", "json"},
                    {"schemaName", c.schema_name},
                    {"schema", c.schema},
                    {"schemaEncoding", "jsonschema"}});
  s.advertise = nlohmann::json{{"op", "advertise"}, {"channels", list}}.dump();
  const std::string where = s.options.address + ":" + std::to_string(s.options.port);
  try {
    const tcp::endpoint endpoint(net::ip::make_address_v4(s.options.address), s.options.port);
    s.acceptor.open(endpoint.protocol());
    s.acceptor.set_option(net::socket_base::reuse_address(true));
    s.acceptor.bind(endpoint);
    s.acceptor.listen();
    s.port = s.acceptor.local_endpoint().port();
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot serve the live view on " + where + ": " + e.what());
  }
  s.accept();
  s.thread = std::thread([&s] { s.io.run(); });
}

FoxgloveServer::~FoxgloveServer() {
  State& s = *state_;
  // Pending writes end with the sockets: a stuck client cannot hold the launcher up.
  s.io.stop();
  if (s.thread.joinable()) s.thread.join();
  beast::error_code ignored;
  s.acceptor.close(ignored);
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const auto& session : s.sessions) session->ws.next_layer().close(ignored);
  s.sessions.clear();
}

std::uint16_t FoxgloveServer::port() const { return state_->port; }

void FoxgloveServer::publish(const recording::ChannelSpec& channel, std::uint64_t log_time,
                             std::string_view json) {
  State& s = *state_;
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const auto& session : s.sessions)
    for (const auto& [subscription, subscribed] : session->subscriptions)
      if (subscribed == channel.id) {
        Frame frame;
        frame.bytes.reserve(13 + json.size());
        put<std::uint8_t>(frame.bytes, kMessageData);
        put<std::uint32_t>(frame.bytes, subscription);
        put<std::uint64_t>(frame.bytes, log_time);
        frame.bytes.append(json);
        session->enqueue(std::move(frame));
      }
}

void FoxgloveServer::time(std::uint64_t log_time) {
  State& s = *state_;
  std::string bytes;
  put<std::uint8_t>(bytes, kTime);
  put<std::uint64_t>(bytes, log_time);
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const auto& session : s.sessions) session->enqueue({false, true, bytes});
}

void FoxgloveServer::status(int level, const std::string& message) {
  State& s = *state_;
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const auto& session : s.sessions)
    session->enqueue({true, false, status_json(level, message)});
}

}  // namespace consensus::live
