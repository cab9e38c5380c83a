#pragma once
// Private: orthonormal body frames built from joints (see BodyFrameDef), for one skeleton or for
// several at once (lanes.hpp).
#include <Eigen/Core>
#include <cstdint>

#include "lanes.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {
namespace {  // internal linkage: see confidence_kernels.hpp

/// The axes as plain arrays, indexed by FrameAxis (Up, Right, Forward): this runs for every
/// skeleton the confidence model weighs. The axes are meaningless where the frame is not valid.
template <class V>
struct BodyFrameOf {
  V axis[3][3];
  MaskOf<V> valid;

  Eigen::Vector3d forward() const { return Eigen::Vector3d(axis[2][0], axis[2][1], axis[2][2]); }  // V = double
};
using BodyFrame = BodyFrameOf<double>;

/// A frame is valid where its four joints are not NotTracked (`tracked`: all four are) and up
/// and right are not parallel. p: joint n's coordinate c at p[3n + c].
template <class V>
inline BodyFrameOf<V> make_body_frame(const BodyFrameDef& def, const V* p, MaskOf<V> tracked) {
  BodyFrameOf<V> f;
  f.valid = tracked;
  if (!Lanes<V>::any(f.valid)) return f;
  const V* a = p + 3 * def.up_from;
  const V* b = p + 3 * def.up_to;
  const V* c = p + 3 * def.right_from;
  const V* d = p + 3 * def.right_to;
  V up[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const V right[3] = {d[0] - c[0], d[1] - c[1], d[2] - c[2]};
  const V up_norm = Lanes<V>::sqrt(dot3(up, up));
  const V inv_up = 1.0 / up_norm;
  for (V& u : up) u *= inv_up;
  const V along = dot3(right, up);
  const V r[3] = {right[0] - along * up[0], right[1] - along * up[1], right[2] - along * up[2]};
  const V r_squared = dot3(r, r), right_squared = dot3(right, right);
  // Valid unless up is degenerate or right nearly along up.
  f.valid = f.valid & (up_norm > 1e-9) & (r_squared > 0.01 * right_squared) & (r_squared > 1e-18);
  const V inv_r = 1.0 / Lanes<V>::sqrt(r_squared);
  for (int k = 0; k < 3; ++k) {
    f.axis[0][k] = up[k];
    f.axis[1][k] = r[k] * inv_r;
  }
  const V* u = f.axis[0];
  const V* v = f.axis[1];
  f.axis[2][0] = u[1] * v[2] - u[2] * v[1];  // forward = up x right
  f.axis[2][1] = u[2] * v[0] - u[0] * v[2];
  f.axis[2][2] = u[0] * v[1] - u[1] * v[0];
  return f;
}

/// One skeleton's frame from its states.
inline BodyFrame make_body_frame(const BodyFrameDef& def, const double* p, const std::uint8_t* states) {
  return make_body_frame<double>(
      def, p, states[def.up_from] != 0 && states[def.up_to] != 0 && states[def.right_from] != 0 && states[def.right_to] != 0);
}

}  // namespace
}  // namespace mvmocap::detail
