#pragma once
// Private: method "robust" (beyond the paper; docs/method.md): mirrored sensors swapped back
// (unmirror.hpp), the state weight x the physical terms, a joint that the others disagree with
// rejected, and the fused result filtered (one_euro_filter.hpp). Stateful.
#include <algorithm>
#include <limits>
#include <vector>

#include "one_euro_filter.hpp"
#include "unmirror.hpp"
#include "view_weights.hpp"

namespace mvmocap::detail {

struct RobustWeights : StatelessWeights {
  SensorSkeletons view(const WeightContext& c, const SensorSkeletons& in) { return unmirror_.apply(c.confidence, in); }

  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int, double* raw) {
    weigh_terms(c, in, nullptr, [&](const double* p, const std::uint8_t* st, double* w) {
      c.confidence.physical_term(p, st, w);
    }, raw);
    reject_outliers(c, in, raw);
    return {raw, nullptr};
  }

  void finish(const WeightContext& c, const FusedSkeletonView& out) { filter_.apply(c.options, c.joints(), out); }

  void reset() {
    unmirror_.reset();
    filter_.reset();
  }

 private:
  // With three or more estimates of a joint, one that no other comes within outlier_distance of
  // is an outlier (rotation- and order-invariant; two estimates cannot outvote each other).
  void reject_outliers(const WeightContext& c, const SensorSkeletons& in, double* raw) {
    const int k = in.sensors, n = c.joints();
    if (k < 3) return;
    const double limit2 = c.options.outlier_distance * c.options.outlier_distance;
    for (int j = 0; j < n; ++j) {
      users_.clear();
      for (int s = 0; s < k; ++s)
        if (in.states[static_cast<std::size_t>(s) * n + j] && raw[static_cast<std::size_t>(s) * n + j] > 0.0)
          users_.push_back(s);
      if (users_.size() < 3) continue;
      rejected_.clear();
      for (int s : users_) {
        const double* p = in.positions + 3 * (static_cast<std::size_t>(s) * n + j);
        double nearest = std::numeric_limits<double>::infinity();
        for (int o : users_) {
          if (o == s) continue;
          const double* q = in.positions + 3 * (static_cast<std::size_t>(o) * n + j);
          nearest = std::min(nearest, (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                          (p[2] - q[2]) * (p[2] - q[2]));
        }
        if (nearest > limit2) rejected_.push_back(s);
      }
      if (rejected_.size() < users_.size())
        for (int s : rejected_) raw[static_cast<std::size_t>(s) * n + j] = 0.0;
    }
  }

  Unmirror unmirror_;
  OneEuroFilter filter_;
  std::vector<int> users_, rejected_;  // scratch
};

}  // namespace mvmocap::detail
