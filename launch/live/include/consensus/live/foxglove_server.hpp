#pragma once
// The live view (docs/recording.md, "Live view"): a Foxglove WebSocket server
// (foxglove/ws-protocol, subprotocol foxglove.websocket.v1) that serves the recording's channels
// as they are recorded. Each client has a bounded queue: a client that reads slower than the
// run loses its oldest messages, and is told so by a status message, but never holds up the
// thread that publishes. A client that keeps up is not made to lose a burst of messages.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "consensus/recording/run_recorder.hpp"

namespace consensus::live {

struct ServerOptions {
  std::string address = "127.0.0.1";  ///< IPv4 address to listen on; loopback unless given
  std::uint16_t port = 8765;          ///< 0: any free port (port() says which)
  std::string name = "consensus";     ///< serverInfo's name
  /// Messages queued per client before the oldest are dropped, once the client is behind (a
  /// write to it has waited 100 ms: its socket's buffers are full).
  std::size_t queue_limit = 4096;
  /// Messages queued per client that keeps up: the launcher publishes the rows it follows in
  /// bursts (64 per agent's flush, more when it was descheduled), which a client that reads
  /// everything takes a moment to be sent; beyond this the oldest go all the same.
  std::size_t burst_limit = 65536;
};

/// "ADDR:PORT", "ADDR" or ":PORT" onto `options` (strict IPv4, port 0..65535); throws
/// std::invalid_argument naming what is wrong.
void parse_listen_address(const std::string& text, ServerOptions& options);

class FoxgloveServer : public recording::LiveSink {
 public:
  /// Listens at once (throws std::runtime_error "cannot serve the live view on ADDR:PORT: ...")
  /// and serves from a thread of its own until destroyed.
  FoxgloveServer(ServerOptions options, std::vector<recording::ChannelSpec> channels);
  ~FoxgloveServer() override;
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;

  std::uint16_t port() const;
  void publish(const recording::ChannelSpec& channel, std::uint64_t log_time,
               std::string_view json) override;
  void time(std::uint64_t log_time) override;
  /// A status message to every client (level 0 info, 1 warning, 2 error), e.g. the run's end.
  void status(int level, const std::string& message);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace consensus::live
