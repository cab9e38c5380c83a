#include "mvmocap/geometry.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

namespace mvmocap {

Transform::Transform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation, double rms)
    : rotation_(rotation), translation_(translation), rms_(rms) {}

Transform Transform::from_matrix(const Eigen::Matrix4d& m) {
  if (!m.allFinite()) throw std::invalid_argument("transform matrix contains NaN or inf");
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  if ((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      std::abs(r.determinant() - 1.0) > 1e-6)
    throw std::invalid_argument("transform matrix: the top-left 3x3 block is not a rotation (orthonormal, det +1)");
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    throw std::invalid_argument("transform matrix: the last row must be 0 0 0 1");
  return Transform(r, m.topRightCorner<3, 1>());
}

Eigen::Matrix4d Transform::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation_;
  m.topRightCorner<3, 1>() = translation_;
  return m;
}

Points3 Transform::apply(const Points3& points) const {
  Points3 out = points * rotation_.transpose();
  out.rowwise() += translation_.transpose();
  return out;
}

Transform Transform::inverse() const {
  const Eigen::Matrix3d rt = rotation_.transpose();
  return Transform(rt, -rt * translation_, rms_);
}

Transform Transform::operator*(const Transform& other) const {
  return Transform(rotation_ * other.rotation_, rotation_ * other.translation_ + translation_,
                   std::hypot(rms_, other.rms_));
}

namespace {

// Kabsch/Umeyama on the pairs with positive weight. Throws on degenerate geometry.
Transform solve(const Points3& src, const Points3& dst, const std::vector<double>& w, const std::vector<int>& idx) {
  double wsum = 0.0;
  Eigen::Vector3d cs = Eigen::Vector3d::Zero(), cd = Eigen::Vector3d::Zero();
  for (int i : idx) {
    wsum += w[i];
    cs += w[i] * src.row(i).transpose();
    cd += w[i] * dst.row(i).transpose();
  }
  cs /= wsum;
  cd /= wsum;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero(), scatter = Eigen::Matrix3d::Zero();
  for (int i : idx) {
    const Eigen::Vector3d s = src.row(i).transpose() - cs, d = dst.row(i).transpose() - cd;
    h += w[i] * s * d.transpose();
    scatter += w[i] * s * s.transpose();
  }
  // Points on (or near) a line leave the rotation about that line undetermined.
  Eigen::JacobiSVD<Eigen::Matrix3d> scatter_svd(scatter);
  const Eigen::Vector3d sv = scatter_svd.singularValues();
  if (!(sv(0) > 0.0) || sv(1) <= 1e-10 * sv(0))
    throw std::invalid_argument("rigid fit: the source points are (near-)collinear or coincident; "
                                "at least 3 non-collinear points are needed");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d u = svd.matrixU(), v = svd.matrixV();
  Eigen::Matrix3d fix = Eigen::Matrix3d::Identity();
  fix(2, 2) = (v * u.transpose()).determinant() < 0.0 ? -1.0 : 1.0;  // never a reflection
  const Eigen::Matrix3d r = v * fix * u.transpose();
  const Eigen::Vector3d t = cd - r * cs;
  double sq = 0.0;
  for (int i : idx) sq += w[i] * (r * src.row(i).transpose() + t - dst.row(i).transpose()).squaredNorm();
  return Transform(r, t, std::sqrt(sq / wsum));
}

}  // namespace

RigidFit fit_rigid(const Points3& src, const Points3& dst, const std::vector<double>& weights,
                   const RansacOptions& ransac) {
  const int m = static_cast<int>(src.rows());
  if (dst.rows() != m)
    throw std::invalid_argument("rigid fit: src has " + std::to_string(m) + " points but dst has " +
                                std::to_string(dst.rows()));
  if (!weights.empty() && static_cast<int>(weights.size()) != m)
    throw std::invalid_argument("rigid fit: weights has " + std::to_string(weights.size()) + " values for " +
                                std::to_string(m) + " point pairs");
  if (!src.allFinite()) throw std::invalid_argument("rigid fit: src contains NaN or inf");
  if (!dst.allFinite()) throw std::invalid_argument("rigid fit: dst contains NaN or inf");
  std::vector<double> w = weights.empty() ? std::vector<double>(m, 1.0) : weights;
  std::vector<int> active;
  for (int i = 0; i < m; ++i) {
    if (!std::isfinite(w[i]) || w[i] < 0.0)
      throw std::invalid_argument("rigid fit: weights must be finite and non-negative (pair " + std::to_string(i) + ")");
    if (w[i] > 0.0) active.push_back(i);
  }
  if (active.size() < 3)
    throw std::invalid_argument("rigid fit: needs at least 3 point pairs with positive weight, got " +
                                std::to_string(active.size()));

  RigidFit fit;
  if (!ransac.enabled) {
    fit.transform = solve(src, dst, w, active);
    fit.inliers.assign(m, false);
    for (int i : active) fit.inliers[i] = true;
    fit.num_inliers = static_cast<int>(active.size());
    return fit;
  }
  if (!(ransac.inlier_threshold > 0.0)) throw std::invalid_argument("rigid fit: inlier_threshold must be > 0");
  if (ransac.max_iterations < 1) throw std::invalid_argument("rigid fit: max_iterations must be >= 1");
  if (!(ransac.confidence > 0.0 && ransac.confidence < 1.0))
    throw std::invalid_argument("rigid fit: RANSAC confidence must be in (0, 1)");

  std::mt19937_64 rng(ransac.seed);
  std::uniform_int_distribution<std::size_t> pick(0, active.size() - 1);
  const double thr2 = ransac.inlier_threshold * ransac.inlier_threshold;
  auto inliers_of = [&](const Transform& t) {
    std::vector<int> in;
    for (int i : active)
      if ((t.apply(Eigen::Vector3d(src.row(i).transpose())) - dst.row(i).transpose()).squaredNorm() <= thr2)
        in.push_back(i);
    return in;
  };
  std::vector<int> best;
  int needed = ransac.max_iterations;
  for (int it = 0; it < std::min(needed, ransac.max_iterations); ++it) {
    std::vector<int> sample;
    while (sample.size() < 3) {
      const int i = active[pick(rng)];
      if (std::find(sample.begin(), sample.end(), i) == sample.end()) sample.push_back(i);
    }
    Transform candidate;
    try {
      candidate = solve(src, dst, w, sample);
    } catch (const std::invalid_argument&) {
      continue;  // a degenerate sample says nothing
    }
    std::vector<int> in = inliers_of(candidate);
    if (in.size() > best.size()) {
      best = std::move(in);
      const double ratio = static_cast<double>(best.size()) / static_cast<double>(active.size());
      const double p_good = std::pow(ratio, 3);
      if (p_good >= 1.0) break;
      needed = static_cast<int>(std::ceil(std::log(1.0 - ransac.confidence) / std::log(1.0 - p_good)));
    }
  }
  if (best.size() < 3)
    throw std::invalid_argument("rigid fit: RANSAC found no consistent set of 3 or more pairs within " +
                                std::to_string(ransac.inlier_threshold) + " m");
  // Refine on the consensus set, then once more on the inliers of the refined transform.
  Transform refined = solve(src, dst, w, best);
  std::vector<int> final_in = inliers_of(refined);
  if (final_in.size() >= best.size()) {
    refined = solve(src, dst, w, final_in);
    best = std::move(final_in);
  }
  fit.transform = refined;
  fit.inliers.assign(m, false);
  for (int i : best) fit.inliers[i] = true;
  fit.num_inliers = static_cast<int>(best.size());
  return fit;
}

}  // namespace mvmocap
