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

using detail::BodyFrame;

void make_frames(const SkeletonModel& model, const double* p, const std::uint8_t* s, BodyFrame* frames) {
  const auto& defs = model.frames();
  for (std::size_t i = 0; i < defs.size() && i < kMaxFrames; ++i) frames[i] = detail::make_body_frame(defs[i], p, s);
}

inline double dot3(const double* u, const double* v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; }

// Every angle is atan2(y, x) of two cheap components; returns false where it is undefined. A is
// a JointAngleDef or the plan's Angle (the same fields).
template <class A>
inline bool angle_xy(const A& a, const double* p, const std::uint8_t* s, const BodyFrame* frames, double& x,
                     double& y) {
  const int kind = static_cast<int>(a.kind);
  const double* pa = p + 3 * a.a;
  const double* pb = p + 3 * a.b;
  if (kind == static_cast<int>(AngleKind::Elevation)) {
    if (s[a.a] == 0 || s[a.b] == 0) return false;
    const BodyFrame& f = frames[a.frame];
    if (!f.valid) return false;
    const double d[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    y = a.sign * dot3(d, f.axis[static_cast<int>(a.axis)]);
    x = -dot3(d, f.axis[0]);
    const double dd = dot3(d, d);
    return dd > 0.0 && x * x + y * y >= kMinInPlane * kMinInPlane * dd;
  }
  if (s[a.a] == 0 || s[a.b] == 0 || s[a.c] == 0) return false;
  const double* pc = p + 3 * a.c;
  const double u[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
  const double v[3] = {pc[0] - pb[0], pc[1] - pb[1], pc[2] - pb[2]};
  const double uu_vv = dot3(u, u) * dot3(v, v);
  if (!(uu_vv > 0.0)) return false;
  const double cr[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double sin_part = std::sqrt(dot3(cr, cr));
  x = dot3(u, v);
  y = sin_part;
  if (kind == static_cast<int>(AngleKind::Hinge)) return true;
  const BodyFrame& f = frames[a.frame];
  if (!f.valid) return false;
  if (sin_part * sin_part <= 1e-24 * uu_vv) return true;  // straight (or folded): the sign does not matter
  const double along = dot3(cr, f.axis[static_cast<int>(a.axis)]);  // sin_part x cos(bend axis, frame axis)
  if (std::abs(along) < kMinInPlane * sin_part) return false;  // bent mostly about another axis
  y = a.sign * std::copysign(sin_part, along);
  return true;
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
  BodyFrame frames[kMaxFrames];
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
  // Every bone in topological order (parents first), with its measured length or 0.
  const std::vector<int> parents = model_.parents();
  for (int j : model_.topological_order()) {
    if (parents[j] < 0) continue;
    const double length = profile_ ? profile_->bone_lengths()[j] : 0.0;
    links_.push_back({j, parents[j], !std::isnan(length) && length > 0.0 ? length : 0.0});
  }
  // Without a profile the model's published default ranges apply; a full circle never penalises.
  for (std::size_t i = 0; i < model_.angles().size(); ++i) {
    const auto& d = model_.angles()[i];
    Angle a;
    a.lo = (profile_ ? profile_->angle_min_deg()[i] : d.default_min_deg) / kDeg;
    a.hi = (profile_ ? profile_->angle_max_deg()[i] : d.default_max_deg) / kDeg;
    if (a.hi - a.lo >= 2.0 * kPi) continue;
    a.joint = d.joint;
    a.kind = static_cast<int>(d.kind);
    a.a = d.a;
    a.b = d.b;
    a.c = d.c;
    a.frame = d.frame;
    a.axis = static_cast<int>(d.axis);
    a.sign = d.sign;
    a.short_arc = a.hi - a.lo <= kPi;
    a.lo_x = std::cos(a.lo);
    a.lo_y = std::sin(a.lo);
    a.hi_x = std::cos(a.hi);
    a.hi_y = std::sin(a.hi);
    angles_.push_back(a);
  }
}

void ConfidenceModel::state_term(const std::uint8_t* states, double* out) const {
  for (int j = 0; j < model_.num_joints(); ++j) out[j] = options_.state_weights[states[j]];
}

// Eq. 4 down the chain: each joint's term = its own bone's term x its own terms so far (the
// range of motion's, when given) x its parent's term.
template <Kernel K, bool Bones>
void ConfidenceModel::chain(const double* __restrict p, const std::uint8_t* __restrict s, double* __restrict out) const {
  const double inv_scale = 1.0 / options_.bone_scale;
  for (const Link& link : links_) {
    const int j = link.joint, parent = link.parent;
    double own = 1.0;
    if (Bones && link.expected > 0.0 && s[j] != 0 && s[parent] != 0) {
      const double dx = p[3 * j] - p[3 * parent], dy = p[3 * j + 1] - p[3 * parent + 1],
                   dz = p[3 * j + 2] - p[3 * parent + 2];
      own = kernel_t<K>(std::abs(link.expected - std::sqrt(dx * dx + dy * dy + dz * dz)) * inv_scale);
    }
    out[j] = own * out[j] * out[parent];
  }
}

template <bool Bones>
void ConfidenceModel::chain(const double* p, const std::uint8_t* s, double* out) const {
  switch (options_.bone_kernel) {
    case Kernel::Inverse: return chain<Kernel::Inverse, Bones>(p, s, out);
    case Kernel::Cauchy: return chain<Kernel::Cauchy, Bones>(p, s, out);
    case Kernel::Gaussian: return chain<Kernel::Gaussian, Bones>(p, s, out);
  }
}

void ConfidenceModel::multiply_rom_terms(const double* __restrict p, const std::uint8_t* __restrict s,
                                         double* __restrict out) const {
  if (angles_.empty()) return;
  BodyFrame frames[kMaxFrames];
  make_frames(model_, p, s, frames);
  for (const Angle& a : angles_) {
    double x = 0.0, y = 0.0;
    if (!angle_xy(a, p, s, frames, x, y)) continue;
    // Inside test without trigonometry: the direction (x, y) against the bounds' directions.
    const double after_lo = a.lo_x * y - a.lo_y * x, before_hi = x * a.hi_y - y * a.hi_x;
    const bool inside = a.short_arc ? (after_lo >= 0.0 && before_hi >= 0.0) : (after_lo >= 0.0 || before_hi >= 0.0);
    if (inside) continue;
    // Outside: the distance to the nearer bound, the shorter way round the circle.
    double wrapped = std::atan2(y, x);
    while (wrapped < a.lo) wrapped += kTwoPi;
    while (wrapped >= a.lo + kTwoPi) wrapped -= kTwoPi;
    const double above = wrapped - a.hi, below = a.lo + kTwoPi - wrapped;
    if (above <= 0.0) continue;  // on the boundary to rounding
    out[a.joint] *= above <= below ? kernel_value(options_.rom_kernel, above * kDeg, options_.rom_scale_above_deg)
                                   : kernel_value(options_.rom_kernel, below * kDeg, options_.rom_scale_below_deg);
  }
}

void ConfidenceModel::bone_length_term(const double* p, const std::uint8_t* s, double* out) const {
  std::fill(out, out + model_.num_joints(), 1.0);
  chain<true>(p, s, out);
}

void ConfidenceModel::range_of_motion_term(const double* p, const std::uint8_t* s, double* out) const {
  std::fill(out, out + model_.num_joints(), 1.0);
  multiply_rom_terms(p, s, out);
  chain<false>(p, s, out);
}

void ConfidenceModel::physical_term(const double* p, const std::uint8_t* s, double* out) const {
  // Both terms propagate multiplicatively down the same chain, so their product propagates as one.
  std::fill(out, out + model_.num_joints(), 1.0);
  multiply_rom_terms(p, s, out);
  chain<true>(p, s, out);
}

}  // namespace mvmocap
