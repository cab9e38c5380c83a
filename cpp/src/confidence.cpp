#include "mvmocap/confidence.hpp"

#include <algorithm>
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
constexpr double kTwoPi = 2.0 * kPi;

// Fraction of a segment that must lie in an angle's measuring plane (or of a bend that must be
// about the measuring axis) for the angle to be defined; below it the angle is left undefined.
constexpr double kMinInPlane = 0.5;

inline double kernel_of(Kernel kernel, double x) {
  switch (kernel) {
    case Kernel::Inverse: return 1.0 / (1.0 + x);
    case Kernel::Cauchy: return 1.0 / (1.0 + x * x);
    case Kernel::Gaussian: return std::exp(-x * x);
  }
  return 1.0;
}

template <Kernel K>
inline double kernel_t(double x) {
  if constexpr (K == Kernel::Inverse) return 1.0 / (1.0 + x);
  else if constexpr (K == Kernel::Cauchy) return 1.0 / (1.0 + x * x);
  else return std::exp(-x * x);
}

// Every angle is atan2(y, x) of two cheap components; returns false where it is undefined.
bool angle_xy(const JointAngleDef& a, const double* p, const std::uint8_t* s, const detail::BodyFrame* frames,
              double& x, double& y) {
  using detail::joint_position;
  if (a.kind == AngleKind::Elevation) {
    if (s[a.a] == 0 || s[a.b] == 0) return false;
    const detail::BodyFrame& f = frames[a.frame];
    if (!f.valid) return false;
    const Eigen::Vector3d d = joint_position(p, a.b) - joint_position(p, a.a);
    y = a.sign * d.dot(f.axis(a.axis));
    x = -d.dot(f.up);
    const double dd = d.squaredNorm();
    return dd > 0.0 && x * x + y * y >= kMinInPlane * kMinInPlane * dd;
  }
  if (s[a.a] == 0 || s[a.b] == 0 || s[a.c] == 0) return false;
  const Eigen::Vector3d u = joint_position(p, a.b) - joint_position(p, a.a);
  const Eigen::Vector3d v = joint_position(p, a.c) - joint_position(p, a.b);
  const double uv = std::sqrt(u.squaredNorm() * v.squaredNorm());
  if (!(uv > 0.0)) return false;
  const Eigen::Vector3d cr = u.cross(v);
  const double sin_part = cr.norm();
  x = u.dot(v);
  y = sin_part;
  if (a.kind == AngleKind::Hinge) return true;
  const detail::BodyFrame& f = frames[a.frame];
  if (!f.valid) return false;
  if (sin_part <= 1e-12 * uv) return true;  // straight (or folded): the sign does not matter
  const double along = cr.dot(f.axis(a.axis));  // sin_part x cos(bend axis, frame axis)
  if (std::abs(along) < kMinInPlane * sin_part) return false;  // bent mostly about another axis
  y = a.sign * std::copysign(sin_part, along);
  return true;
}

void make_frames(const SkeletonModel& model, const double* p, const std::uint8_t* s, detail::BodyFrame* frames) {
  const auto& defs = model.frames();
  for (std::size_t i = 0; i < defs.size() && i < kMaxFrames; ++i) frames[i] = detail::make_body_frame(defs[i], p, s);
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

double kernel_value(Kernel kernel, double error, double scale) { return kernel_of(kernel, error / scale); }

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
  detail::BodyFrame frames[kMaxFrames];
  make_frames(model, positions, states, frames);
  for (std::size_t i = 0; i < model.angles().size(); ++i) {
    double x = 0.0, y = 0.0;
    angles_deg[i] = angle_xy(model.angles()[i], positions, states, frames, x, y) ? std::atan2(y, x) * kDeg : kNaN;
  }
}

ConfidenceModel::ConfidenceModel(SkeletonModel model, std::optional<BodyProfile> profile,
                                 const ConfidenceOptions& options)
    : model_(std::move(model)), profile_(std::move(profile)), options_(options) {
  options_.validate();
  if (model_.frames().size() > kMaxFrames) throw std::invalid_argument("a skeleton model may define at most 16 body frames");
  if (profile_ && (profile_->model().name() != model_.name() || profile_->model().num_joints() != model_.num_joints()))
    throw std::invalid_argument("profile: it is for skeleton model '" + profile_->model().name() +
                                "', the fusion uses '" + model_.name() + "'");
  order_ = model_.topological_order();
  parents_ = model_.parents();
  // expected_ <= 0 (here: 0) marks a bone without a measured length.
  expected_.assign(model_.num_joints(), 0.0);
  if (profile_)
    for (int j = 0; j < model_.num_joints(); ++j)
      if (!std::isnan(profile_->bone_lengths()[j])) expected_[j] = profile_->bone_lengths()[j];
  // Without a profile the model's published default ranges apply.
  for (std::size_t i = 0; i < model_.angles().size(); ++i) {
    const auto& a = model_.angles()[i];
    Arc arc;
    arc.lo = (profile_ ? profile_->angle_min_deg()[i] : a.default_min_deg) / kDeg;
    arc.hi = (profile_ ? profile_->angle_max_deg()[i] : a.default_max_deg) / kDeg;
    arc.full = arc.hi - arc.lo >= 2.0 * kPi;
    arc.short_arc = arc.hi - arc.lo <= kPi;
    arc.lo_x = std::cos(arc.lo);
    arc.lo_y = std::sin(arc.lo);
    arc.hi_x = std::cos(arc.hi);
    arc.hi_y = std::sin(arc.hi);
    arcs_.push_back(arc);
  }
}

void ConfidenceModel::state_term(const std::uint8_t* states, double* out) const {
  for (int j = 0; j < model_.num_joints(); ++j) out[j] = options_.state_weights[states[j]];
}

template <Kernel K>
void ConfidenceModel::own_bone_terms(const double* __restrict p, const std::uint8_t* __restrict s,
                                     double* __restrict out) const {
  const double inv_scale = 1.0 / options_.bone_scale;
  const int n = static_cast<int>(parents_.size());
  for (int j = 0; j < n; ++j) {
    const int parent = parents_[j];
    const double expected = expected_[j];
    double own = 1.0;
    if (parent >= 0 && s[j] != 0 && s[parent] != 0 && expected > 0.0) {
      const double dx = p[3 * j] - p[3 * parent], dy = p[3 * j + 1] - p[3 * parent + 1],
                   dz = p[3 * j + 2] - p[3 * parent + 2];
      own = kernel_t<K>(std::abs(expected - std::sqrt(dx * dx + dy * dy + dz * dz)) * inv_scale);
    }
    out[j] = own;
  }
}

void ConfidenceModel::bone_terms(const double* p, const std::uint8_t* s, double* out) const {
  switch (options_.bone_kernel) {
    case Kernel::Inverse: return own_bone_terms<Kernel::Inverse>(p, s, out);
    case Kernel::Cauchy: return own_bone_terms<Kernel::Cauchy>(p, s, out);
    case Kernel::Gaussian: return own_bone_terms<Kernel::Gaussian>(p, s, out);
  }
}

void ConfidenceModel::multiply_rom_terms(const double* __restrict p, const std::uint8_t* __restrict s,
                                         double* __restrict out) const {
  if (arcs_.empty()) return;
  detail::BodyFrame frames[kMaxFrames];
  make_frames(model_, p, s, frames);
  const auto& defs = model_.angles();
  for (std::size_t i = 0; i < defs.size(); ++i) {
    const Arc& arc = arcs_[i];
    if (arc.full) continue;
    double x = 0.0, y = 0.0;
    if (!angle_xy(defs[i], p, s, frames, x, y)) continue;
    // Inside test without trigonometry: the direction (x, y) against the bounds' directions.
    const double after_lo = arc.lo_x * y - arc.lo_y * x, before_hi = x * arc.hi_y - y * arc.hi_x;
    const bool inside = arc.short_arc ? (after_lo >= 0.0 && before_hi >= 0.0) : (after_lo >= 0.0 || before_hi >= 0.0);
    if (inside) continue;
    // Outside: the distance to the nearer bound, the shorter way round the circle.
    double wrapped = std::atan2(y, x);
    while (wrapped < arc.lo) wrapped += kTwoPi;
    while (wrapped >= arc.lo + kTwoPi) wrapped -= kTwoPi;
    const double above = wrapped - arc.hi, below = arc.lo + kTwoPi - wrapped;
    if (above <= 0.0) continue;  // on the boundary to rounding
    out[defs[i].joint] *= above <= below
                              ? kernel_value(options_.rom_kernel, above * kDeg, options_.rom_scale_above_deg)
                              : kernel_value(options_.rom_kernel, below * kDeg, options_.rom_scale_below_deg);
  }
}

void ConfidenceModel::propagate(double* out) const {
  // Eq. 4: a joint's term is its parent's term times its own.
  for (std::size_t i = 1; i < order_.size(); ++i) out[order_[i]] *= out[parents_[order_[i]]];
}

void ConfidenceModel::bone_length_term(const double* p, const std::uint8_t* s, double* out) const {
  bone_terms(p, s, out);
  propagate(out);
}

void ConfidenceModel::range_of_motion_term(const double* p, const std::uint8_t* s, double* out) const {
  std::fill(out, out + model_.num_joints(), 1.0);
  multiply_rom_terms(p, s, out);
  propagate(out);
}

void ConfidenceModel::physical_term(const double* p, const std::uint8_t* s, double* out) const {
  // Both terms propagate multiplicatively down the same chain, so their product propagates as one.
  bone_terms(p, s, out);
  multiply_rom_terms(p, s, out);
  propagate(out);
}

}  // namespace mvmocap
