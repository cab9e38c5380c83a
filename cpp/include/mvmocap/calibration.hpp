#pragma once
// Calibration (paper sections 3.2 and 4.1): point clouds, ICP refinement of a sensor's pose,
// skeleton-based initial guesses and the floor. PCL does the work inside; this header shows
// only Eigen and the standard library.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "mvmocap/geometry.hpp"

namespace mvmocap {

/// A calibration that ran but whose result cannot be trusted (too little overlap, no convergence,
/// a large residual): refused rather than returned.
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads a point cloud (.pcd or .ply, by extension); NaN points (an organized cloud's holes) are
/// dropped. IoError naming the file when it cannot be read.
Points3 read_point_cloud(const std::string& path);
/// Writes .pcd (binary) or .ply (binary), by extension, atomically.
void write_point_cloud(const std::string& path, const Points3& points);
/// One point per occupied cube of `voxel_size` metres (their centroid).
Points3 voxel_downsample(const Points3& points, double voxel_size);

enum class IcpMethod { PointToPoint, PointToPlane };

struct IcpOptions {
  IcpMethod method = IcpMethod::PointToPlane;
  double voxel_size = 0.01;                  ///< metres; 0: use the clouds as they are
  /// The coarsest correspondence distance; the schedule halves it down to 2 x voxel_size (just
  /// this one level when voxel_size is 0), each level on a grid of max(voxel_size, distance / 8).
  /// Correspondences beyond the level's distance are rejected.
  double max_correspondence_distance = 0.5;
  int max_iterations = 30;                   ///< per level
  double transformation_epsilon = 1e-9;      ///< convergence: squared change of the transform
  double min_fitness = 0.3;                  ///< refuse below this fraction of matched source points
  double max_rmse = 0.0;                     ///< refuse above this inlier RMSE; 0: 2 x final distance / 3
  int normal_neighbours = 20;                ///< point-to-plane: neighbours for each normal
  void validate() const;
};

struct IcpResult {
  Transform T_target_source;  ///< maps source points onto the target cloud
  double fitness = 0.0; ///< fraction of (downsampled) source points with a target point within the final distance
  double rmse = 0.0;    ///< RMS distance of those correspondences, metres
  int iterations = 0;   ///< over all levels
  bool converged = false;
  int source_points = 0, target_points = 0;  ///< after downsampling
  /// How well the matched correspondences pin the result down: the Gauss-Newton Hessian of the
  /// final residuals (point-to-plane: along the target's normals; point-to-point: all three axes)
  /// over a left perturbation of T_target_source in the target's frame, [rotation (rad),
  /// translation (m)], divided by the residuals' variance (at least 1 mm squared). Correspondences
  /// of one surface are not independent: scale it down before taking it as a covariance. A flat
  /// overlap (only the floor) leaves three directions near zero.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
};

/// Refines `init` (source -> target). Throws std::invalid_argument for bad options or clouds
/// with too few points, CalibrationError when the result is not trustworthy.
IcpResult icp(const Points3& source, const Points3& target, const Transform& init = Transform(),
              const IcpOptions& options = {});

struct SkeletonCalibrationOptions {
  double inlier_threshold = 0.08;  ///< metres, for RANSAC
  int min_correspondences = 30;
  std::uint64_t seed = 0;
};

struct SkeletonCalibration {
  RigidFit fit;              ///< transform maps sensor b's coordinates into sensor a's
  int correspondences = 0;   ///< joint pairs Tracked in both
  int used = 0;              ///< inliers the final fit used
};

/// From F simultaneous frames of two sensors seeing the same person: positions F x N x 3 and
/// states F x N each. Joints Tracked by both are correspondences; RANSAC, then a least-squares
/// refit on the inliers. std::invalid_argument when fewer than min_correspondences qualify or
/// they are degenerate (a person who never moves their arms off one line).
SkeletonCalibration calibrate_from_skeletons(const double* positions_a, const std::uint8_t* states_a,
                                             const double* positions_b, const std::uint8_t* states_b,
                                             int frames, int joints, const SkeletonCalibrationOptions& options = {});

struct FloorPlane {
  Eigen::Vector3d normal;  ///< unit, pointing up (towards the sensor)
  double offset = 0.0;     ///< normal . x + offset = 0 on the plane
  int inliers = 0;
};

/// The floor: the largest plane found by RANSAC among the points whose normal-agnostic plane is
/// roughly perpendicular to `up_hint` (the sensor's up, e.g. (0,1,0) in Kinect camera space).
/// CalibrationError when none holds at least 5 % of the points.
FloorPlane find_floor(const Points3& points, const Eigen::Vector3d& up_hint = Eigen::Vector3d::UnitY(),
                      double threshold = 0.02, double max_tilt_deg = 30.0);
/// A pose graph on SE(3): nodes are sensors' poses T_world_node; an edge measures one sensor's
/// pose in another's frame (an ICP result, T_from_to), a prior one sensor's pose in the world (a
/// skeleton fit), a plane constraint says that a plane seen by one sensor in its own frame (its
/// floor) is a given plane of the world. Every error lives in the perturbation
/// T -> (exp([w]x) R, exp([w]x) t + v) in the left frame, ordered [w (rad), v (m)].
struct PoseGraphEdge {
  int from = 0, to = 0;  ///< node indices
  Transform T_from_to;   ///< maps `to`'s coordinates into `from`'s
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();  ///< in `from`'s frame
};

struct PosePrior {
  int node = 0;
  Transform T_world_node;
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();  ///< in the world frame
};

struct PlaneConstraint {
  int node = 0;
  FloorPlane in_node;   ///< normal . x + offset = 0 in the node's frame
  FloorPlane in_world;  ///< the same plane in the world
  double angle_sigma = 0.002;   ///< radians
  double offset_sigma = 0.005;  ///< metres
};

struct PoseGraphOptions {
  int max_iterations = 100;
  double tolerance = 1e-12;  ///< stop when the cost's relative decrease is below this
};

struct PoseGraphResult {
  std::vector<Transform> poses;  ///< T_world_node, one per node
  /// Per node: its pose's 6x6 covariance ([rotation, translation] in the world frame) from the
  /// solution's Hessian; zero for fixed nodes.
  std::vector<Eigen::Matrix<double, 6, 6>> covariance;
  double initial_cost = 0.0, final_cost = 0.0;  ///< sums of squared, information-weighted errors
  int iterations = 0;
};

/// Solves the graph jointly (Levenberg-Marquardt from `initial`), the nodes in `fixed` held where
/// they are (at least one, or priors, to fix the gauge). std::invalid_argument for edges or priors
/// naming a node out of range, a graph that leaves a free node unconstrained in some direction.
PoseGraphResult optimize_pose_graph(const std::vector<Transform>& initial, const std::vector<int>& fixed,
                                    const std::vector<PoseGraphEdge>& edges, const std::vector<PosePrior>& priors = {},
                                    const std::vector<PlaneConstraint>& planes = {},
                                    const PoseGraphOptions& options = {});

/// T_world_reference for a floor-aligned world: Y along the floor normal, origin on the floor
/// below the reference sensor, the world's Z the sensor's viewing direction projected on the floor.
Transform floor_aligned_world(const FloorPlane& floor);

}  // namespace mvmocap
