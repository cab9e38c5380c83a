#pragma once
// Private: the causal One Euro filter (Casiez et al., CHI 2012) of the robust method's output, one
// per joint: a low-pass whose cut-off rises with the joint's speed.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "mvmocap/fusion.hpp"

namespace mvmocap::detail {

class OneEuroFilter {
 public:
  /// Filters the fused joints in place; a joint not fused (NotTracked) starts afresh when it is back.
  void apply(const FuserOptions& options, int n, const FusedSkeletonView& out) {
    if (valid_.size() != static_cast<std::size_t>(n)) {
      x_.assign(static_cast<std::size_t>(3) * n, 0.0);
      dx_.assign(static_cast<std::size_t>(3) * n, 0.0);
      valid_.assign(n, 0);
    }
    const double rate = options.frame_rate_hz;
    auto alpha = [rate](double cutoff) { return 1.0 / (1.0 + rate / (2.0 * 3.14159265358979323846 * cutoff)); };
    const double a_d = alpha(1.0);
    for (int j = 0; j < n; ++j) {
      double* x = out.positions + 3 * j;
      double* fx = x_.data() + 3 * j;
      double* fdx = dx_.data() + 3 * j;
      if (!out.states[j]) {
        valid_[j] = 0;
        continue;
      }
      if (!valid_[j]) {
        for (int c = 0; c < 3; ++c) fx[c] = x[c], fdx[c] = 0.0;
        valid_[j] = 1;
        continue;
      }
      double speed2 = 0.0;
      for (int c = 0; c < 3; ++c) {
        fdx[c] += a_d * ((x[c] - fx[c]) * rate - fdx[c]);
        speed2 += fdx[c] * fdx[c];
      }
      const double a = alpha(options.filter_min_cutoff_hz + options.filter_beta * std::sqrt(speed2));
      for (int c = 0; c < 3; ++c) x[c] = fx[c] += a * (x[c] - fx[c]);
    }
  }

  void reset() { std::fill(valid_.begin(), valid_.end(), 0); }

 private:
  std::vector<double> x_, dx_;  // N x 3 each: the filtered position and speed
  std::vector<std::uint8_t> valid_;
};

}  // namespace mvmocap::detail
