// The rig as one pose graph: pairwise ICP results, skeleton priors and the floor, solved jointly
// by Levenberg-Marquardt. Eigen only; the problems are small (a few sensors, 6 unknowns each), so
// the Jacobians are taken numerically and the normal equations solved densely.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <string>

#include "mvmocap/calibration.hpp"

namespace mvmocap {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

// The left perturbation of the header: rotate about the frame's origin, then translate.
Transform perturbed(const Transform& t, const Vector6& d) {
  const Eigen::Matrix3d r = exp_so3(d.head<3>());
  return Transform(r * t.rotation(), r * t.translation() + d.tail<3>());
}

// The error E = A B^-1 as the perturbation that takes B to A (to first order).
Vector6 difference(const Transform& a, const Transform& b) {
  const Eigen::Matrix3d r = a.rotation() * b.rotation().transpose();
  Vector6 out;
  out.head<3>() = log_so3(r);
  out.tail<3>() = a.translation() - r * b.translation();
  return out;
}

// Whitening: the error times L^T, where information = L L^T, so that |L^T e|^2 = e^T I e.
Eigen::MatrixXd sqrt_information(const Eigen::MatrixXd& information, const std::string& what) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (information + information.transpose()));
  if (eig.info() != Eigen::Success || eig.eigenvalues().minCoeff() < -1e-9 * std::max(1.0, eig.eigenvalues().maxCoeff()))
    throw std::invalid_argument(what + ": the information matrix is not symmetric positive semi-definite");
  const Eigen::VectorXd root = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return root.asDiagonal() * eig.eigenvectors().transpose();
}

struct Block {  // one residual block: whitened errors of one or two nodes
  std::vector<int> nodes;
  std::function<Eigen::VectorXd(const std::vector<Transform>&)> residual;
};

}  // namespace

PoseGraphResult optimize_pose_graph(const std::vector<Transform>& initial, const std::vector<int>& fixed,
                                    const std::vector<PoseGraphEdge>& edges, const std::vector<PosePrior>& priors,
                                    const std::vector<PlaneConstraint>& planes, const PoseGraphOptions& options) {
  const int n = static_cast<int>(initial.size());
  if (n == 0) throw std::invalid_argument("pose graph: no nodes");
  if (options.max_iterations < 1) throw std::invalid_argument("pose graph: max_iterations must be >= 1");
  auto check = [&](int node, const std::string& what) {
    if (node < 0 || node >= n)
      throw std::invalid_argument("pose graph: " + what + " names node " + std::to_string(node) + " of " +
                                  std::to_string(n));
  };
  std::vector<int> column(n, -1);  // each free node's first unknown
  std::vector<bool> is_fixed(n, false);
  for (int f : fixed) check(f, "fixed"), is_fixed[f] = true;
  int unknowns = 0;
  for (int i = 0; i < n; ++i)
    if (!is_fixed[i]) column[i] = unknowns, unknowns += 6;

  std::vector<Block> blocks;
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const PoseGraphEdge& e = edges[k];
    const std::string what = "edge " + std::to_string(k);
    check(e.from, what), check(e.to, what);
    if (e.from == e.to) throw std::invalid_argument("pose graph: " + what + " joins node " + std::to_string(e.from) + " to itself");
    const Eigen::MatrixXd root = sqrt_information(e.information, what);
    blocks.push_back({{e.from, e.to}, [e, root](const std::vector<Transform>& p) -> Eigen::VectorXd {
                        return root * difference(p[e.from].inverse() * p[e.to], e.T_from_to);
                      }});
  }
  for (std::size_t k = 0; k < priors.size(); ++k) {
    const PosePrior& pr = priors[k];
    const std::string what = "prior " + std::to_string(k);
    check(pr.node, what);
    const Eigen::MatrixXd root = sqrt_information(pr.information, what);
    blocks.push_back({{pr.node}, [pr, root](const std::vector<Transform>& p) -> Eigen::VectorXd {
                        return root * difference(p[pr.node], pr.T_world_node);
                      }});
  }
  for (std::size_t k = 0; k < planes.size(); ++k) {
    const PlaneConstraint& c = planes[k];
    check(c.node, "plane " + std::to_string(k));
    if (!(c.angle_sigma > 0.0 && c.offset_sigma > 0.0))
      throw std::invalid_argument("pose graph: plane " + std::to_string(k) + ": sigmas must be > 0");
    blocks.push_back({{c.node}, [c](const std::vector<Transform>& p) -> Eigen::VectorXd {
                        // The node's plane in the world: n' = R n, offset' = offset - n' . t.
                        const Eigen::Vector3d normal = p[c.node].rotation() * c.in_node.normal.normalized();
                        const double offset = c.in_node.offset - normal.dot(p[c.node].translation());
                        Eigen::VectorXd r(4);
                        r.head<3>() = normal.cross(c.in_world.normal.normalized()) / c.angle_sigma;
                        r(3) = (offset - c.in_world.offset) / c.offset_sigma;
                        return r;
                      }});
  }

  auto cost_of = [&](const std::vector<Transform>& p) {
    double sum = 0.0;
    for (const Block& b : blocks) sum += b.residual(p).squaredNorm();
    return sum;
  };
  // The normal equations (J^T J, J^T r) at `p`, Jacobians by central differences.
  auto linearise = [&](const std::vector<Transform>& p, Eigen::MatrixXd& h, Eigen::VectorXd& g) {
    h = Eigen::MatrixXd::Zero(unknowns, unknowns);
    g = Eigen::VectorXd::Zero(unknowns);
    constexpr double step = 1e-6;
    for (const Block& b : blocks) {
      const Eigen::VectorXd r0 = b.residual(p);
      Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(r0.size(), unknowns);
      bool any = false;
      for (int node : b.nodes) {
        if (is_fixed[node]) continue;
        any = true;
        for (int d = 0; d < 6; ++d) {
          Vector6 delta = Vector6::Zero();
          delta(d) = step;
          std::vector<Transform> plus = p, minus = p;
          plus[node] = perturbed(p[node], delta);
          minus[node] = perturbed(p[node], -delta);
          jac.col(column[node] + d) = (b.residual(plus) - b.residual(minus)) / (2.0 * step);
        }
      }
      if (!any) continue;
      h.noalias() += jac.transpose() * jac;
      g.noalias() += jac.transpose() * r0;
    }
  };

  PoseGraphResult result;
  result.poses = initial;
  result.covariance.assign(n, Matrix6::Zero());
  double cost = cost_of(result.poses);
  result.initial_cost = cost;
  if (unknowns == 0) {
    result.final_cost = cost;
    return result;
  }
  Eigen::MatrixXd h;
  Eigen::VectorXd g;
  linearise(result.poses, h, g);
  {  // every free direction must be observed by something
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
    if (eig.eigenvalues().minCoeff() <= 1e-12 * std::max(1.0, eig.eigenvalues().maxCoeff()))
      throw std::invalid_argument("pose graph: some free node is unconstrained in some direction (give it an edge "
                                  "with information in every direction, or a prior)");
  }
  double lambda = 1e-4;
  for (int it = 0; it < options.max_iterations; ++it) {
    result.iterations = it + 1;
    Eigen::MatrixXd damped = h;
    damped.diagonal() += lambda * h.diagonal();
    const Eigen::VectorXd dx = damped.ldlt().solve(-g);
    std::vector<Transform> trial = result.poses;
    for (int i = 0; i < n; ++i)
      if (!is_fixed[i]) trial[i] = perturbed(result.poses[i], dx.segment<6>(column[i]));
    const double trial_cost = cost_of(trial);
    if (trial_cost < cost) {
      const double gain = (cost - trial_cost) / std::max(cost, 1e-300);
      result.poses = std::move(trial);
      cost = trial_cost;
      lambda = std::max(lambda / 10.0, 1e-12);
      linearise(result.poses, h, g);
      if (gain < options.tolerance) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e12) break;  // at the minimum to numerical precision
    }
  }
  result.final_cost = cost;
  const Eigen::MatrixXd covariance = h.ldlt().solve(Eigen::MatrixXd::Identity(unknowns, unknowns));
  for (int i = 0; i < n; ++i)
    if (!is_fixed[i]) result.covariance[i] = covariance.block<6, 6>(column[i], column[i]);
  return result;
}

}  // namespace mvmocap
