#pragma once
// Clock-offset estimation: each sensor stamps its frames with its own clock; the server's estimate
// of (its clock - the sensor's) is the smallest (arrival - capture) over a sliding window, which is
// the offset plus the smallest network delay.
#include <cstdint>
#include <deque>
#include <utility>

namespace mvmocap::detail {

/// A returning sensor whose clock moved this much against its old offset has been reset.
constexpr std::int64_t kClockResetUs = 100000;

class OffsetEstimator {
 public:
  void add(std::int64_t arrival, std::int64_t delta, std::int64_t window) {
    while (!q_.empty() && q_.back().second >= delta) q_.pop_back();
    q_.emplace_back(arrival, delta);
    while (q_.front().first < arrival - window) q_.pop_front();
  }
  std::int64_t offset() const { return q_.empty() ? 0 : q_.front().second; }
  void clear() { q_.clear(); }

 private:
  std::deque<std::pair<std::int64_t, std::int64_t>> q_;  // (arrival, delta), delta increasing
};

}  // namespace mvmocap::detail
