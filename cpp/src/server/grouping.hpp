#pragma once
// Frame grouping: the frames of the sensors captured together (within the sync window, on the
// server's clock) are one group; a group is complete when every live sensor has given its frame,
// and goes out at its deadline (max wait) if not. A frame captured before the last group that went
// out is late.
#include <cstdint>
#include <deque>
#include <map>
#include <vector>

#include "mvmocap/protocol.hpp"
#include "server/sensors.hpp"

namespace mvmocap::detail {

struct Slot {
  std::int64_t ref = 0;       // capture time on the server clock
  std::int64_t deadline = 0;  // emitted by then at the latest
  std::int64_t last_arrival = 0;
  std::map<int, Frame> frames;  // sensor id -> frame
};

class Grouper {
 public:
  Grouper(const ServerOptions& options, const SensorTable& sensors);

  /// A sensor's frame arrived at `now` (before it is placed): the start-up grace period runs from
  /// the first one.
  void arrived(std::int64_t now);
  /// Captured at or before the last group that went out (give or take half the sync window).
  bool late(std::int64_t capture) const;
  /// Puts the frame into the open group closest in capture time that this sensor has not filled;
  /// groups that are complete, or pushed out by a flood, are appended to `ready` in order. False
  /// when the flood made the frame late.
  bool place(int sensor, const Frame& frame, std::int64_t capture, std::int64_t now, std::vector<Slot>& ready);
  /// Appends to `ready` the groups whose deadline has passed or that are complete (and those before them).
  void due(std::int64_t now, std::vector<Slot>& ready);
  /// Appends every open group to `ready`.
  void flush(std::vector<Slot>& ready);
  std::int64_t next_deadline() const;
  /// The capture time of the latest group that went out.
  std::int64_t last_emitted() const { return last_emitted_ref_; }

 private:
  const SensorTable& sensors_;
  std::int64_t sync_half_, max_wait_;
  std::deque<Slot> slots_;  // open groups, by ref
  bool emitted_any_ = false;
  std::int64_t first_arrival_;
  std::int64_t last_emitted_ref_ = 0;
  bool complete(const Slot& slot, std::int64_t now) const;
  void emit_through(std::ptrdiff_t index, std::vector<Slot>& ready);
};

}  // namespace mvmocap::detail
