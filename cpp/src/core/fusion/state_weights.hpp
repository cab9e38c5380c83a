#pragma once
// Private: method "state", the tracking-state weights alone (the paper's "existing method").
#include <vector>

#include "view_weights.hpp"

namespace mvmocap::detail {

struct StateWeights : StatelessWeights {
  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int, double* raw) {
    const int n = c.joints();
    const std::size_t kn = static_cast<std::size_t>(in.sensors) * n;
    const double* sw = c.state_weights();
    if (!in.confidence) {  // eq. 2 weighs all-1 terms by state itself (times 1: exact)
      if (ones_.size() < kn) ones_.assign(kn, 1.0);
      return {ones_.data(), sw};
    }
    for (std::size_t i = 0; i < kn; ++i) raw[i] = sw[in.states[i]];
    multiply_confidence(in, n, raw);
    return {raw, nullptr};
  }

 private:
  std::vector<double> ones_;
};

}  // namespace mvmocap::detail
