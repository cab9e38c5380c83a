#pragma once
// Private: what every fusion method has in common. A method is the per-view weights it gives eq. 2
// (docs/method.md), one unit per method in this folder, each with the same interface:
//
//   struct XWeights {
//     /// Throws std::invalid_argument when the frames' sensor count does not suit the method.
//     void check(const WeightContext& c, const SensorSkeletons& in) const;
//     /// Before `frames` consecutive frames of fuse_batch: whatever the method computes for them at once.
//     void prepare(const WeightContext& c, const SensorSkeletons& block, int frames);
//     /// The frame as fused (Robust: mirrored sensors swapped back); `in` itself for most methods.
//     SensorSkeletons view(const WeightContext& c, const SensorSkeletons& in);
//     /// The frame's weights: written into `raw` (K x N, unnormalised) and returned as {raw, nullptr},
//     /// or terms that eq. 2 weighs by state itself, {terms, state weights}. frame: the frame's index
//     /// in the block prepared, -1 for a frame of its own.
//     Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int frame, double* raw);
//     /// After eq. 2, on the fused frame (Robust's filter).
//     void finish(const WeightContext& c, const FusedSkeletonView& out);
//     /// Forgets the frames before (for the stateful methods, Motion and Robust).
//     void reset();
//   };
//
// A unit holds only its own state across frames and its scratch; what it reads of the fuser comes
// in the WeightContext, so that a copied fuser shares nothing with the original.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "mvmocap/confidence.hpp"
#include "mvmocap/fusion.hpp"

namespace mvmocap::detail {

struct WeightContext {
  const ConfidenceModel& confidence;
  const FuserOptions& options;
  int joints() const { return confidence.model().num_joints(); }
  const double* state_weights() const { return options.confidence.state_weights.data(); }
};

/// What eq. 2 sums: per-view weights (K x N), multiplied there by state_weights[state] unless it is null.
struct Eq2Weights {
  const double* given = nullptr;
  const double* state_weights = nullptr;
};

/// A sensor's skeleton: its N joints' positions (N x 3) and states.
inline const double* positions_of(const SensorSkeletons& in, int s, int n) {
  return in.positions + static_cast<std::size_t>(s) * n * 3;
}
inline const std::uint8_t* states_of(const SensorSkeletons& in, int s, int n) {
  return in.states + static_cast<std::size_t>(s) * n;
}

/// raw *= the sensor-reported confidence, where the joint is tracked (every method but best view).
inline void multiply_confidence(const SensorSkeletons& in, int n, double* raw) {
  if (!in.confidence) return;
  for (int s = 0; s < in.sensors; ++s) {
    const std::uint8_t* st = states_of(in, s, n);
    const double* c = in.confidence + static_cast<std::size_t>(s) * n;
    double* w = raw + static_cast<std::size_t>(s) * n;
    for (int j = 0; j < n; ++j)
      if (st[j] != 0) w[j] *= c[j];
  }
}

/// raw *= state_weights[state], joint by joint.
inline void multiply_state_weights(const SensorSkeletons& in, int n, const double* state_weights, double* raw) {
  const std::size_t count = static_cast<std::size_t>(in.sensors) * n;
  for (std::size_t i = 0; i < count; ++i) raw[i] *= state_weights[in.states[i]];
}

/// raw = each sensor's terms (from `terms`, K x N, or else `term(positions, states, out)` sensor by
/// sensor) x the state weight x the confidence: the weights of the methods built on confidence terms.
template <class Term>
void weigh_terms(const WeightContext& c, const SensorSkeletons& in, const double* terms, Term term, double* raw) {
  const int n = c.joints();
  const std::size_t kn = static_cast<std::size_t>(in.sensors) * n;
  if (terms) std::copy(terms, terms + kn, raw);
  else
    for (int s = 0; s < in.sensors; ++s) term(positions_of(in, s, n), states_of(in, s, n), raw + static_cast<std::size_t>(s) * n);
  multiply_state_weights(in, n, c.state_weights(), raw);
  multiply_confidence(in, n, raw);
}

/// A method that needs none of the interface's steps but weigh() derives from this.
struct StatelessWeights {
  void check(const WeightContext&, const SensorSkeletons&) const {}
  void prepare(const WeightContext&, const SensorSkeletons&, int) {}
  SensorSkeletons view(const WeightContext&, const SensorSkeletons& in) { return in; }
  void finish(const WeightContext&, const FusedSkeletonView&) {}
  void reset() {}
};

}  // namespace mvmocap::detail
