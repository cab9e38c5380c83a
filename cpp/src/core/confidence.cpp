#include "mvmocap/confidence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

#include "confidence_kernels.hpp"

namespace mvmocap {
namespace {

using namespace detail;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

inline double kernel_of(Kernel kernel, double x) {
  switch (kernel) {
    case Kernel::Inverse: return kernel_t<Kernel::Inverse>(x);
    case Kernel::Cauchy: return kernel_t<Kernel::Cauchy>(x);
    case Kernel::Gaussian: return kernel_t<Kernel::Gaussian>(x);
  }
  return 1.0;
}

// The model's angles grouped by the geometry they measure (kind, joints, frame), so that a joint's
// flexion and abduction share one segment, into plan.groups and plan.angles. keep(index, angle)
// says whether an angle takes part and fills in its range.
template <class Keep>
void plan_angles(const SkeletonModel& model, Keep keep, ConfidencePlan& plan) {
  const auto& defs = model.angles();
  std::vector<char> planned(defs.size(), 0);
  for (std::size_t i = 0; i < defs.size(); ++i) {
    if (planned[i]) continue;
    const JointAngleDef& head = defs[i];
    ConfidencePlan::AngleGroup g;
    g.kind = static_cast<int>(head.kind);
    g.a = head.a;
    g.b = head.b;
    g.c = head.c;
    g.frame = head.frame;
    g.first = static_cast<int>(plan.angles.size());
    for (std::size_t j = i; j < defs.size(); ++j) {
      const JointAngleDef& d = defs[j];
      if (planned[j] || d.kind != head.kind || d.a != head.a || d.b != head.b || d.c != head.c || d.frame != head.frame)
        continue;
      planned[j] = 1;
      ConfidencePlan::Angle a;
      a.index = static_cast<int>(j);
      a.joint = d.joint;
      a.axis = static_cast<int>(d.axis);
      a.sign = d.sign;
      if (keep(j, a)) plan.angles.push_back(a);
    }
    g.last = static_cast<int>(plan.angles.size());
    if (g.last > g.first) plan.groups.push_back(g);
  }
}

// The plan of a model (frames and joint count; no angles, bones or options yet).
ConfidencePlan plan_of(const SkeletonModel& model) {
  if (model.frames().size() > kMaxFrames) throw std::invalid_argument("a skeleton model may define at most 16 body frames");
  ConfidencePlan plan;
  plan.num_joints = model.num_joints();
  plan.frames = model.frames();
  return plan;
}

// The batch kernels use AVX2 where the library was built with it and the CPU has it, unless
// MVMOCAP_SIMD=baseline asks for the baseline ones (to compare, and to test both).
bool use_avx2() {
#if defined(MVMOCAP_HAVE_AVX2)
  static const bool yes = [] {
    const char* simd = std::getenv("MVMOCAP_SIMD");
    return !(simd && std::string(simd) == "baseline") && __builtin_cpu_supports("avx2");
  }();
  return yes;
#else
  return false;
#endif
}

// Calls emit(angle, defined, x, y) for every planned angle of one skeleton (for_each_angle's).
template <class Emit>
void each_angle(const ConfidencePlan& plan, const double* p, const std::uint8_t* s, Emit&& emit) {
  bool tracked[kMaxJoints];
  tracked_mask(plan.num_joints, s, tracked);
  BodyFrame frames[kMaxFrames];
  make_frames(plan.frames, p, tracked, frames);
  for_each_angle(plan, p, tracked, frames, emit);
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
  ConfidencePlan plan = plan_of(model);
  plan_angles(model, [](std::size_t, ConfidencePlan::Angle&) { return true; }, plan);
  std::fill(angles_deg, angles_deg + model.angles().size(), kNaN);
  each_angle(plan, positions, states, [&](const ConfidencePlan::Angle& a, bool defined, double x, double y) {
    if (defined) angles_deg[a.index] = std::atan2(y, x) * kDeg;
  });
}

struct ConfidenceModel::Impl {
  SkeletonModel model_;
  std::optional<BodyProfile> profile_;
  ConfidencePlan plan_;
  Impl(SkeletonModel model, std::optional<BodyProfile> profile, const ConfidenceOptions& options);
  void batch_terms(bool rom, int count, std::size_t stride, const double* positions, const std::uint8_t* states,
                   double* out) const;
};

ConfidenceModel::ConfidenceModel(SkeletonModel model, std::optional<BodyProfile> profile,
                                 const ConfidenceOptions& options)
    : impl_(std::make_shared<const Impl>(std::move(model), std::move(profile), options)) {}

const SkeletonModel& ConfidenceModel::model() const { return impl_->model_; }
const std::optional<BodyProfile>& ConfidenceModel::profile() const { return impl_->profile_; }
const ConfidenceOptions& ConfidenceModel::options() const { return impl_->plan_.options; }

ConfidenceModel::Impl::Impl(SkeletonModel model, std::optional<BodyProfile> profile, const ConfidenceOptions& options)
    : model_(std::move(model)), profile_(std::move(profile)) {
  options.validate();
  plan_ = plan_of(model_);
  plan_.options = options;
  if (profile_ && (profile_->model().name() != model_.name() || profile_->model().num_joints() != model_.num_joints()))
    throw std::invalid_argument("profile: it is for skeleton model '" + profile_->model().name() +
                                "', the fusion uses '" + model_.name() + "'");
  // Every bone in topological order (parents first), with its measured length or 0.
  const std::vector<int> parents = model_.parents();
  for (int j : model_.topological_order()) {
    if (parents[j] < 0) continue;
    const double length = profile_ ? profile_->bone_lengths()[j] : 0.0;
    plan_.links.push_back({j, parents[j], !std::isnan(length) && length > 0.0 ? length : 0.0});
  }
  // Without a profile the model's published default ranges apply; a full circle never penalises.
  plan_angles(
      model_,
      [&](std::size_t i, ConfidencePlan::Angle& a) {
        const auto& d = model_.angles()[i];
        a.lo = (profile_ ? profile_->angle_min_deg()[i] : d.default_min_deg) / kDeg;
        a.hi = (profile_ ? profile_->angle_max_deg()[i] : d.default_max_deg) / kDeg;
        if (a.hi - a.lo >= 2.0 * kPi) return false;
        a.short_arc = a.hi - a.lo <= kPi;
        a.lo_x = std::cos(a.lo);
        a.lo_y = std::sin(a.lo);
        a.hi_x = std::cos(a.hi);
        a.hi_y = std::sin(a.hi);
        return true;
      },
      plan_);
}

void ConfidenceModel::Impl::batch_terms(bool rom, int count, std::size_t stride, const double* p, const std::uint8_t* s,
                                  double* out) const {
#if defined(MVMOCAP_HAVE_AVX2)
  if (use_avx2()) return batch_terms_avx2(plan_, rom, count, stride, p, s, out);
#endif
  batch_terms_over<Pack>(plan_, rom, count, stride, p, s, out);
}

void ConfidenceModel::state_term(const std::uint8_t* states, double* out) const {
  for (int j = 0; j < impl_->model_.num_joints(); ++j) out[j] = impl_->plan_.options.state_weights[states[j]];
}

void ConfidenceModel::bone_length_term(const double* p, const std::uint8_t* s, double* out) const {
  one_skeleton_terms(impl_->plan_, true, false, p, s, out);
}

void ConfidenceModel::range_of_motion_term(const double* p, const std::uint8_t* s, double* out) const {
  one_skeleton_terms(impl_->plan_, false, true, p, s, out);
}

void ConfidenceModel::angle_terms(const double* p, const std::uint8_t* s, double* out) const {
  std::fill(out, out + impl_->model_.angles().size(), 1.0);
  if (impl_->plan_.groups.empty()) return;
  each_angle(impl_->plan_, p, s, [&](const ConfidencePlan::Angle& a, bool defined, double x, double y) {
    if (defined) out[a.index] = past_bound(impl_->plan_, a, x, y);
  });
}

void ConfidenceModel::physical_term(const double* p, const std::uint8_t* s, double* out) const {
  one_skeleton_terms(impl_->plan_, true, true, p, s, out);
}

void ConfidenceModel::bone_length_terms(int count, std::size_t stride, const double* p, const std::uint8_t* s,
                                        double* out) const {
  impl_->batch_terms(false, count, stride, p, s, out);
}

void ConfidenceModel::physical_terms(int count, std::size_t stride, const double* p, const std::uint8_t* s,
                                     double* out) const {
  impl_->batch_terms(true, count, stride, p, s, out);
}

}  // namespace mvmocap
