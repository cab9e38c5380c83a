#pragma once
// Private: method "bone_length", the state weight x the bone-length term (the paper's proposal, eq. 3-4).
#include <vector>

#include "view_weights.hpp"

namespace mvmocap::detail {

struct BoneLengthWeights : StatelessWeights {
  /// The block's terms at once: they depend on the frame alone, and vectorise across frames.
  void prepare(const WeightContext& c, const SensorSkeletons& block, int frames) {
    const int k = block.sensors, n = c.joints();
    stride_ = static_cast<std::size_t>(k) * n;
    block_terms_.resize(stride_ * frames);
    for (int s = 0; s < k; ++s) {
      const std::size_t at = static_cast<std::size_t>(s) * n;
      c.confidence.bone_length_terms(frames, stride_, block.positions + 3 * at, block.states + at,
                                     block_terms_.data() + at);
    }
  }

  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int frame, double* raw) {
    const double* terms = frame >= 0 ? block_terms_.data() + stride_ * frame : nullptr;
    if (terms && !in.confidence) return {terms, c.state_weights()};  // weighed by state in eq. 2
    weigh_terms(c, in, terms, [&](const double* p, const std::uint8_t* st, double* w) {
      c.confidence.bone_length_term(p, st, w);
    }, raw);
    return {raw, nullptr};
  }

 private:
  std::vector<double> block_terms_;  // F x K x N
  std::size_t stride_ = 0;
};

}  // namespace mvmocap::detail
