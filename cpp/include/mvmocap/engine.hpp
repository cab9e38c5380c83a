#pragma once
// The server's engine: everything between a sensor's datagram and the fused frames, with no socket
// and no clock of its own (docs/server.md). It is given each datagram with its arrival time and
// source, and says what to forward, send and record; mvmocap::Server is the UDP transport around it.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mvmocap/protocol.hpp"
#include "mvmocap/server_options.hpp"

namespace mvmocap {

/// Where a datagram came from: an IPv4 or IPv6 address and a port, as the rig's "source" pins it.
struct SourceAddress {
  int family = 0;  ///< 0: unknown (matches no pin), 4 or 6; an IPv4-mapped IPv6 address is IPv4
  std::uint8_t bytes[16] = {};
  std::uint16_t port = 0;  ///< 0 in a pin: any port

  /// "IP", "IP:PORT", "[IPv6]" or "[IPv6]:PORT", numeric. std::invalid_argument otherwise.
  static SourceAddress parse(const std::string& text);
  /// Whether a datagram from `from` satisfies this pin (same address; same port unless 0).
  bool matches(const SourceAddress& from) const;
  std::string to_string() const;
};

/// What one call of the engine asks its transport to do, in this order: forward and record the
/// datagram it was given (when accepted), then send and record each fused frame.
struct EngineOutput {
  bool accepted = false;  ///< the datagram was taken: send it to the raw outputs, record it
  struct Fused {
    Frame frame;                          ///< the fused people (sensor id protocol::kFusedSensorId)
    std::vector<std::uint8_t> datagram;   ///< its encoding: send it to the outputs, record it
    std::int64_t last_arrival_us = 0;     ///< arrival of the last datagram fused into it (latency)
  };
  std::vector<Fused> fused;
  std::vector<std::string> log;  ///< lines for the operator (the first of each kind of drop, joins, ...)
};

class Engine {
 public:
  /// Checks the options (std::invalid_argument naming the bad one). `wall_minus_server_us`: the
  /// wall clock minus the clock of the arrival times, added to the fused frames' timestamps.
  explicit Engine(ServerOptions options, std::int64_t wall_minus_server_us = 0);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// A datagram as received at now_us (the server's clock) from `source`. The result is valid
  /// until the next call.
  const EngineOutput& receive(const std::uint8_t* data, std::size_t size, std::int64_t now_us,
                              const SourceAddress& source = {});
  /// Emits the groups whose wait is over, lets silent sensors go and forgets old people.
  const EngineOutput& tick(std::int64_t now_us);
  /// Emits every group still open.
  const EngineOutput& flush(std::int64_t now_us);
  /// The earliest time tick() has a group to emit (INT64_MAX: none waits).
  std::int64_t next_deadline() const;
  /// The sensors' and the engine's counters (recording and latency are the transport's).
  ServerStats stats() const;
  const ServerOptions& options() const;
  /// What the options imply that an operator should know (a rig sensor without a key, ...).
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One sensor's single-body frames brought to given instants by the engine's own rule for fusion at
/// instants (docs/method.md, "Bodies at an output instant"), for fusing arrays offline as the
/// server fuses streams: per instant the body taken as it is (a frame within 1 ms), interpolated
/// between the frames around it, predicted past the newest one for at most one frame interval,
/// or none.
struct BodiesAtInstants {
  enum Kind : std::uint8_t { None = 0, Measured = 1, Predicted = 2 };
  std::vector<double> positions;     ///< instants x joints x 3 (0 where NotTracked or none)
  std::vector<std::uint8_t> states;  ///< instants x joints
  std::vector<std::uint8_t> kind;    ///< per instant
};
/// capture_us: the frames' capture instants, increasing; positions frames x joints x 3; states
/// frames x joints; instants_us non-decreasing. std::invalid_argument naming what is wrong.
BodiesAtInstants bodies_at_instants(const std::vector<std::int64_t>& capture_us, const std::vector<double>& positions,
                                    const std::vector<std::uint8_t>& states, int joints,
                                    const std::vector<std::int64_t>& instants_us);

}  // namespace mvmocap
