#pragma once
// Private: method "average", the plain mean of the sensors that track the joint at all.
#include <array>
#include <vector>

#include "view_weights.hpp"

namespace mvmocap::detail {

struct AverageWeights : StatelessWeights {
  /// Weights by state: any estimate counts once.
  static constexpr std::array<double, kNumTrackingStates> kByState{0.0, 1.0, 1.0};

  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int, double* raw) {
    const int n = c.joints();
    const std::size_t kn = static_cast<std::size_t>(in.sensors) * n;
    if (!in.confidence) {  // eq. 2 weighs all-1 terms by kByState itself (times 1: exact)
      if (ones_.size() < kn) ones_.assign(kn, 1.0);
      return {ones_.data(), kByState.data()};
    }
    for (std::size_t i = 0; i < kn; ++i) raw[i] = in.states[i] != 0 ? 1.0 : 0.0;
    multiply_confidence(in, n, raw);
    return {raw, nullptr};
  }

 private:
  std::vector<double> ones_;
};

}  // namespace mvmocap::detail
