#pragma once
// What the engine keeps per sensor: its counters, its sequence window and its clock offset.
#include <cstdint>
#include <map>

#include "mvmocap/server_options.hpp"
#include "server/clock.hpp"

namespace mvmocap::detail {

struct SensorState {
  SensorStats stats;
  OffsetEstimator offset;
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
