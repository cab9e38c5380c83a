#pragma once
// The integration server (paper section 4.1) as a UDP service: a thin transport around the engine
// (engine.hpp) that receives the sensors' datagrams, sends the fused frames to the outputs and
// records both (docs/server.md).
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "mvmocap/engine.hpp"
#include "mvmocap/protocol.hpp"
#include "mvmocap/server_options.hpp"

namespace mvmocap {

class Server {
 public:
  /// Binds the sockets and opens the recording; throws std::invalid_argument / IoError /
  /// std::runtime_error with the reason.
  explicit Server(ServerOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// The bound address, e.g. "127.0.0.1:9750".
  std::string address() const;
  /// Serves until `stop` becomes true (checked at least every 100 ms and after a signal), then
  /// emits what is pending and closes the recording. Statistics (stats_interval_s) and the
  /// engine's log lines go to the log sink.
  void run(const std::atomic<bool>& stop);
  /// Called with every fused frame, after it is sent (from the thread that runs the server).
  void on_fused(std::function<void(const Frame&)> callback);
  /// Where log lines go (default: stderr, prefixed "mvmocap-server: "); called from run()'s thread.
  void on_log(std::function<void(const std::string&)> sink);
  /// The engine's counters with the recording's and the latency's; safe from any thread.
  ServerStats stats() const;
  /// Monotonic clock in microseconds, the server's clock.
  static std::int64_t now_us();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mvmocap
