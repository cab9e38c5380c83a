#pragma once
// Admission: which datagrams are taken. The allowlist (the rig's sensors; with keys, only keyed
// ones), the sensor limit, the rig's source pins, the HMAC tag, the joint count, and the sequence
// and replay window. Every drop is counted by its reason; the first of each kind is logged.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "mvmocap/engine.hpp"
#include "server/sensor_models.hpp"
#include "server/sensors.hpp"

namespace mvmocap::detail {

class Admission {
 public:
  /// Reads the rig's source pins (std::invalid_argument for one that is no address).
  Admission(const ServerOptions& options, const SensorModels& models);

  /// A datagram that did not decode: counted for its sensor when its header names a known one.
  void malformed(const std::uint8_t* data, std::size_t size, SensorTable& sensors, EngineCounters& counters) const;

  struct Admitted {
    SensorState* sensor = nullptr;  ///< null: dropped
    bool fresh = false;             ///< the sensor's first datagram
  };
  /// The sender checks of a decoded datagram, before its sequence: allowlist, sensor limit,
  /// source pin, tag, joint count. Keeps state for a sensor from its first allowed datagram.
  Admitted admit(const Frame& frame, const std::uint8_t* data, std::size_t size, const SourceAddress& from,
                 SensorTable& sensors, EngineCounters& counters, std::vector<std::string>& log) const;
  /// A sensor starts a new stream (its first frame, or back after a timeout): without keys its
  /// sequence starts again; with keys the replay window outlives a dropout.
  void new_stream(SensorState& s) const;
  /// The sequence window: duplicates are dropped, reordering is counted; with keys, a signed
  /// datagram seen before, or older than the stream in both sequence and time, is a replay.
  bool in_sequence(SensorState& s, const Frame& frame, std::vector<std::string>& log) const;

  bool strict() const { return strict_; }

 private:
  const ServerOptions& options_;
  const SensorModels& models_;  // each sensor's joint count
  bool strict_;  // keys given: signed datagrams only, strict replay window
  std::map<int, SourceAddress> sources_;
  bool allowed(int id) const;
};

}  // namespace mvmocap::detail
