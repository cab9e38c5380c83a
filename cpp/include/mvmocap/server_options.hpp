#pragma once
// The fusion server's options and statistics, shared by its engine (engine.hpp) and its UDP
// transport (server.hpp).
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "mvmocap/auth.hpp"
#include "mvmocap/fusion.hpp"
#include "mvmocap/profile.hpp"
#include "mvmocap/rig.hpp"

namespace mvmocap {

struct ServerOptions {
  std::string listen = "0.0.0.0:9750";  ///< HOST:PORT (port 0: any free port)
  /// None: every sensor's frame is the world frame. With a rig, only its sensors are fused
  /// (others are dropped and counted as unknown), from their `sources` where the rig gives one.
  std::optional<Rig> rig;
  /// Per-sensor keys (load_key_file). Non-empty: only sensors with a key are accepted, every
  /// datagram must carry a valid tag, and replays are dropped (docs/protocol.md). Empty: anyone.
  std::map<int, AuthKey> keys;
  /// None: a profile is learned online from the fused frames in which one person is seen (methods
  /// that need one fuse as 'state' until it is), and written to save_profile when one is given.
  std::optional<BodyProfile> profile;
  std::string save_profile;
  std::string model = "kinect_v2";      ///< built-in model name or a model JSON file
  FusionMethod method = FusionMethod::State;
  FuserOptions fuser;                   ///< sensor_positions are taken from the rig
  std::vector<std::string> outputs;     ///< "udp://HOST:PORT" or "HOST:PORT"
  /// Destinations that also get every accepted sensor datagram as it came (signed ones with their
  /// tag), besides the fused frames when they are outputs too: a viewer's raw views.
  std::vector<std::string> raw_outputs;
  std::string record;                   ///< recording file (raw and fused frames), empty: none
  double stats_interval_s = 0.0;        ///< 0: no periodic statistics
  bool stats_json = false;              ///< statistics as JSON lines instead of text
  /// Instants: one fused frame per instant of a regular grid (rate_hz), each sensor's bodies
  /// interpolated to it or predicted a bounded horizon. Groups: the frames captured within
  /// sync_window_ms of each other are fused together (sensors captured in lockstep).
  enum class FuseAt { Instants, Groups };
  FuseAt fuse_at = FuseAt::Instants;
  /// Instants: output rate; 0: the fastest sensor's, as measured (at most 60 Hz).
  double rate_hz = 0.0;
  /// Instants: an instant is fused this long after it (0: predicted to the present). Negative
  /// (kLatencyAuto, the default): as soon as every sending sensor's frame after it has come, or
  /// when that frame is overdue (the sensor's measured capture-to-arrival time + one of its frame
  /// intervals + 5 ms after the instant).
  static constexpr double kLatencyAuto = -1.0;
  double latency_ms = kLatencyAuto;
  double sync_window_ms = 12.0;         ///< groups: frames captured within this of each other are one group
  double max_wait_ms = 30.0;            ///< a group waits at most this long for a late sensor
  double sensor_timeout_s = 1.0;        ///< a silent sensor leaves fusion after this
  double association_distance_m = 0.5;  ///< bodies closer than this are one person
  double offset_window_s = 30.0;        ///< clock offsets: the span of the drift fit of the delays' lower envelope
  /// Sensors the server keeps state for; datagrams of further sensor ids are dropped and counted
  /// (a flood of made-up ids cannot grow the server without bound).
  int max_sensors = 64;
  /// Poll the socket without sleeping: lowest latency (no wake-up delay), one core kept busy.
  bool spin = false;
  /// Throws std::invalid_argument naming the bad option.
  void validate() const;
};

struct SensorStats {
  int sensor_id = 0;
  std::uint64_t received = 0, malformed = 0, duplicate = 0, out_of_order = 0, late = 0, rejected = 0;
  std::uint64_t unauthenticated = 0;  ///< unsigned although the server has keys
  std::uint64_t forged = 0;           ///< a tag that this sensor's key did not make
  std::uint64_t replayed = 0;         ///< validly signed but seen before or older than the stream
  std::uint64_t wrong_source = 0;     ///< from another address than the rig's source for it
  std::uint64_t dropouts = 0;  ///< times it went silent past the timeout
  std::uint64_t buffered = 0;  ///< fusing at instants: its frames held for interpolation (bounded)
  bool live = false;
  std::int64_t clock_offset_us = 0;  ///< server clock - sensor clock (incl. the minimum network delay)
  int protocol_version = 0;          ///< of its last datagram (1: no age at send, latency inside the offset)
  /// Pipeline latency (capture to send, its own clock; protocol version 2) of its last 1024
  /// frames; -1 when unknown (version 1, or no frame yet).
  double latency_p50_us = -1.0, latency_p99_us = -1.0;
  double drift_ppm = 0.0;            ///< its clock against the server's (positive: it runs slow); 0 until fitted
  std::uint64_t clock_steps = 0;     ///< steps of its clock found (the offset estimated anew)
  std::uint64_t clock_suspect = 0;   ///< frames far later than its offset allows, held out of fusion
};

struct ServerStats {
  std::vector<SensorStats> sensors;
  std::uint64_t malformed_unattributed = 0;  ///< bad datagrams whose sensor id could not be read
  std::uint64_t over_sensor_limit = 0;       ///< datagrams of sensors past max_sensors
  std::uint64_t unknown_sensor = 0;          ///< datagrams of sensor ids outside the rig / key file
  std::uint64_t recorded_bytes = 0;          ///< whole records in the recording file
  std::string recording_error;               ///< why recording stopped (fusion goes on), or empty
  std::uint64_t fused_frames = 0, fused_bodies = 0;
  double latency_p50_us = 0.0, latency_p99_us = 0.0, latency_max_us = 0.0;  ///< last contributing datagram in -> fused out
  /// The body profile: "given" (--profile), "learning" (learned online, not steady yet) or "learned".
  std::string profile = "given";
  int profile_bones_steady = 0;  ///< learning: the bones whose estimate is steady
  std::string to_json() const;
  /// The statistics back from to_json()'s text (a child process's "stats {...}" lines);
  /// std::invalid_argument for anything else.
  static ServerStats from_json(const std::string& text);
  std::string to_text() const;
};

}  // namespace mvmocap
