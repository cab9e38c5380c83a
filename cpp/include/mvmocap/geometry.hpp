#pragma once
// Rigid transforms and their least-squares estimation from point pairs.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace mvmocap {

using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// A proper rigid transform x' = R x + t (never a reflection), with the RMS residual of the fit
/// that produced it (0 when it was not fitted).
class Transform {
 public:
  Transform() = default;
  Transform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation, double rms = 0.0);
  /// From a 4x4 homogeneous matrix; std::invalid_argument unless its top-left block is a rotation
  /// (orthonormal, det +1, to 1e-6) and its last row is (0 0 0 1).
  static Transform from_matrix(const Eigen::Matrix4d& matrix);

  const Eigen::Matrix3d& rotation() const { return rotation_; }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Matrix4d matrix() const;
  double rms() const { return rms_; }

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return rotation_ * p + translation_; }
  Points3 apply(const Points3& points) const;
  Transform inverse() const;
  /// (a * b) applies b first, then a. Its rms is the two residuals added in quadrature (a pose
  /// put together from independent fits, such as a rig's T_world_reference * T_reference_sensor).
  Transform operator*(const Transform& other) const;

 private:
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
  double rms_ = 0.0;
};

struct RansacOptions {
  bool enabled = false;
  double inlier_threshold = 0.05;  ///< metres: a pair is an inlier when |R s + t - d| <= this
  int max_iterations = 1000;
  double confidence = 0.999;  ///< stop early once this probability of an all-inlier sample is reached
  std::uint64_t seed = 0;
};

struct RigidFit {
  Transform transform;            ///< maps src onto dst; .rms() over the inliers, weighted
  std::vector<bool> inliers;      ///< per pair; all true without RANSAC
  int num_inliers = 0;
};

/// Weighted least-squares rigid fit (Kabsch/Umeyama without scale) mapping src onto dst.
/// src, dst: M x 3 with M >= 3; weights: empty or M non-negative finite values.
/// Throws std::invalid_argument for fewer than 3 (positively weighted) pairs, mismatched sizes,
/// NaN/inf, or points that are (near-)collinear.
RigidFit fit_rigid(const Points3& src, const Points3& dst, const std::vector<double>& weights = {},
                   const RansacOptions& ransac = {});

}  // namespace mvmocap
