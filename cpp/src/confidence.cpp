#include "mvmocap/confidence.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "body_frame.hpp"

namespace mvmocap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMaxFrames = 16;

// Fraction of a segment that must lie in an angle's measuring plane (or of a bend that must be
// about the measuring axis) for the angle to be defined; below it the angle is left undefined.
constexpr double kMinInPlane = 0.5;

double angle_rad(const JointAngleDef& a, const double* p, const std::uint8_t* s, const detail::BodyFrame* frames) {
  using detail::joint_position;
  if (a.kind == AngleKind::Elevation) {
    if (s[a.a] == 0 || s[a.b] == 0) return kNaN;
    const detail::BodyFrame& f = frames[a.frame];
    if (!f.valid) return kNaN;
    const Eigen::Vector3d d = joint_position(p, a.b) - joint_position(p, a.a);
    const double y = a.sign * d.dot(f.axis(a.axis)), x = -d.dot(f.up);
    if (x * x + y * y < kMinInPlane * kMinInPlane * d.squaredNorm() || d.squaredNorm() == 0.0) return kNaN;
    return std::atan2(y, x);
  }
  if (s[a.a] == 0 || s[a.b] == 0 || s[a.c] == 0) return kNaN;
  const Eigen::Vector3d u = joint_position(p, a.b) - joint_position(p, a.a);
  const Eigen::Vector3d v = joint_position(p, a.c) - joint_position(p, a.b);
  const double uv = u.norm() * v.norm();
  if (!(uv > 0.0)) return kNaN;
  const Eigen::Vector3d cr = u.cross(v);
  const double sin_part = cr.norm();
  const double magnitude = std::atan2(sin_part, u.dot(v));
  if (a.kind == AngleKind::Hinge) return magnitude;
  const detail::BodyFrame& f = frames[a.frame];
  if (!f.valid) return kNaN;
  if (sin_part <= 1e-12 * uv) return magnitude;  // straight (or folded): the sign does not matter
  const double along = cr.dot(f.axis(a.axis)) / sin_part;
  if (std::abs(along) < kMinInPlane) return kNaN;  // bent mostly about another axis
  return a.sign * std::copysign(magnitude, along);
}

void compute_angles(const SkeletonModel& model, const double* p, const std::uint8_t* s, double* out_rad) {
  detail::BodyFrame frames[kMaxFrames];
  const auto& defs = model.frames();
  for (std::size_t i = 0; i < defs.size() && i < kMaxFrames; ++i) frames[i] = detail::make_body_frame(defs[i], p, s);
  const auto& angles = model.angles();
  for (std::size_t i = 0; i < angles.size(); ++i) out_rad[i] = angle_rad(angles[i], p, s, frames);
}

}  // namespace

Kernel kernel_from_name(std::string_view name) {
  if (name == "inverse") return Kernel::Inverse;
  if (name == "cauchy") return Kernel::Cauchy;
  if (name == "gaussian") return Kernel::Gaussian;
  throw std::invalid_argument("unknown kernel '" + std::string(name) + "' (inverse, cauchy, gaussian)");
}

const char* kernel_name(Kernel kernel) {
  switch (kernel) {
    case Kernel::Inverse: return "inverse";
    case Kernel::Cauchy: return "cauchy";
    case Kernel::Gaussian: return "gaussian";
  }
  return "?";
}

double kernel_value(Kernel kernel, double error, double scale) {
  const double x = error / scale;
  switch (kernel) {
    case Kernel::Inverse: return 1.0 / (1.0 + x);
    case Kernel::Cauchy: return 1.0 / (1.0 + x * x);
    case Kernel::Gaussian: return std::exp(-x * x);
  }
  return 1.0;
}

void ConfidenceOptions::validate() const {
  const char* names[kNumTrackingStates] = {"NotTracked", "Inferred", "Tracked"};
  for (int i = 0; i < kNumTrackingStates; ++i)
    if (!(std::isfinite(state_weights[i]) && state_weights[i] >= 0.0))
      throw std::invalid_argument(std::string("state_weights: the weight of ") + names[i] +
                                  " must be finite and >= 0");
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) throw std::invalid_argument(std::string(name) + " must be finite and > 0");
  };
  positive(bone_scale, "bone_scale");
  positive(rom_scale_below_deg, "rom_scale_below_deg");
  positive(rom_scale_above_deg, "rom_scale_above_deg");
}

void joint_angles(const SkeletonModel& model, const double* positions, const std::uint8_t* states, double* angles_deg) {
  if (model.frames().size() > kMaxFrames) throw std::invalid_argument("a skeleton model may define at most 16 body frames");
  compute_angles(model, positions, states, angles_deg);
  for (std::size_t i = 0; i < model.angles().size(); ++i) angles_deg[i] *= kDeg;
}

ConfidenceModel::ConfidenceModel(SkeletonModel model, std::optional<BodyProfile> profile,
                                 const ConfidenceOptions& options)
    : model_(std::move(model)), profile_(std::move(profile)), options_(options) {
  options_.validate();
  if (model_.frames().size() > kMaxFrames) throw std::invalid_argument("a skeleton model may define at most 16 body frames");
  if (profile_ && (profile_->model().name() != model_.name() || profile_->model().num_joints() != model_.num_joints()))
    throw std::invalid_argument("profile: it is for skeleton model '" + profile_->model().name() +
                                "', the fusion uses '" + model_.name() + "'");
  angles_.resize(model_.angles().size());
  // Without a profile the model's published default ranges apply.
  for (std::size_t i = 0; i < model_.angles().size(); ++i) {
    const auto& a = model_.angles()[i];
    lo_rad_.push_back((profile_ ? profile_->angle_min_deg()[i] : a.default_min_deg) / kDeg);
    hi_rad_.push_back((profile_ ? profile_->angle_max_deg()[i] : a.default_max_deg) / kDeg);
  }
}

void ConfidenceModel::state_term(const std::uint8_t* states, double* out) const {
  for (int j = 0; j < model_.num_joints(); ++j) out[j] = options_.state_weights[states[j]];
}

void ConfidenceModel::bone_length_term(const double* p, const std::uint8_t* s, double* out) const {
  const auto& parents = model_.parents();
  for (int j : model_.topological_order()) {
    const int parent = parents[j];
    if (parent < 0) {
      out[j] = 1.0;
      continue;
    }
    double own = 1.0;
    if (profile_ && s[j] != 0 && s[parent] != 0) {
      const double expected = profile_->bone_lengths()[j];
      if (!std::isnan(expected)) {
        const double dx = p[3 * j] - p[3 * parent], dy = p[3 * j + 1] - p[3 * parent + 1],
                     dz = p[3 * j + 2] - p[3 * parent + 2];
        const double error = std::abs(expected - std::sqrt(dx * dx + dy * dy + dz * dz));
        own = kernel_value(options_.bone_kernel, error, options_.bone_scale);
      }
    }
    out[j] = out[parent] * own;
  }
}

void ConfidenceModel::range_of_motion_term(const double* p, const std::uint8_t* s, double* out) const {
  const int n = model_.num_joints();
  for (int j = 0; j < n; ++j) out[j] = 1.0;
  if (!angles_.empty()) {
    compute_angles(model_, p, s, angles_.data());
    const auto& defs = model_.angles();
    constexpr double kTwoPi = 2.0 * kPi;
    for (std::size_t i = 0; i < defs.size(); ++i) {
      const double theta = angles_[i];
      if (std::isnan(theta)) continue;
      const double lo = lo_rad_[i], hi = hi_rad_[i];
      if (hi - lo >= kTwoPi) continue;
      // Angles are circular: the distance to the interval [lo, hi] goes the shorter way round.
      const double wrapped = lo + std::fmod(std::fmod(theta - lo, kTwoPi) + kTwoPi, kTwoPi);
      if (wrapped <= hi) continue;
      const double above = wrapped - hi, below = lo + kTwoPi - wrapped;
      const double term = above <= below
                              ? kernel_value(options_.rom_kernel, above * kDeg, options_.rom_scale_above_deg)
                              : kernel_value(options_.rom_kernel, below * kDeg, options_.rom_scale_below_deg);
      out[defs[i].joint] *= term;
    }
  }
  const auto& parents = model_.parents();
  for (int j : model_.topological_order())
    if (parents[j] >= 0) out[j] *= out[parents[j]];
}

}  // namespace mvmocap
