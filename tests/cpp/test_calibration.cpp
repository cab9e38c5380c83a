#include <gtest/gtest.h>
#include <mvmocap/calibration.hpp>
#include <mvmocap/capture.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

using namespace mvmocap;

namespace {

const std::string kBunny = std::string(MVMOCAP_SOURCE_DIR) + "/tests/data/pointclouds/bun0.pcd";

double angle_deg(const Transform& t) {
  return std::acos(std::clamp((t.rotation().trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / 3.14159265358979323846;
}

}  // namespace

TEST(Calibration, IcpRecoversAKnownMotionAndReportsItsQuality) {
  const Points3 bunny = read_point_cloud(kBunny);
  ASSERT_EQ(bunny.rows(), 397);
  const Transform motion(Eigen::AngleAxisd(0.08, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(),
                         Eigen::Vector3d(0.01, -0.004, 0.006));
  IcpOptions o;
  o.voxel_size = 0.0;
  o.max_correspondence_distance = 0.05;
  o.max_iterations = 100;
  for (IcpMethod method : {IcpMethod::PointToPlane, IcpMethod::PointToPoint}) {
    o.method = method;
    const IcpResult r = icp(bunny, motion.apply(bunny), Transform(), o);
    const Transform error = motion.inverse() * r.T_target_source;
    EXPECT_TRUE(r.converged);
    EXPECT_GT(r.fitness, 0.99);
    EXPECT_LT(angle_deg(error), 0.05);
    EXPECT_LT(error.translation().norm(), 5e-4);
    EXPECT_GT(r.iterations, 0);
  }
}

TEST(Calibration, IcpRefusesWhatItCannotTrust) {
  const Points3 bunny = read_point_cloud(kBunny);
  Points3 far = bunny;
  far.col(0).array() += 1.0;
  IcpOptions o;
  o.voxel_size = 0.0;
  o.max_correspondence_distance = 0.05;
  EXPECT_THROW(icp(bunny, far, Transform(), o), CalibrationError);
  o.max_iterations = 0;
  EXPECT_THROW(icp(bunny, bunny, Transform(), o), std::invalid_argument);
  EXPECT_THROW(read_point_cloud("/nonexistent/cloud.pcd"), std::runtime_error);
}

TEST(Calibration, SkeletonCalibrationFindsTheRelativePose) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.02);
  const Transform b_to_a(Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitY()).toRotationMatrix(), Eigen::Vector3d(1.0, 0.0, 2.0));
  const int frames = 100, joints = 25;
  std::vector<double> a(frames * joints * 3), b(frames * joints * 3);
  std::vector<std::uint8_t> sa(frames * joints, 2), sb(frames * joints, 2);
  for (int f = 0; f < frames; ++f)
    for (int j = 0; j < joints; ++j) {
      const Eigen::Vector3d p(0.3 * std::sin(0.1 * f + j), 0.06 * j, 2.5 + 0.2 * std::cos(0.07 * f * j));
      const Eigen::Vector3d q = b_to_a.inverse().apply(p);
      for (int c = 0; c < 3; ++c) {
        a[3 * (f * joints + j) + c] = p[c] + noise(rng);
        b[3 * (f * joints + j) + c] = q[c] + noise(rng);
      }
    }
  const SkeletonCalibration c = calibrate_from_skeletons(a.data(), sa.data(), b.data(), sb.data(), frames, joints);
  const Transform error = b_to_a.inverse() * c.fit.transform;
  EXPECT_EQ(c.correspondences, frames * joints);
  EXPECT_LT(angle_deg(error), 1.0);
  EXPECT_LT(error.translation().norm(), 0.02);
  std::fill(sb.begin(), sb.end(), 1);  // only Inferred: nothing to use
  EXPECT_THROW(calibrate_from_skeletons(a.data(), sa.data(), b.data(), sb.data(), frames, joints), std::invalid_argument);
}

namespace {
// OpenNI2's test device (Debian's libopenni2-0 ships it): without it the capture tests cannot run.
bool dummy_device_installed() {
  namespace fs = std::filesystem;
  for (const char* dir : {"/usr/lib/x86_64-linux-gnu/OpenNI2/Drivers", "/usr/lib/aarch64-linux-gnu/OpenNI2/Drivers",
                          "/usr/lib/OpenNI2/Drivers"})
    if (fs::exists(fs::path(dir) / "libDummyDevice.so")) return true;
  return false;
}
// CI installs the driver (scripts/bootstrap.sh --test): there a missing one fails instead of skipping.
bool in_ci() {
  const char* ci = std::getenv("CI");
  return ci && *ci && std::string(ci) != "0" && std::string(ci) != "false";
}
#define SKIP_WITHOUT_DUMMY_DEVICE()                                                                          \
  if (!dummy_device_installed() && in_ci())                                                                  \
    FAIL() << "OpenNI2's Dummy device driver (libDummyDevice) is missing in CI, where it must be installed"; \
  if (!dummy_device_installed())                                                                             \
  GTEST_SKIP() << "OpenNI2's Dummy device driver (libDummyDevice, from Debian's libopenni2-0) is not installed"
}  // namespace

TEST(Capture, DepthToPointsAndTheDummyDevice) {
  std::vector<std::uint16_t> wall(40 * 30, 1500);
  const Intrinsics k{50.0, 50.0, 19.5, 14.5};
  const Points3 p = depth_to_points(wall.data(), 40, 30, k);
  ASSERT_EQ(p.rows(), 40 * 30);
  EXPECT_DOUBLE_EQ(p(0, 2), 1.5);
  EXPECT_GT(p(0, 0), 0.0);  // top-left pixel: the sensor's left (+x) and up (+y) in Kinect space
  EXPECT_GT(p(0, 1), 0.0);
  EXPECT_THROW(depth_to_points(wall.data(), 40, 30, Intrinsics{}), std::invalid_argument);
  SKIP_WITHOUT_DUMMY_DEVICE();
  DepthCamera camera("Dummy");
  const DepthFrame f1 = camera.read(), f2 = camera.read();
  EXPECT_EQ(f1.width, 320);
  EXPECT_EQ(f1.height, 240);
  EXPECT_GT(f2.timestamp_us, f1.timestamp_us);
  EXPECT_FALSE(camera.intrinsics().valid());
  EXPECT_THROW(DepthCamera("no-such-device"), std::runtime_error);
}

TEST(Capture, AnOniRecordingPlaysBackTheFramesRead) {
  SKIP_WITHOUT_DUMMY_DEVICE();
  const std::string path = ::testing::TempDir() + "mvmocap_capture_test.oni";
  std::vector<DepthFrame> read;
  {
    DepthCamera camera("Dummy");
    camera.start_recording(path);
    for (int i = 0; i < 5; ++i) read.push_back(camera.read());
    camera.stop_recording();
  }
  DepthCamera playback(path);
  const int count = playback.recorded_frames();
  ASSERT_GE(count, 4);
  std::vector<DepthFrame> played;
  for (int i = 0; i < count; ++i) played.push_back(playback.read());
  // The last frame read is in the recording, bit for bit, after the one read before it.
  auto index_of = [&](const DepthFrame& f) {
    for (int i = 0; i < count; ++i)
      if (played[i].depth_mm == f.depth_mm) return i;
    return -1;
  };
  const int last = index_of(read.back()), before = index_of(read[read.size() - 2]);
  EXPECT_GE(before, 0);
  EXPECT_GT(last, before);
  EXPECT_THROW(playback.read(), std::runtime_error);  // past its end
  std::remove(path.c_str());
}

namespace {

Transform pose_of(double yaw_deg, const Eigen::Vector3d& at) {
  return Transform(Eigen::AngleAxisd(yaw_deg * 3.14159265358979323846 / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix(), at);
}

Transform nudged(const Transform& t, double angle, const Eigen::Vector3d& by) {
  return Transform(Eigen::AngleAxisd(angle, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() * t.rotation(),
                   t.translation() + by);
}

double distance(const Transform& a, const Transform& b) { return (a.inverse() * b).translation().norm(); }

}  // namespace

TEST(PoseGraph, ALoopOfExactEdgesGivesTheTruthFromAPerturbedStart) {
  // Four sensors on a circle, each edge its neighbour's true pose: the loop closes.
  std::vector<Transform> truth;
  for (int k = 0; k < 4; ++k)
    truth.push_back(pose_of(90.0 * k, Eigen::Vector3d(2.5 * std::sin(k * 1.5707963), 1.0, -2.5 * std::cos(k * 1.5707963))));
  std::vector<PoseGraphEdge> edges;
  for (int k = 0; k < 4; ++k) edges.push_back({k, (k + 1) % 4, truth[k].inverse() * truth[(k + 1) % 4]});
  std::vector<Transform> start = truth;
  for (int k = 1; k < 4; ++k) start[k] = nudged(truth[k], 0.05, Eigen::Vector3d(0.08, -0.03, 0.05));
  const PoseGraphResult r = optimize_pose_graph(start, {0}, edges);
  for (int k = 0; k < 4; ++k) {
    EXPECT_LT(distance(r.poses[k], truth[k]), 1e-6) << k;
    EXPECT_LT(angle_deg(r.poses[k].inverse() * truth[k]), 1e-5) << k;
  }
  EXPECT_LT(r.final_cost, 1e-10);
  EXPECT_GT(r.initial_cost, 1e-3);
  EXPECT_TRUE(r.covariance[0].isZero());
  EXPECT_GT(r.covariance[2].trace(), 0.0);
}

TEST(PoseGraph, EdgesCountByTheirInformation) {
  // Node 1 measured twice from node 0, 10 cm apart along x: the weighted mean (100 : 1) wins.
  const Transform a = pose_of(0.0, Eigen::Vector3d(1.0, 0.0, 0.0)), b = pose_of(0.0, Eigen::Vector3d(1.1, 0.0, 0.0));
  std::vector<PoseGraphEdge> edges{{0, 1, a, 100.0 * Eigen::Matrix<double, 6, 6>::Identity()},
                                   {0, 1, b, Eigen::Matrix<double, 6, 6>::Identity()}};
  const PoseGraphResult r = optimize_pose_graph({Transform(), Transform()}, {0}, edges);
  EXPECT_NEAR(r.poses[1].translation().x(), 1.0 + 0.1 / 101.0, 1e-6);
  // Its covariance is the inverse of the summed information.
  EXPECT_NEAR(r.covariance[1](3, 3), 1.0 / 101.0, 1e-6);
}

TEST(PoseGraph, TheFloorLevelsASensorThatAWeakPriorLeavesTilted) {
  // The sensor's floor in its own frame, as it would see it from 1.2 m up, tilted 10 degrees down.
  const Transform truth(Eigen::AngleAxisd(-0.17, Eigen::Vector3d::UnitX()).toRotationMatrix(), Eigen::Vector3d(0.0, 1.2, 0.0));
  FloorPlane world;
  world.normal = Eigen::Vector3d::UnitY(), world.offset = 0.0;
  FloorPlane seen;
  seen.normal = truth.rotation().transpose() * world.normal;
  seen.offset = world.offset + world.normal.dot(truth.translation());
  const Transform guess = nudged(truth, 0.05, Eigen::Vector3d(0.0, 0.06, 0.0));
  const Eigen::Matrix<double, 6, 6> weak = 1e-2 * Eigen::Matrix<double, 6, 6>::Identity();
  const PoseGraphResult r = optimize_pose_graph({Transform(), guess}, {0}, {}, {{1, guess, weak}}, {{1, seen, world}});
  const Eigen::Vector3d up = r.poses[1].rotation() * seen.normal;
  EXPECT_GT(up.dot(Eigen::Vector3d::UnitY()), std::cos(1e-3));
  EXPECT_NEAR(r.poses[1].translation().y(), 1.2, 1e-3);
}

TEST(PoseGraph, RefusesAGraphThatLeavesANodeFree) {
  // Only the floor: the sensor's position on it and its heading are unobserved.
  FloorPlane floor;
  floor.normal = Eigen::Vector3d::UnitY(), floor.offset = 1.0;
  EXPECT_THROW(optimize_pose_graph({Transform(), Transform()}, {0}, {}, {}, {{1, floor, floor}}), std::invalid_argument);
  EXPECT_THROW(optimize_pose_graph({Transform()}, {0}, {{0, 3, Transform()}}), std::invalid_argument);
}

TEST(Calibration, IcpInformationSeesWhatTheOverlapPinsDown) {
  // One plane leaves the motion along it free: refused, not a NaN pose.
  Points3 plane(900, 3);
  for (int i = 0; i < 900; ++i) plane.row(i) << 0.02 * (i % 30), 0.0, 0.02 * (i / 30);
  IcpOptions o;
  o.voxel_size = 0.0;
  o.max_correspondence_distance = 0.05;
  EXPECT_THROW(icp(plane, plane, Transform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.01, 0.005, 0.0)), o),
               CalibrationError);
  // A corner of three planes pins down everything; the information's translation block sees the
  // points each plane holds along its normal.
  Points3 corner(2700, 3);
  for (int i = 0; i < 900; ++i) {
    const double u = 0.02 * (i % 30) + 0.01, v = 0.02 * (i / 30) + 0.01;
    corner.row(i) << u, 0.0, v;
    corner.row(900 + i) << u, v, 0.0;
    corner.row(1800 + i) << 0.0, u, v;
  }
  const IcpResult r = icp(corner, corner, Transform(), o);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(r.information);
  EXPECT_GT(eig.eigenvalues()(0), 0.0);
  const Eigen::Matrix3d translation = r.information.bottomRightCorner<3, 3>() * 1e-6;  // the 1 mm floor
  EXPECT_NEAR(translation(0, 0), 900.0, 45.0);
  EXPECT_NEAR(translation(1, 1), 900.0, 45.0);
  EXPECT_LT(std::abs(translation(0, 1)), 45.0);  // the normals along the corner's edges lean
}
