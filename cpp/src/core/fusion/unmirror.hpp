#pragma once
// Private: the robust method's first step. A tracker that sees a body from behind may give it
// mirrored (left and right swapped); the sensors' skeletons are tested against each other and
// the mirrored ones swapped back. Stateful: the body's last facing breaks ties.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "../body_frame.hpp"
#include "view_weights.hpp"

namespace mvmocap::detail {

class Unmirror {
 public:
  /// The frame with its mirrored sensors swapped back (valid until the next call).
  SensorSkeletons apply(const ConfidenceModel& confidence, const SensorSkeletons& in) {
    const SkeletonModel& model = confidence.model();
    const int k = in.sensors, n = model.num_joints();
    const std::size_t kn = static_cast<std::size_t>(k) * n;
    if (mirror_.empty()) mirror_ = model.mirror_joints();
    positions_.assign(in.positions, in.positions + 3 * kn);
    states_.assign(in.states, in.states + kn);
    if (k < 2 || k > 12) return {positions_.data(), states_.data(), in.confidence, k};
    const unsigned best = best_agreeing_swaps(in, n);
    // The pattern or its complement (which agrees just as well): the one whose skeletons stay
    // clearly more inside the range of motion (by at least one angle's worth); failing that, the
    // one whose body keeps facing the way it faced last frame; at the start, the one that swaps
    // fewer sensors. Seen mirrored, a body's feet point backwards, its knees bend forwards and it
    // leans back.
    const unsigned complement = ~best & ((1u << k) - 1u);
    constexpr double kDecisive = 1.0;
    const Reading on_best = read(confidence, in, best), on_other = read(confidence, in, complement);  // in this order
    unsigned chosen = best;
    if (std::abs(on_best.plausibility - on_other.plausibility) >= kDecisive)
      chosen = on_other.plausibility > on_best.plausibility ? complement : best;
    else if (previous_forward_.squaredNorm() > 0.0)
      chosen = on_other.forward.dot(previous_forward_) > on_best.forward.dot(previous_forward_) ? complement : best;
    else if (__builtin_popcount(complement) < __builtin_popcount(best))
      chosen = complement;
    const Eigen::Vector3d& forward = chosen == best ? on_best.forward : on_other.forward;
    if (forward.squaredNorm() > 0.0) previous_forward_ = forward;
    if (chosen != complement) swap(in, n, chosen);  // the last read, complement's, left its swaps in place
    return {positions_.data(), states_.data(), in.confidence, k};
  }

  void reset() { previous_forward_.setZero(); }

 private:
  struct Reading {
    Eigen::Vector3d forward = Eigen::Vector3d::Zero();  // the mean skeleton's, from the first body frame
    double plausibility = 0.0;  // the sum of the corrected skeletons' range-of-motion angle terms
  };

  // The swap pattern (a bit per sensor; sensor 0 fixed, as swapping every sensor agrees just as
  // well) whose pairs of sensors agree best: a capped sum of squared distances over the joints both give.
  unsigned best_agreeing_swaps(const SensorSkeletons& in, int n) const {
    const int k = in.sensors;
    constexpr double kCap = 0.3 * 0.3;
    auto cost = [&](int a, int b, bool mirrored) {
      double c = 0.0;
      const double *pa = positions_of(in, a, n), *pb = positions_of(in, b, n);
      const std::uint8_t *sa = states_of(in, a, n), *sb = states_of(in, b, n);
      for (int j = 0; j < n; ++j) {
        const int ja = mirrored ? mirror_[j] : j;
        if (!sa[ja] || !sb[j]) continue;
        const double dx = pa[3 * ja] - pb[3 * j], dy = pa[3 * ja + 1] - pb[3 * j + 1], dz = pa[3 * ja + 2] - pb[3 * j + 2];
        c += std::min(dx * dx + dy * dy + dz * dz, kCap);
      }
      return c;
    };
    std::vector<double> same(static_cast<std::size_t>(k) * k), diff(static_cast<std::size_t>(k) * k);
    for (int a = 0; a < k; ++a)
      for (int b = a + 1; b < k; ++b) {
        same[a * k + b] = cost(a, b, false);
        diff[a * k + b] = cost(a, b, true);
      }
    unsigned best = 0;
    double best_cost = std::numeric_limits<double>::infinity();
    for (unsigned mask = 0; mask < (1u << (k - 1)); ++mask) {
      const unsigned full = mask << 1;
      double c = 0.0;
      for (int a = 0; a < k; ++a)
        for (int b = a + 1; b < k; ++b) c += ((full >> a & 1u) == (full >> b & 1u)) ? same[a * k + b] : diff[a * k + b];
      if (c < best_cost) best_cost = c, best = full;
    }
    return best;
  }

  // positions_ / states_: the input with the skeletons of the sensors in `mask` swapped.
  void swap(const SensorSkeletons& in, int n, unsigned mask) {
    const std::size_t kn = static_cast<std::size_t>(in.sensors) * n;
    positions_.assign(in.positions, in.positions + 3 * kn);
    states_.assign(in.states, in.states + kn);
    for (int a = 0; a < in.sensors; ++a) {
      if (!(mask >> a & 1u)) continue;
      const std::size_t base = static_cast<std::size_t>(a) * n;
      for (int j = 0; j < n; ++j) {
        const int src = mirror_[j];
        for (int c = 0; c < 3; ++c) positions_[3 * (base + j) + c] = in.positions[3 * (base + src) + c];
        states_[base + j] = in.states[base + src];
      }
    }
  }

  // The frame under a swap pattern, left in positions_ / states_.
  Reading read(const ConfidenceModel& confidence, const SensorSkeletons& in, unsigned mask) {
    const SkeletonModel& model = confidence.model();
    const int k = in.sensors, n = model.num_joints();
    swap(in, n, mask);
    Reading r;
    angles_.resize(model.angles().size());
    for (int a = 0; a < k; ++a) {
      const std::size_t base = static_cast<std::size_t>(a) * n;
      confidence.angle_terms(positions_.data() + 3 * base, states_.data() + base, angles_.data());
      for (double t : angles_) r.plausibility += t;
    }
    mean_.assign(static_cast<std::size_t>(3) * n, 0.0);
    mean_states_.resize(n);
    for (int j = 0; j < n; ++j) {
      int count = 0;
      for (int a = 0; a < k; ++a)
        if (states_[static_cast<std::size_t>(a) * n + j]) {
          for (int c = 0; c < 3; ++c) mean_[3 * j + c] += positions_[3 * (static_cast<std::size_t>(a) * n + j) + c];
          ++count;
        }
      if (count)
        for (int c = 0; c < 3; ++c) mean_[3 * j + c] /= count;
      mean_states_[j] = count ? 2 : 0;
    }
    if (!model.frames().empty()) {
      const BodyFrame f = make_body_frame(model.frames().front(), mean_.data(), mean_states_.data());
      if (f.valid) r.forward = f.forward();
    }
    return r;
  }

  std::vector<int> mirror_;  // joint -> its left/right counterpart (itself on the midline)
  std::vector<double> positions_, mean_, angles_;
  std::vector<std::uint8_t> states_, mean_states_;
  Eigen::Vector3d previous_forward_ = Eigen::Vector3d::Zero();
};

}  // namespace mvmocap::detail
