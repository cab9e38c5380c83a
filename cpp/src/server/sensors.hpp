#pragma once
// What the engine keeps per sensor: its counters, its sequence window and its clock offset.
#include <array>
#include <cstdint>
#include <map>

#include "mvmocap/server_options.hpp"
#include "server/clock.hpp"

namespace mvmocap::detail {

struct SensorState {
  SensorStats stats;
  SensorClock clock;
  std::array<std::uint32_t, 1024> ages{};  // the last frames' age at send (version 2), a ring
  std::size_t age_count = 0;               // ages written in all (the ring holds the last 1024)
  bool said_v1 = false, said_backwards = false, said_drift = false, said_fast = false;
  std::int64_t last_timestamp = 0;         // of its newest frame in sequence (timestamps going backwards)
  std::uint64_t steps_said = 0;
  std::int64_t last_arrival = 0;
  std::int64_t newest_timestamp = 0;  // of the stream's accepted frames (replay window)
  bool has_sequence = false;
  std::uint32_t max_sequence = 0;
  std::uint64_t seen = 0;  // bit i: max_sequence - i was received
};

using SensorTable = std::map<int, SensorState>;  // by sensor id

/// The engine's own counters (datagrams that no sensor's state is kept for).
struct EngineCounters {
  std::uint64_t malformed_unattributed = 0, over_sensor_limit = 0, unknown_sensor = 0;
};

}  // namespace mvmocap::detail
