// Calibration that needs no PCL: the skeleton-based initial guess, the floor-aligned world frame and
// the ICP options' checks.
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "mvmocap/calibration.hpp"

namespace mvmocap {

void IcpOptions::validate() const {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) throw std::invalid_argument(std::string(name) + " must be finite and > 0");
  };
  if (!(std::isfinite(voxel_size) && voxel_size >= 0.0)) throw std::invalid_argument("voxel_size must be >= 0");
  positive(max_correspondence_distance, "max_correspondence_distance");
  positive(transformation_epsilon, "transformation_epsilon");
  if (max_iterations < 1) throw std::invalid_argument("max_iterations must be >= 1");
  if (!(min_fitness >= 0.0 && min_fitness <= 1.0)) throw std::invalid_argument("min_fitness must be in [0, 1]");
  if (!(std::isfinite(max_rmse) && max_rmse >= 0.0)) throw std::invalid_argument("max_rmse must be >= 0");
  if (normal_neighbours < 3) throw std::invalid_argument("normal_neighbours must be >= 3");
}

SkeletonCalibration calibrate_from_skeletons(const double* pa, const std::uint8_t* sa, const double* pb,
                                             const std::uint8_t* sb, int frames, int joints,
                                             const SkeletonCalibrationOptions& o) {
  if (frames < 1 || joints < 1) throw std::invalid_argument("positions: need at least one frame of joints");
  if (!(std::isfinite(o.inlier_threshold) && o.inlier_threshold > 0.0))
    throw std::invalid_argument("inlier_threshold must be finite and > 0");
  std::vector<Eigen::Vector3d> a, b;
  for (std::size_t i = 0; i < static_cast<std::size_t>(frames) * joints; ++i) {
    if (sa[i] != 2 || sb[i] != 2) continue;
    const Eigen::Vector3d x(pa[3 * i], pa[3 * i + 1], pa[3 * i + 2]), y(pb[3 * i], pb[3 * i + 1], pb[3 * i + 2]);
    if (!x.allFinite() || !y.allFinite())
      throw std::invalid_argument("positions: NaN or inf at a Tracked joint (frame " + std::to_string(i / joints) +
                                  ", joint " + std::to_string(i % joints) + ")");
    a.push_back(x);
    b.push_back(y);
  }
  SkeletonCalibration out;
  out.correspondences = static_cast<int>(a.size());
  if (out.correspondences < o.min_correspondences)
    throw std::invalid_argument("too few joints Tracked by both sensors at the same time: " +
                                std::to_string(out.correspondences) + ", at least " +
                                std::to_string(o.min_correspondences) + " needed (record longer, or where both see the person)");
  Points3 src(out.correspondences, 3), dst(out.correspondences, 3);
  for (int i = 0; i < out.correspondences; ++i) {
    src.row(i) = b[i].transpose();
    dst.row(i) = a[i].transpose();
  }
  RansacOptions ransac;
  ransac.enabled = true;
  ransac.inlier_threshold = o.inlier_threshold;
  ransac.max_iterations = 2000;
  ransac.seed = o.seed;
  out.fit = fit_rigid(src, dst, {}, ransac);
  out.used = out.fit.num_inliers;
  return out;
}

Transform floor_aligned_world(const FloorPlane& floor) {
  const Eigen::Vector3d y = floor.normal.normalized();
  const Eigen::Vector3d origin = -floor.offset * y;  // the sensor's foot point on the floor
  Eigen::Vector3d z = Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ().dot(y) * y;
  if (z.norm() < 1e-6) throw CalibrationError("the sensor looks straight along the floor normal: no heading");
  z.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  return Transform(r, -r * origin);
}

}  // namespace mvmocap
