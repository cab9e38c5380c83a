#pragma once
// Fusion at output instants: each sensor's frames are kept (a few per sensor), and at each instant
// of a regular grid every sensor's bodies at that instant are made from its own frames: linearly
// interpolated between the frames around it, or predicted from its latest two for at most one of
// its frame intervals (confidence lowered as the horizon grows), else left out (docs/method.md,
// "Bodies at an output instant"). An instant is made a fixed latency after it, or (auto) once
// every sending sensor's frame after it has come or is overdue.
#include <cstdint>
#include <deque>
#include <map>
#include <vector>

#include "mvmocap/protocol.hpp"
#include "server/grouping.hpp"

namespace mvmocap::detail {

/// A sensor's frame interval until it is measured (30 fps).
constexpr std::int64_t kDefaultIntervalUs = 33'333;
/// Frames kept per sensor at most (a flooding sensor cannot grow the server).
constexpr std::size_t kMaxBufferedFrames = 64;
/// The measured output rate is at most this (twice a body tracker's 30 Hz, for a replay at 2x): a
/// sensor sending faster does not set the rig's rate (--rate does).
constexpr double kMaxAutoRateHz = 60.0;
/// Auto latency: a frame is overdue this long (beyond its sensor's own delay spread) after its
/// expected arrival.
constexpr std::int64_t kSlackUs = 5000;
/// Auto latency: no instant waits longer than this for any sensor.
constexpr std::int64_t kMaxAutoWaitUs = 1000000;

class Instants {
 public:
  /// rate_hz 0: the fastest sensor's rate as measured from its frames (at most kMaxAutoRateHz).
  /// latency_us: an instant is made latency_us after it (0: predicted to the present); negative:
  /// auto (as soon as every sending sensor's frame after it has come, or is overdue by kSlackUs).
  Instants(double rate_hz, std::int64_t latency_us);

  /// A frame (in the output model; its timestamp_us on the sensor's clock, which its frame interval
  /// is measured on) captured at `capture` on the server clock, arrived at `now`.
  /// False when it is not newer than this sensor's newest frame (dropped).
  bool add(int sensor, const Frame& frame, std::int64_t capture, std::int64_t now);
  /// The sensor's stream ended (silent, back after a timeout): its frames are forgotten.
  void forget(int sensor);
  /// The instants due by `now` (instant + latency <= now), each as a slot of the sensors' bodies
  /// at it; instants that no sensor has a body at are skipped.
  void due(std::int64_t now, std::vector<Slot>& ready);
  /// The instants up to the newest frame of any sensor (no prediction past it); then nothing
  /// waits (next_deadline) until the next frame.
  void flush(std::vector<Slot>& ready);
  std::int64_t next_deadline() const;
  /// The output interval in use (us).
  std::int64_t period() const;
  std::size_t buffered(int sensor) const;
  /// The sensor's measured frame interval (median of its last ones; 0: not measured yet).
  std::int64_t interval(int sensor) const;
  /// The bodies of one sensor at instant t, into `out`.
  enum class At { None, Measured, Predicted };
  At body_at(int sensor, std::int64_t t, Frame& out) const;

 private:
  struct Stored {
    std::int64_t capture = 0, arrival = 0;
    Frame frame;
  };
  struct Buffer {
    std::deque<Stored> frames;
    std::deque<std::int64_t> intervals;  // the last capture intervals (us)
    std::int64_t median = 0;             // theirs, 0 when none
    double mean = 0.0;                   // theirs within 10 % of the median (the grid's period)
    std::deque<std::int64_t> transits;   // the last frames' arrival - capture (us)
    std::int64_t transit = 0;            // their median
    std::int64_t spread = 0;             // their largest less their median (a sender's stalls, network jitter)
    /// Its frame interval: the median, or 30 fps's until measured.
    std::int64_t interval() const { return median > 0 ? median : kDefaultIntervalUs; }
  };
  std::map<int, Buffer> buffers_;
  double rate_hz_;
  std::int64_t latency_;
  bool started_ = false;
  std::int64_t warm_until_ = 0;
  int reference_ = -1;  // the sensor whose rate the grid has and whose captures it is phase-locked to  // auto latency: the first instants wait this long for sensors starting together
  bool flushed_ = false;  // since the last flush no frame came: nothing waits
  double next_ = 0.0;   // the next instant to make (fractional us: a measured period has a fraction)
  double period_;       // the output interval (us)
  Frame spare_;            // storage of a frame let go, reused for the next one
  void make(std::int64_t t, std::vector<Slot>& ready);
  /// Auto latency: when instant t is due (its sensors' frames after it came or overdue).
  std::int64_t due_at(std::int64_t t) const;
  std::int64_t next() const { return static_cast<std::int64_t>(next_ + 0.5); }
  void prune();
  void update_period();
};

}  // namespace mvmocap::detail
