#include <gtest/gtest.h>
#include <mvmocap/geometry.hpp>

#include <random>

using namespace mvmocap;

namespace {

Transform random_transform(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  const Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return Transform(q.normalized().toRotationMatrix(), Eigen::Vector3d(g(rng), g(rng), g(rng)));
}

Points3 random_points(std::mt19937_64& rng, int m) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Points3 p(m, 3);
  for (int i = 0; i < m; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

}  // namespace

TEST(RigidFit, RecoversAnExactTransformFromThreePoints) {
  std::mt19937_64 rng(1);
  const Transform truth = random_transform(rng);
  const Points3 src = random_points(rng, 3);
  const RigidFit fit = fit_rigid(src, truth.apply(src));
  EXPECT_LT((fit.transform.rotation() - truth.rotation()).norm(), 1e-9);
  EXPECT_LT((fit.transform.translation() - truth.translation()).norm(), 1e-9);
  EXPECT_LT(fit.transform.rms(), 1e-9);
  EXPECT_NEAR(fit.transform.rotation().determinant(), 1.0, 1e-12);
}

TEST(RigidFit, NeverReturnsAReflection) {
  // dst is a mirror image of src: the best proper rotation still has det +1.
  Points3 src(4, 3), dst(4, 3);
  src << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  dst = src;
  dst.col(0) *= -1.0;
  const RigidFit fit = fit_rigid(src, dst);
  EXPECT_NEAR(fit.transform.rotation().determinant(), 1.0, 1e-12);
  EXPECT_GT(fit.transform.rms(), 0.1);
}

TEST(RigidFit, WeightsPullTheFitTowardsHeavyPairs) {
  Points3 src(4, 3);
  src << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  Points3 dst = src;
  dst(3, 0) += 0.5;  // one bad pair
  const RigidFit even = fit_rigid(src, dst);
  const RigidFit weighted = fit_rigid(src, dst, {1.0, 1.0, 1.0, 1e-6});
  EXPECT_LT(weighted.transform.translation().norm(), even.transform.translation().norm());
  EXPECT_LT(weighted.transform.translation().norm(), 1e-3);
}

TEST(RigidFit, RansacRejectsOutliers) {
  std::mt19937_64 rng(7);
  const Transform truth = random_transform(rng);
  const Points3 src = random_points(rng, 40);
  Points3 dst = truth.apply(src);
  for (int i = 0; i < 12; ++i) dst.row(i) += Eigen::RowVector3d(1.0 + i, -0.5, 2.0);
  RansacOptions opt;
  opt.enabled = true;
  opt.inlier_threshold = 0.01;
  const RigidFit fit = fit_rigid(src, dst, {}, opt);
  EXPECT_EQ(fit.num_inliers, 28);
  for (int i = 0; i < 40; ++i) EXPECT_EQ(fit.inliers[i], i >= 12);
  EXPECT_LT((fit.transform.rotation() - truth.rotation()).norm(), 1e-9);
  EXPECT_LT(fit.transform.rms(), 1e-9);
}

TEST(RigidFit, DegenerateInputIsAnError) {
  Points3 two(2, 3);
  two << 0, 0, 0, 1, 0, 0;
  EXPECT_THROW(fit_rigid(two, two), std::invalid_argument);
  Points3 line(5, 3);
  for (int i = 0; i < 5; ++i) line.row(i) << i, 2.0 * i, -i;
  EXPECT_THROW(fit_rigid(line, line), std::invalid_argument);
  Points3 src(3, 3);
  src << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Points3 bad = src;
  bad(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(fit_rigid(src, bad), std::invalid_argument);
  EXPECT_THROW(fit_rigid(src, src, {1.0, -1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(fit_rigid(src, src, {1.0, 0.0, 1.0}), std::invalid_argument);  // only 2 weighted pairs
}

TEST(Transform, InverseComposeAndMatrix) {
  std::mt19937_64 rng(3);
  const Transform a = random_transform(rng), b = random_transform(rng);
  const Eigen::Vector3d p(0.3, -1.0, 2.0);
  EXPECT_LT(((a * b).apply(p) - a.apply(b.apply(p))).norm(), 1e-12);
  EXPECT_LT((a.inverse().apply(a.apply(p)) - p).norm(), 1e-12);
  const Transform back = Transform::from_matrix(a.matrix());
  EXPECT_LT((back.matrix() - a.matrix()).norm(), 1e-12);
  Eigen::Matrix4d scaled = a.matrix();
  scaled.topLeftCorner<3, 3>() *= 2.0;
  EXPECT_THROW(Transform::from_matrix(scaled), std::invalid_argument);
  // A pose put together from two fits carries both residuals, added in quadrature.
  const Transform fit_a(a.rotation(), a.translation(), 0.03), fit_b(b.rotation(), b.translation(), 0.04);
  EXPECT_DOUBLE_EQ((fit_a * fit_b).rms(), 0.05);
  EXPECT_DOUBLE_EQ((Transform() * fit_b).rms(), 0.04);
  EXPECT_DOUBLE_EQ(fit_b.inverse().rms(), 0.04);
}
