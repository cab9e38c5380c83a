#pragma once
// Private: orthonormal body frames built from joints (see BodyFrameDef).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {

struct BodyFrame {
  Eigen::Vector3d up, right, forward;
  bool valid = false;

  const Eigen::Vector3d& axis(FrameAxis a) const {
    return a == FrameAxis::Up ? up : (a == FrameAxis::Right ? right : forward);
  }
};

inline Eigen::Vector3d joint_position(const double* positions, int j) {
  return Eigen::Vector3d(positions[3 * j], positions[3 * j + 1], positions[3 * j + 2]);
}

/// A frame is valid when its four joints are not NotTracked and up and right are not parallel.
inline BodyFrame make_body_frame(const BodyFrameDef& def, const double* positions, const std::uint8_t* states) {
  BodyFrame f;
  if (states[def.up_from] == 0 || states[def.up_to] == 0 || states[def.right_from] == 0 || states[def.right_to] == 0)
    return f;
  const Eigen::Vector3d up = joint_position(positions, def.up_to) - joint_position(positions, def.up_from);
  const Eigen::Vector3d right = joint_position(positions, def.right_to) - joint_position(positions, def.right_from);
  const double up_norm = up.norm();
  if (!(up_norm > 1e-9)) return f;
  f.up = up / up_norm;
  Eigen::Vector3d r = right - right.dot(f.up) * f.up;
  const double r_norm = r.norm();
  if (!(r_norm > 0.1 * right.norm()) || !(r_norm > 1e-9)) return f;  // right nearly along up
  f.right = r / r_norm;
  f.forward = f.up.cross(f.right);
  f.valid = true;
  return f;
}

}  // namespace mvmocap::detail
