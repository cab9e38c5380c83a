// ICP refinement and the floor, with PCL (with pointcloud.cpp, the only files that include it).
#include "mvmocap/calibration.hpp"

#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <cmath>
#include <string>
#include <type_traits>

namespace mvmocap {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
constexpr float kMinNormalCos = 0.7f;  // 45 degrees
using NormalCloud = pcl::PointCloud<pcl::PointNormal>;

Cloud::Ptr to_cloud(const Points3& p) {
  Cloud::Ptr c(new Cloud);
  c->reserve(p.rows());
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    if (p.row(i).allFinite())
      c->push_back(pcl::PointXYZ(static_cast<float>(p(i, 0)), static_cast<float>(p(i, 1)), static_cast<float>(p(i, 2))));
  return c;
}

Points3 to_points(const Cloud& c) {
  Points3 p(static_cast<Eigen::Index>(c.size()), 3);
  for (std::size_t i = 0; i < c.size(); ++i) p.row(static_cast<Eigen::Index>(i)) << c[i].x, c[i].y, c[i].z;
  return p;
}

Cloud::Ptr downsample(const Cloud::Ptr& c, double voxel) {
  if (voxel <= 0.0) return c;
  Cloud::Ptr out(new Cloud);
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(c);
  grid.setLeafSize(static_cast<float>(voxel), static_cast<float>(voxel), static_cast<float>(voxel));
  grid.filter(*out);
  return out;
}

NormalCloud::Ptr with_normals(const Cloud::Ptr& c, int neighbours) {
  pcl::PointCloud<pcl::Normal> normals;
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne;  // multithreaded
  ne.setInputCloud(c);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  ne.setSearchMethod(tree);
  ne.setKSearch(neighbours);
  ne.setViewPoint(0.0f, 0.0f, 0.0f);
  ne.compute(normals);
  NormalCloud::Ptr out(new NormalCloud);
  out->reserve(c->size());
  for (std::size_t i = 0; i < c->size(); ++i) {
    if (!std::isfinite(normals[i].normal_x)) continue;  // too few neighbours: no plane
    pcl::PointNormal p;
    p.x = (*c)[i].x, p.y = (*c)[i].y, p.z = (*c)[i].z;
    p.normal_x = normals[i].normal_x, p.normal_y = normals[i].normal_y, p.normal_z = normals[i].normal_z;
    out->push_back(p);
  }
  return out;
}

Eigen::Matrix4f to_matrix4f(const Transform& t) { return t.matrix().cast<float>(); }

Transform from_matrix4f(const Eigen::Matrix4f& m) {
  // Re-orthonormalise the float result before it becomes a Transform.
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>().cast<double>();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d rot = svd.matrixU() * svd.matrixV().transpose();
  if (rot.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1.0;
    rot = u * svd.matrixV().transpose();
  }
  return Transform(rot, m.topRightCorner<3, 1>().cast<double>());
}

// Nearest neighbours bounded by the correspondence distance: PCL's default unbounded search
// costs ~20x more for source points outside the overlap. Multithreaded.
template <typename PointT>
class BoundedCorrespondences : public pcl::registration::CorrespondenceEstimation<PointT, PointT, float> {
 public:
  using Base = pcl::registration::CorrespondenceEstimation<PointT, PointT, float>;
  using Ptr = pcl::shared_ptr<BoundedCorrespondences>;

  void determineCorrespondences(pcl::Correspondences& out, double max_distance) override {
    if (!this->initCompute()) return;
    const auto& indices = *this->indices_;
    const auto& input = *this->input_;
    const auto& tree = this->tree_;
    std::vector<pcl::Correspondence> found(indices.size());
    std::vector<char> ok(indices.size(), 0);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(indices.size()); ++i) {
      pcl::Indices index;
      std::vector<float> dist2;
      // A degenerate overlap (one plane) makes the point-to-plane solve singular: its NaN motion
      // must end in no correspondences (then an error), not in a search for a NaN point.
      if (!pcl::isFinite(input[indices[i]])) continue;
      if (tree->radiusSearch(input[indices[i]], max_distance, index, dist2, 1) > 0) {
        if constexpr (std::is_same_v<PointT, pcl::PointNormal>) {
          // A match on a surface facing another way (an occluding edge, the other side of a
          // box) is not a correspondence: it would pull the fit off.
          const PointT& p = input[indices[i]];
          const PointT& q = (*this->target_)[index[0]];
          if (p.normal_x * q.normal_x + p.normal_y * q.normal_y + p.normal_z * q.normal_z < kMinNormalCos) continue;
        }
        found[i] = pcl::Correspondence(indices[i], index[0], dist2[0]);
        ok[i] = 1;
      }
    }
    out.clear();
    out.reserve(indices.size());
    for (std::size_t i = 0; i < indices.size(); ++i)
      if (ok[i]) out.push_back(found[i]);
    this->deinitCompute();
  }

  void determineReciprocalCorrespondences(pcl::Correspondences& out, double max_distance) override {
    Base::determineReciprocalCorrespondences(out, max_distance);
  }

  typename pcl::registration::CorrespondenceEstimationBase<PointT, PointT, float>::Ptr clone() const override {
    return pcl::make_shared<BoundedCorrespondences>(*this);
  }
};

// PCL's ICP, with the iteration count it keeps to itself.
template <typename Base>
struct Counted : Base {
  int iterations() const { return this->nr_iterations_; }
};

// One level of the schedule; returns whether it stopped on a criterion other than the iteration cap.
template <typename Engine, typename CloudPtr>
bool run_level(Engine& icp, const CloudPtr& source, const CloudPtr& target, double distance, const IcpOptions& o,
               Eigen::Matrix4f& guess, int& iterations) {
  using Point = typename CloudPtr::element_type::PointType;
  icp.setCorrespondenceEstimation(pcl::make_shared<BoundedCorrespondences<Point>>());
  icp.setInputSource(source);
  icp.setInputTarget(target);
  icp.setMaxCorrespondenceDistance(distance);
  icp.setMaximumIterations(o.max_iterations);
  icp.setTransformationEpsilon(o.transformation_epsilon);
  icp.setEuclideanFitnessEpsilon(1e-12);
  typename CloudPtr::element_type aligned;
  icp.align(aligned, guess);
  guess = icp.getFinalTransformation();
  iterations += icp.iterations();
  using State = pcl::registration::DefaultConvergenceCriteria<float>::ConvergenceState;
  const State state = icp.getConvergeCriteria()->getConvergenceState();
  return icp.hasConverged() && state != State::CONVERGENCE_CRITERIA_ITERATIONS &&
         state != State::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES &&
         state != State::CONVERGENCE_CRITERIA_FAILURE_AFTER_MAX_ITERATIONS;
}

}  // namespace

Points3 voxel_downsample(const Points3& points, double voxel_size) {
  if (!(std::isfinite(voxel_size) && voxel_size > 0.0)) throw std::invalid_argument("voxel_size must be > 0");
  return to_points(*downsample(to_cloud(points), voxel_size));
}

IcpResult icp(const Points3& source, const Points3& target, const Transform& init, const IcpOptions& o) {
  o.validate();
  const Cloud::Ptr full_src = to_cloud(source), full_tgt = to_cloud(target);
  // The schedule: halve the distance down to 2 x voxel (one level without downsampling). Coarse
  // levels run on coarser grids (an eighth of their distance), so only the last ones see every voxel.
  std::vector<double> levels{o.max_correspondence_distance};
  if (o.voxel_size > 0.0)
    while (levels.back() / 2.0 >= 2.0 * o.voxel_size) levels.push_back(levels.back() / 2.0);
  auto grid_of = [&](double distance) { return o.voxel_size > 0.0 ? std::max(o.voxel_size, distance / 8.0) : 0.0; };
  // PCL's own console messages ("not enough correspondences") would only repeat what the
  // checks below report as errors.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);

  IcpResult result;
  Eigen::Matrix4f guess = to_matrix4f(init);
  bool converged = false;
  Cloud::Ptr src, tgt;
  double grid = -1.0;
  Counted<pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal>> plane;
  Counted<pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ>> point;
  NormalCloud::Ptr sn, tn;
  constexpr std::size_t kMinPoints = 30;
  for (double d : levels) {
    if (grid_of(d) != grid) {  // a new grid for this level
      grid = grid_of(d);
      src = downsample(full_src, grid);
      tgt = downsample(full_tgt, grid);
      if (src->size() < kMinPoints || tgt->size() < kMinPoints)
        throw std::invalid_argument("source/target: " + std::to_string(src->size()) + " and " +
                                    std::to_string(tgt->size()) + " points at a " + std::to_string(grid) +
                                    " m grid; ICP needs at least " + std::to_string(kMinPoints) + " each");
      if (o.method == IcpMethod::PointToPlane) {
        sn = with_normals(src, o.normal_neighbours);
        tn = with_normals(tgt, o.normal_neighbours);
      }
    }
    converged = o.method == IcpMethod::PointToPlane ? run_level(plane, sn, tn, d, o, guess, result.iterations)
                                                    : run_level(point, src, tgt, d, o, guess, result.iterations);
  }
  if (!guess.allFinite())
    throw CalibrationError("ICP: the overlap does not pin the pose down (a single plane, such as only the floor, "
                           "leaves it free along the plane)");
  result.source_points = static_cast<int>(src->size());
  result.target_points = static_cast<int>(tgt->size());
  result.T_target_source = from_matrix4f(guess);
  result.converged = converged;

  // Fitness and RMSE at the finest distance, measured here rather than trusted from PCL.
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(tgt);
  const double limit = levels.back();
  std::vector<int> index(1);
  std::vector<float> dist2(1);
  double sum2 = 0.0;
  int matched = 0;
  // The information: J^T J of each match's residual under a left perturbation [w, v] of the
  // result (a moved point q goes to q + w x q + v): point-to-plane along the target's normal,
  // n . (w x q + v) = (q x n) . w + n . v; point-to-point all three axes.
  pcl::KdTreeFLANN<pcl::PointNormal> normal_tree;
  if (o.method == IcpMethod::PointToPlane) normal_tree.setInputCloud(tn);
  Eigen::Matrix<double, 6, 6> hessian = Eigen::Matrix<double, 6, 6>::Zero();
  for (const auto& p : *src) {
    const Eigen::Vector3d q = result.T_target_source.apply(Eigen::Vector3d(p.x, p.y, p.z));
    const pcl::PointXYZ moved(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
    if (tree.nearestKSearch(moved, 1, index, dist2) == 1 && dist2[0] <= limit * limit) {
      sum2 += dist2[0];
      ++matched;
      if (o.method == IcpMethod::PointToPlane) {
        pcl::PointNormal at;
        at.x = moved.x, at.y = moved.y, at.z = moved.z;
        if (normal_tree.nearestKSearch(at, 1, index, dist2) != 1) continue;
        const auto& t = (*tn)[index[0]];
        const Eigen::Vector3d normal(t.normal_x, t.normal_y, t.normal_z);
        Eigen::Matrix<double, 6, 1> j;
        j << q.cross(normal), normal;
        hessian.noalias() += j * j.transpose();
      } else {
        Eigen::Matrix<double, 3, 6> j;
        j << -(Eigen::Matrix3d() << 0, -q.z(), q.y(), q.z(), 0, -q.x(), -q.y(), q.x(), 0).finished(),
            Eigen::Matrix3d::Identity();
        hessian.noalias() += j.transpose() * j;
      }
    }
  }
  result.fitness = static_cast<double>(matched) / static_cast<double>(src->size());
  result.rmse = matched ? std::sqrt(sum2 / matched) : 0.0;
  result.information = hessian / std::max(result.rmse * result.rmse, 1e-6);
  result.T_target_source = Transform(result.T_target_source.rotation(), result.T_target_source.translation(), result.rmse);
  const double max_rmse = o.max_rmse > 0.0 ? o.max_rmse : 2.0 * limit / 3.0;
  char buffer[256];
  if (result.fitness < o.min_fitness) {
    std::snprintf(buffer, sizeof buffer,
                  "ICP: the clouds overlap too little: %.0f %% of the source points have a target point within "
                  "%.3f m (at least %.0f %% needed); check the initial guess",
                  100.0 * result.fitness, limit, 100.0 * o.min_fitness);
    throw CalibrationError(buffer);
  }
  if (!result.converged) {
    std::snprintf(buffer, sizeof buffer, "ICP did not converge in %d iterations per level (fitness %.2f, RMSE %.4f m)",
                  o.max_iterations, result.fitness, result.rmse);
    throw CalibrationError(buffer);
  }
  if (result.rmse > max_rmse) {
    std::snprintf(buffer, sizeof buffer, "ICP: inlier RMSE %.4f m exceeds %.4f m: the alignment is not trustworthy",
                  result.rmse, max_rmse);
    throw CalibrationError(buffer);
  }
  return result;
}

FloorPlane find_floor(const Points3& points, const Eigen::Vector3d& up_hint, double threshold, double max_tilt_deg) {
  Cloud::Ptr cloud = downsample(to_cloud(points), threshold / 2.0);
  if (cloud->size() < 100) throw std::invalid_argument("points: too few to find a floor");
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(threshold);
  seg.setMaxIterations(2000);
  const Eigen::Vector3d up = up_hint.normalized();
  seg.setAxis(up.cast<float>());
  seg.setEpsAngle(max_tilt_deg * 3.14159265358979323846 / 180.0);
  // Several horizontal planes (floor, table tops, ceiling): keep taking the largest until the
  // one farthest down along `up` among the big ones is found.
  FloorPlane best;
  bool found = false;
  Cloud::Ptr rest = cloud;
  for (int round = 0; round < 4 && rest->size() >= 100; ++round) {
    pcl::ModelCoefficients coeff;
    pcl::PointIndices inliers;
    seg.setInputCloud(rest);
    seg.segment(inliers, coeff);
    if (inliers.indices.size() < 0.05 * cloud->size()) break;
    Eigen::Vector3d n(coeff.values[0], coeff.values[1], coeff.values[2]);
    double d = coeff.values[3];
    const double norm = n.norm();
    n /= norm;
    d /= norm;
    if (d < 0.0) n = -n, d = -d;  // the sensor (origin) above the plane
    if (n.dot(up) > 0.0 && (!found || d > best.offset)) {  // lower: farther from the sensor along -up
      best.normal = n;
      best.offset = d;
      best.inliers = static_cast<int>(inliers.indices.size());
      found = true;
    }
    Cloud::Ptr next(new Cloud);
    std::vector<bool> drop(rest->size(), false);
    for (int i : inliers.indices) drop[i] = true;
    for (std::size_t i = 0; i < rest->size(); ++i)
      if (!drop[i]) next->push_back((*rest)[i]);
    rest = next;
  }
  if (!found) throw CalibrationError("no floor found: no horizontal plane holds 5 % of the points below the sensor");
  return best;
}

}  // namespace mvmocap
