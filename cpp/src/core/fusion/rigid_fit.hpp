#pragma once
// Private: the rigid option, for any method (docs/method.md, "Rigid output"): the fused frame's
// joints moved until every bone has the profile's length, the less confident joint of a bone the more.
#include <cmath>
#include <cstdint>
#include <vector>

#include "mvmocap/fusion.hpp"
#include "mvmocap/profile.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {

/// Position-based projection on the tree of bones: each of `iterations` passes moves a bone's two
/// joints along it until it has the profile's length, in inverse proportion to their confidences
/// (a joint seen well moves little); a last pass from the root outwards makes every length exact,
/// each child placed on the line from its (final) parent through where the passes left it.
inline void rigid_fit(const SkeletonModel& model, const BodyProfile& profile, int iterations,
                      const FusedSkeletonView& out, const double* confidence) {
  const std::vector<int>& parents = model.parents();
  const std::vector<double>& lengths = profile.bone_lengths();
  double* p = out.positions;
  const std::uint8_t* s = out.states;
  auto bone = [&](int j, double* d) {  // child - parent, its length; 0 when the bone is not there
    const int a = parents[j];
    if (a < 0 || !s[j] || !s[a] || !std::isfinite(lengths[j])) return 0.0;
    double len2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      d[c] = p[3 * j + c] - p[3 * a + c];
      len2 += d[c] * d[c];
    }
    return len2 > 1e-18 ? std::sqrt(len2) : 0.0;
  };
  double d[3];
  for (int pass = 0; pass < iterations; ++pass)
    for (int j : model.topological_order()) {
      const double len = bone(j, d);
      if (len == 0.0) continue;
      const int a = parents[j];
      const double wa = 1.0 / (confidence[a] + 1e-3), wb = 1.0 / (confidence[j] + 1e-3);
      const double step = (len - lengths[j]) / (len * (wa + wb));
      for (int c = 0; c < 3; ++c) {
        p[3 * a + c] += wa * step * d[c];
        p[3 * j + c] -= wb * step * d[c];
      }
    }
  for (int j : model.topological_order()) {
    const double len = bone(j, d);
    if (len == 0.0) continue;
    const int a = parents[j];
    for (int c = 0; c < 3; ++c) p[3 * j + c] = p[3 * a + c] + d[c] * (lengths[j] / len);
  }
}

}  // namespace mvmocap::detail
