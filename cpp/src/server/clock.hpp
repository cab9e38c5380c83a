#pragma once
// A sensor's clock against the server's (docs/server.md, "Clock offsets"). Each datagram gives the
// frame's send instant on the sensor's clock (capture timestamp + its age at send, protocol
// version 2; version 1 has no age, so its send instant is taken as its capture). The delay
//   d = arrival - send instant = offset + network delay
// has a lower envelope, offset + the smallest network delay, which drifts linearly (10-50 ppm
// between PCs). The estimate: 100 ms buckets of the smallest d (bounded in number whatever the
// sensor's rate), the envelope's slope fitted by least squares to the per-second minima over the
// long window, and the offset at an instant = the lowest bucket of the last second, moved to that
// instant along the slope. Steps of the sensor's clock (NTP, a restarted PC) are found and the
// estimate restarted: a d below the envelope by kStepUs at once, a run of d above it by kStepUs
// after kStepConfirmUs (the run's frames after its first are Suspect meanwhile).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>

namespace mvmocap::detail {

/// A returning sensor whose clock moved this much against its old offset has been reset.
constexpr std::int64_t kClockResetUs = 100000;
/// A delay this far from the envelope is a step of the sensor's clock, not network jitter.
constexpr std::int64_t kStepUs = 20000;
/// A run of delays above the envelope by kStepUs lasting this long is a step back of the clock.
constexpr std::int64_t kStepConfirmUs = 300000;
/// The offset is the envelope's lowest point over this last stretch of arrivals.
constexpr std::int64_t kEnvelopeUs = 1000000;
constexpr std::int64_t kBucketUs = 100000;
/// A slope is fitted once the buckets span this long.
constexpr std::int64_t kMinFitSpanUs = 5000000;

class SensorClock {
 public:
  enum class Sample {
    Fine,     ///< on (or near) the envelope, or above it by network delay
    Suspect,  ///< far above the envelope again: delayed datagrams or the start of a step back; do not fuse it
    Stepped,  ///< the clock stepped (by step_us()); the estimate restarted from this frame
  };

  /// A frame arrived at `arrival` (server clock) that was sent at `sent` (sensor clock).
  /// `window`: the span of the slope fit (microseconds).
  Sample add(std::int64_t arrival, std::int64_t sent, std::int64_t window) {
    const std::int64_t d = arrival - sent;
    if (buckets_.empty()) {
      restart(arrival, d);
      return Sample::Fine;
    }
    const std::int64_t expected = offset(arrival);
    if (d < expected - kStepUs) {  // earlier than any network allows: the sensor's clock jumped ahead
      step_ = d - expected;
      restart(arrival, d);
      return Sample::Stepped;
    }
    if (d > expected + kStepUs) {
      if (!above_) {
        above_ = true;
        above_since_ = arrival;
        above_min_ = d;
        above_count_ = 0;
      }
      above_min_ = std::min(above_min_, d);
      ++above_count_;
      if (arrival - above_since_ >= kStepConfirmUs && above_count_ >= 3) {  // a clock set back, not jitter
        step_ = above_min_ - expected;
        restart(arrival, above_min_);
        return Sample::Stepped;
      }
      // One late datagram is network delay or reordering: placed with the offset, it is right. A
      // second in a row may be a clock set back: held out until the run ends or is confirmed.
      return above_count_ >= 2 ? Sample::Suspect : Sample::Fine;
    }
    above_ = false;
    put(arrival, d, window);
    return Sample::Fine;
  }

  /// Server clock - sensor clock at server time `now` (with the smallest network delay).
  std::int64_t offset(std::int64_t now) const {
    if (buckets_.empty()) return 0;
    const double rate = rate_;
    double best = std::numeric_limits<double>::infinity();
    for (auto it = buckets_.rbegin(); it != buckets_.rend(); ++it) {
      if (it != buckets_.rbegin() && it->arrival < now - kEnvelopeUs) break;  // the newest always counts
      best = std::min(best, static_cast<double>(it->d) + rate * static_cast<double>(now - it->arrival));
    }
    return static_cast<std::int64_t>(std::llround(best));
  }
  /// A time on the sensor's clock moved onto the server's: its capture instant there.
  std::int64_t to_server(std::int64_t sensor_time, std::int64_t now) const { return sensor_time + offset(now); }
  /// The sensor clock's drift against the server's, parts per million (positive: the sensor's is slow).
  double drift_ppm() const { return rate_ * 1e6; }
  bool drift_known() const { return fitted_; }
  /// The last step: new offset - old offset (positive: the sensor's clock went back).
  std::int64_t step_us() const { return step_; }
  bool empty() const { return buckets_.empty(); }
  std::size_t buckets() const { return buckets_.size(); }
  void clear() {
    buckets_.clear();
    rate_ = 0.0;
    fitted_ = false;
    above_ = false;
  }

 private:
  struct Bucket {
    std::int64_t index, arrival, d;  // 100 ms bucket of arrivals, the arrival of its smallest d, that d
  };

  void restart(std::int64_t arrival, std::int64_t d) {
    clear();
    buckets_.push_back({arrival / kBucketUs, arrival, d});
  }

  void put(std::int64_t arrival, std::int64_t d, std::int64_t window) {
    const std::int64_t index = arrival / kBucketUs;
    Bucket& last = buckets_.back();
    if (index <= last.index) {  // this bucket (or arrivals out of order: kept in the newest)
      if (d < last.d) last.d = d, last.arrival = arrival;
      return;
    }
    buckets_.push_back({index, arrival, d});
    const std::size_t cap = static_cast<std::size_t>(std::max<std::int64_t>(window / kBucketUs, 20)) + 1;
    while (buckets_.size() > cap || buckets_.front().arrival < arrival - window) buckets_.pop_front();
    fit();
  }

  // Least squares through the per-second minima of the buckets: the envelope's slope.
  void fit() {
    if (buckets_.back().arrival - buckets_.front().arrival < kMinFitSpanUs) return;
    double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    const std::int64_t t0 = buckets_.front().arrival;
    auto add_point = [&](std::int64_t a, std::int64_t d) {
      const double x = static_cast<double>(a - t0) * 1e-6, y = static_cast<double>(d - buckets_.front().d);
      n += 1, sx += x, sy += y, sxx += x * x, sxy += x * y;
    };
    std::int64_t second = buckets_.front().index / 10, best_a = 0, best_d = std::numeric_limits<std::int64_t>::max();
    for (const Bucket& b : buckets_) {
      if (b.index / 10 != second) {
        add_point(best_a, best_d);
        second = b.index / 10;
        best_d = std::numeric_limits<std::int64_t>::max();
      }
      if (b.d < best_d) best_d = b.d, best_a = b.arrival;
    }
    add_point(best_a, best_d);
    const double den = n * sxx - sx * sx;
    if (n < 4 || den <= 0) return;
    rate_ = (n * sxy - sx * sy) / den * 1e-6;  // microseconds of d per microsecond
    fitted_ = true;
  }

  std::deque<Bucket> buckets_;
  double rate_ = 0.0;
  bool fitted_ = false;
  bool above_ = false;
  std::int64_t above_since_ = 0, above_min_ = 0, above_count_ = 0;
  std::int64_t step_ = 0;
};

}  // namespace mvmocap::detail
