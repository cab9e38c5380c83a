#include "server/instants.hpp"

#include <stdexcept>
#include <string>

#include "mvmocap/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace mvmocap::detail {
namespace {
constexpr double kMinInterval = 1e6 / kMaxAutoRateHz;
constexpr std::int64_t kMaxInterval = 250'000;  // longer: a pause, not a frame interval (slowest: 5 fps)
constexpr std::size_t kIntervals = 15;       // capture intervals kept per sensor for its median
constexpr std::int64_t kCatchUpInstants = 64;  // at most this many instants behind (a stalled caller)
constexpr std::int64_t kSnapUs = 1000;         // a frame this near an instant is taken as it is
constexpr double kMaxPredictedM = 100.0;       // a predicted coordinate beyond this is no joint
// A newest frame this near before an instant (a fraction of its interval) is not waited past: its
// body is predicted the short way (exact to a fraction of a mm), as good as the interpolation.
constexpr std::int64_t kNearFraction = 8;

// Body b of frame f: index, or -1.
int find_body(const Frame& f, std::uint64_t id) {
  for (int b = 0; b < f.bodies(); ++b)
    if (f.body_ids[b] == id) return b;
  return -1;
}

// Appends body b of `from` to `out` (confidence scaled by `factor`, 1 where the sensor sent none).
void append_body(const Frame& from, int b, double factor, bool with_confidence, Frame& out) {
  const int n = from.joints;
  const auto jn = static_cast<std::size_t>(b) * n;
  out.body_ids.push_back(from.body_ids[b]);
  out.positions.insert(out.positions.end(), from.positions.begin() + 3 * jn, from.positions.begin() + 3 * (jn + n));
  out.states.insert(out.states.end(), from.states.begin() + jn, from.states.begin() + jn + n);
  if (with_confidence)
    for (int j = 0; j < n; ++j) out.confidence.push_back(factor * (from.confidence.empty() ? 1.0 : from.confidence[jn + j]));
}
}  // namespace

namespace {
std::int64_t median_of(const std::deque<std::int64_t>& intervals) {
  if (intervals.empty()) return 0;
  std::int64_t v[kIntervals];
  std::copy(intervals.begin(), intervals.end(), v);
  const std::size_t m = intervals.size() / 2;
  std::nth_element(v, v + m, v + intervals.size());
  return v[m];
}

// The mean of the intervals within 10 % of their median: the period to a fraction of a
// microsecond (a grid at the median alone drifts off lockstep captures 1 us every few frames).
double mean_near(const std::deque<std::int64_t>& intervals, std::int64_t median) {
  double sum = 0.0;
  int n = 0;
  for (const std::int64_t v : intervals)
    if (10 * std::llabs(v - median) <= median) {
      sum += static_cast<double>(v);
      ++n;
    }
  return n ? sum / n : static_cast<double>(median);
}

// Copies a frame into storage that may already have the capacity (no allocation in steady state).
void copy_into(const Frame& from, Frame& to) {
  to.sensor_id = from.sensor_id;
  to.sequence = from.sequence;
  to.timestamp_us = from.timestamp_us;
  to.joints = from.joints;
  to.tagged = from.tagged;
  to.body_ids.assign(from.body_ids.begin(), from.body_ids.end());
  to.positions.assign(from.positions.begin(), from.positions.end());
  to.states.assign(from.states.begin(), from.states.end());
  to.confidence.assign(from.confidence.begin(), from.confidence.end());
}
}  // namespace

Instants::Instants(double rate_hz, std::int64_t latency_us)
    : rate_hz_(rate_hz), latency_(latency_us), period_(rate_hz > 0.0 ? 1e6 / rate_hz : kDefaultIntervalUs) {}

std::int64_t Instants::period() const { return static_cast<std::int64_t>(period_ + 0.5); }

std::size_t Instants::buffered(int sensor) const {
  const auto it = buffers_.find(sensor);
  return it == buffers_.end() ? 0 : it->second.frames.size();
}

std::int64_t Instants::interval(int sensor) const {
  const auto it = buffers_.find(sensor);
  return it == buffers_.end() ? 0 : it->second.median;
}

bool Instants::add(int sensor, const Frame& frame, std::int64_t capture, std::int64_t now) {
  Buffer& buf = buffers_[sensor];
  if (!buf.frames.empty() && capture <= buf.frames.back().capture) return false;
  flushed_ = false;
  // Every sensor idle past its horizon: the grid starts again at this frame (a new phase).
  bool idle = true;
  for (const auto& [id, b] : buffers_)
    if (!b.frames.empty()) idle = idle && static_cast<double>(b.frames.back().capture + b.interval()) < next_;
  // Its interval on its own clock: the capture instants on the server's move with the offset's
  // estimate as it settles.
  const std::int64_t interval = buf.frames.empty() ? 0 : frame.timestamp_us - buf.frames.back().frame.timestamp_us;
  if (interval > 0 && interval <= kMaxInterval) {
    buf.intervals.push_back(interval);
    if (buf.intervals.size() > kIntervals) buf.intervals.pop_front();
    buf.median = median_of(buf.intervals);
    buf.mean = mean_near(buf.intervals, buf.median);
    update_period();
  }
  buf.transits.push_back(now - capture);
  if (buf.transits.size() > kIntervals) buf.transits.pop_front();
  buf.transit = median_of(buf.transits);
  buf.spread = *std::max_element(buf.transits.begin(), buf.transits.end()) - buf.transit;
  if (buf.frames.size() >= kMaxBufferedFrames) {
    spare_ = std::move(buf.frames.front().frame);
    buf.frames.pop_front();
  }
  buf.frames.push_back({capture, now, std::move(spare_)});
  copy_into(frame, buf.frames.back().frame);
  spare_ = Frame();  // (moved from: made empty and valid)
  // The grid follows the reference sensor's captures when its rate is the grid's: a capture more
  // than kSnapUs (and less than a quarter interval) off its nearest instant moves the grid to within
  // kSnapUs of it (the clock-offset estimate moved, or the grid started at a capture placed with the
  // first, least settled one).
  if (started_ && sensor == reference_ && 10 * std::abs(buf.mean - period_) < period_ &&
      static_cast<double>(capture) > next_ - 2.0 * period_) {
    const double off = std::remainder(static_cast<double>(capture) - next_, period_);
    const double near = std::clamp(off, -static_cast<double>(kSnapUs), static_cast<double>(kSnapUs));
    if (std::abs(off) < period_ / 4) next_ += off - near;
  }
  if (!started_) {
    started_ = true;
    warm_until_ = now + kDefaultIntervalUs;
    next_ = static_cast<double>(capture);
  } else if (idle && next_ < static_cast<double>(capture)) {
    next_ = static_cast<double>(capture);  // (a new phase: the first frame after a pause is an instant)
    if (latency_ < 0) warm_until_ = now + kDefaultIntervalUs;
  }
  return true;
}

void Instants::forget(int sensor) {
  buffers_.erase(sensor);
  update_period();
}

// The fastest sensor's interval, unless the rate is given.
void Instants::update_period() {
  double p = std::numeric_limits<double>::infinity();
  int fastest = -1;
  for (const auto& [id, b] : buffers_)
    if (b.median > 0 && b.mean < p) {
      p = b.mean;
      fastest = id;
    }
  // (the reference stays while it is within 1 % of the fastest: sensors at one rate do not take turns)
  const auto ref = buffers_.find(reference_);
  if (ref == buffers_.end() || ref->second.median <= 0 || ref->second.mean > 1.01 * p) reference_ = fastest;
  if (rate_hz_ > 0.0) return;
  period_ = std::isinf(p) ? kDefaultIntervalUs : std::max(p, kMinInterval);
}

Instants::At Instants::body_at(int sensor, std::int64_t t, Frame& out) const {
  const auto it = buffers_.find(sensor);
  if (it == buffers_.end() || it->second.frames.empty()) return At::None;
  const Buffer& buf = it->second;
  const auto& fs = buf.frames;
  const std::int64_t horizon = buf.interval();
  const std::int64_t max_gap = 3 * horizon;  // one or two frames lost: still interpolated
  const Frame& first = fs.front().frame;
  out.sensor_id = first.sensor_id;
  out.sequence = 0;
  out.timestamp_us = t;
  out.joints = first.joints;
  out.tagged = false;
  out.body_ids.clear();
  out.positions.clear();
  out.states.clear();
  out.confidence.clear();
  const int n = first.joints;
  // The first frame captured at or after t.
  const auto after = std::lower_bound(fs.begin(), fs.end(), t, [](const Stored& s, std::int64_t v) { return s.capture < v; });
  // A frame within kSnapUs of t is the sensor's body at t as it is (sensors captured together,
  // within the clock estimate's own error: a synchronised rig is fused at its own instants).
  const Stored* snap = nullptr;
  if (after != fs.end() && after->capture - t <= kSnapUs) snap = &*after;
  if (after != fs.begin() && t - std::prev(after)->capture <= kSnapUs &&
      (!snap || t - std::prev(after)->capture < snap->capture - t))
    snap = &*std::prev(after);
  if (snap) {
    copy_into(snap->frame, out);
    out.timestamp_us = t;
    return out.bodies() > 0 ? At::Measured : At::None;
  }
  if (after == fs.begin() && after->capture > t) return At::None;  // before the first frame
  if (after != fs.end() && after->capture - std::prev(after)->capture <= max_gap) {
    // Interpolated: per joint, the lower state and confidence of the two frames.
    const Stored& a = *std::prev(after);
    const Stored& b = *after;
    const double w = static_cast<double>(t - a.capture) / static_cast<double>(b.capture - a.capture);
    const bool conf = !a.frame.confidence.empty() || !b.frame.confidence.empty();
    for (int ia = 0; ia < a.frame.bodies(); ++ia) {
      const int ib = find_body(b.frame, a.frame.body_ids[ia]);
      if (ib < 0) {
        if (w < 0.5) append_body(a.frame, ia, 1.0, conf, out);  // gone in the next frame
        continue;
      }
      out.body_ids.push_back(a.frame.body_ids[ia]);
      const auto ja = static_cast<std::size_t>(ia) * n, jb = static_cast<std::size_t>(ib) * n;
      for (int j = 0; j < n; ++j) {
        const std::uint8_t s = std::min(a.frame.states[ja + j], b.frame.states[jb + j]);
        out.states.push_back(s);
        for (int c = 0; c < 3; ++c) {
          const double pa = a.frame.positions[3 * (ja + j) + c], pb = b.frame.positions[3 * (jb + j) + c];
          out.positions.push_back(s ? pa + w * (pb - pa) : 0.0);
        }
        if (conf)
          out.confidence.push_back(std::min(a.frame.confidence.empty() ? 1.0 : a.frame.confidence[ja + j],
                                            b.frame.confidence.empty() ? 1.0 : b.frame.confidence[jb + j]));
      }
    }
    for (int ib = 0; ib < b.frame.bodies(); ++ib)  // new in the next frame
      if (w >= 0.5 && find_body(a.frame, b.frame.body_ids[ib]) < 0) append_body(b.frame, ib, 1.0, conf, out);
    return out.bodies() > 0 ? At::Measured : At::None;
  }
  // Predicted from the latest frame before t and the one before it, for at most one interval.
  const auto last = std::prev(after);
  const std::int64_t h = t - last->capture;
  if (h > horizon) return At::None;
  const double factor = 1.0 - 0.5 * static_cast<double>(h) / static_cast<double>(horizon);
  const Frame& b = last->frame;
  const bool moving = last != fs.begin() && last->capture - std::prev(last)->capture <= max_gap;
  const Frame* a = moving ? &std::prev(last)->frame : nullptr;
  const double v = moving ? static_cast<double>(h) / static_cast<double>(last->capture - std::prev(last)->capture) : 0.0;
  for (int ib = 0; ib < b.bodies(); ++ib) {
    const int ia = a ? find_body(*a, b.body_ids[ib]) : -1;
    if (ia < 0) continue;  // no velocity: left out
    append_body(b, ib, factor, true, out);
    double* p = out.positions.data() + (out.positions.size() - 3 * static_cast<std::size_t>(n));
    const auto ja = static_cast<std::size_t>(ia) * n, jb = static_cast<std::size_t>(ib) * n;
    std::uint8_t* st = out.states.data() + (out.states.size() - static_cast<std::size_t>(n));
    for (int j = 0; j < n; ++j)
      if (a->states[ja + j] && b.states[jb + j]) {
        bool sane = true;
        for (int c = 0; c < 3; ++c) {
          p[3 * j + c] += v * (b.positions[3 * (jb + j) + c] - a->positions[3 * (ja + j) + c]);
          sane = sane && std::abs(p[3 * j + c]) <= kMaxPredictedM;
        }
        if (!sane) st[j] = 0;  // (frames microseconds apart extrapolate far: not a body's motion)
      }
  }
  if (out.bodies() == 0) return At::None;
  return h <= std::max(kSnapUs, horizon / kNearFraction) ? At::Measured : At::Predicted;
}

void Instants::make(std::int64_t t, std::vector<Slot>& ready) {
  Slot slot;
  slot.ref = t;
  Frame f;
  bool measured = false;
  for (const auto& [id, buf] : buffers_)
    if (const At at = body_at(id, t, f); at != At::None) {
      measured = measured || at == At::Measured;
      const auto after = std::lower_bound(buf.frames.begin(), buf.frames.end(), t,
                                          [](const Stored& x, std::int64_t v) { return x.capture < v; });
      if (after != buf.frames.end()) slot.last_arrival = std::max(slot.last_arrival, after->arrival);
      if (after != buf.frames.begin()) slot.last_arrival = std::max(slot.last_arrival, std::prev(after)->arrival);
      slot.frames.emplace(id, std::move(f));
      f = Frame();
    }
  // (an instant no sensor has a frame around, all predicted, is not made: a stream's end is not
  // extrapolated; only latency 0 asks for every instant predicted to the present)
  if (!slot.frames.empty() && (measured || latency_ == 0)) ready.push_back(std::move(slot));
}

// Frames no later instant needs: all but the latest two captured at or before the next instant.
void Instants::prune() {
  for (auto& [id, buf] : buffers_)
    while (buf.frames.size() >= 3 && static_cast<double>(buf.frames[2].capture) <= next_) {
      spare_ = std::move(buf.frames.front().frame);
      buf.frames.pop_front();
    }
}

std::int64_t Instants::due_at(std::int64_t t) const {
  if (latency_ >= 0) return t + latency_;
  // Each sensor whose newest frame is not at t (nor just before it) is waited for until its next
  // frame is overdue: its newest frame's capture + its interval + its median delay, + its delays'
  // spread + the slack. A sensor on its rhythm holds the instant until its frame after it comes;
  // a silent one holds it no longer than that.
  std::int64_t at = std::max(t, warm_until_);  // (sensors that start together all join the first instant)
  for (const auto& [id, b] : buffers_) {
    if (b.frames.empty()) continue;
    const std::int64_t h = b.interval();
    if (b.frames.back().capture < t - std::max(kSnapUs, h / kNearFraction))
      at = std::max(at, b.frames.back().capture + h + b.transit + b.spread + kSlackUs);
  }
  return std::min(at, t + kMaxAutoWaitUs);
}

void Instants::due(std::int64_t now, std::vector<Slot>& ready) {
  if (!started_) return;
  const double lag = static_cast<double>(std::max<std::int64_t>(latency_, 0));
  if (now - lag - next_ > kCatchUpInstants * period_)
    next_ += std::floor((now - lag - next_) / period_ - kCatchUpInstants) * period_;
  for (std::int64_t t = next(); t <= now && due_at(t) <= now; t = next()) {
    make(t, ready);
    next_ += period_;
  }
  prune();
}

void Instants::flush(std::vector<Slot>& ready) {
  if (!started_) return;
  std::int64_t newest = std::numeric_limits<std::int64_t>::min();
  for (const auto& [id, buf] : buffers_)
    if (!buf.frames.empty()) newest = std::max(newest, buf.frames.back().capture);
  // (an instant a few us after the newest frame, the grid's rounding, is still made)
  for (; next_ <= static_cast<double>(newest) + period_ / 8; next_ += period_) make(next(), ready);
  prune();
  flushed_ = true;
}

std::int64_t Instants::next_deadline() const {
  if (flushed_) return std::numeric_limits<std::int64_t>::max();
  for (const auto& [id, b] : buffers_)
    if (!b.frames.empty() && static_cast<double>(b.frames.back().capture + b.interval()) >= next_)
      return std::max(next(), due_at(next()));
  return std::numeric_limits<std::int64_t>::max();
}

}  // namespace mvmocap::detail

namespace mvmocap {

BodiesAtInstants bodies_at_instants(const std::vector<std::int64_t>& capture_us, const std::vector<double>& positions,
                                    const std::vector<std::uint8_t>& states, int joints,
                                    const std::vector<std::int64_t>& instants_us) {
  const std::size_t frames = capture_us.size();
  if (joints < 1) throw std::invalid_argument("joints: must be >= 1");
  const auto n = static_cast<std::size_t>(joints);
  if (positions.size() != frames * n * 3 || states.size() != frames * n)
    throw std::invalid_argument("positions and states: " + std::to_string(frames) + " frames x " + std::to_string(joints) +
                                " joints (x 3) for " + std::to_string(frames) + " capture instants");
  for (std::size_t i = 1; i < frames; ++i)
    if (capture_us[i] <= capture_us[i - 1])
      throw std::invalid_argument("capture_us: not increasing at frame " + std::to_string(i));
  for (std::size_t i = 1; i < instants_us.size(); ++i)
    if (instants_us[i] < instants_us[i - 1])
      throw std::invalid_argument("instants_us: decreasing at " + std::to_string(i));
  BodiesAtInstants out;
  out.positions.assign(instants_us.size() * n * 3, 0.0);
  out.states.assign(instants_us.size() * n, 0);
  out.kind.assign(instants_us.size(), BodiesAtInstants::None);
  detail::Instants inst(0.0, 0);
  Frame f, at;
  f.joints = joints;
  f.body_ids = {0};
  std::size_t next = 0;
  for (std::size_t k = 0; k < instants_us.size(); ++k) {
    const std::int64_t t = instants_us[k];
    // every frame a body at t may need: up to the longest interval bridged after it
    for (; next < frames && capture_us[next] <= t + 3 * detail::kMaxInterval; ++next) {
      f.positions.assign(positions.begin() + 3 * n * next, positions.begin() + 3 * n * (next + 1));
      f.states.assign(states.begin() + n * next, states.begin() + n * (next + 1));
      f.timestamp_us = capture_us[next];
      inst.add(0, f, capture_us[next], capture_us[next]);
    }
    const auto kind = inst.body_at(0, t, at);
    if (kind == detail::Instants::At::None) continue;
    out.kind[k] = kind == detail::Instants::At::Measured ? BodiesAtInstants::Measured : BodiesAtInstants::Predicted;
    std::copy(at.states.begin(), at.states.begin() + joints, out.states.begin() + n * k);
    for (std::size_t j = 0; j < n; ++j)
      if (at.states[j])
        std::copy(at.positions.begin() + 3 * j, at.positions.begin() + 3 * j + 3, out.positions.begin() + 3 * (n * k + j));
  }
  return out;
}

}  // namespace mvmocap
