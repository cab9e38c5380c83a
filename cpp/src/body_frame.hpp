#pragma once
// Private: orthonormal body frames built from joints (see BodyFrameDef).
#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {

/// The axes as plain arrays, indexed by FrameAxis (Up, Right, Forward): this runs for every
/// skeleton the confidence model weighs.
struct BodyFrame {
  double axis[3][3];
  bool valid;

  Eigen::Vector3d forward() const { return Eigen::Vector3d(axis[2][0], axis[2][1], axis[2][2]); }
};

/// A frame is valid when its four joints are not NotTracked and up and right are not parallel.
inline BodyFrame make_body_frame(const BodyFrameDef& def, const double* p, const std::uint8_t* states) {
  BodyFrame f;
  f.valid = false;
  if (states[def.up_from] == 0 || states[def.up_to] == 0 || states[def.right_from] == 0 || states[def.right_to] == 0)
    return f;
  const double* a = p + 3 * def.up_from;
  const double* b = p + 3 * def.up_to;
  const double* c = p + 3 * def.right_from;
  const double* d = p + 3 * def.right_to;
  double up[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double right[3] = {d[0] - c[0], d[1] - c[1], d[2] - c[2]};
  const double up_norm = std::sqrt(up[0] * up[0] + up[1] * up[1] + up[2] * up[2]);
  if (!(up_norm > 1e-9)) return f;
  const double inv_up = 1.0 / up_norm;
  for (double& u : up) u *= inv_up;
  const double along = right[0] * up[0] + right[1] * up[1] + right[2] * up[2];
  const double r[3] = {right[0] - along * up[0], right[1] - along * up[1], right[2] - along * up[2]};
  const double r_squared = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
  const double right_squared = right[0] * right[0] + right[1] * right[1] + right[2] * right[2];
  if (!(r_squared > 0.01 * right_squared) || !(r_squared > 1e-18)) return f;  // right nearly along up
  const double inv_r = 1.0 / std::sqrt(r_squared);
  for (int k = 0; k < 3; ++k) {
    f.axis[0][k] = up[k];
    f.axis[1][k] = r[k] * inv_r;
  }
  const double* u = f.axis[0];
  const double* v = f.axis[1];
  f.axis[2][0] = u[1] * v[2] - u[2] * v[1];  // forward = up x right
  f.axis[2][1] = u[2] * v[0] - u[0] * v[2];
  f.axis[2][2] = u[0] * v[1] - u[1] * v[0];
  f.valid = true;
  return f;
}

}  // namespace mvmocap::detail
