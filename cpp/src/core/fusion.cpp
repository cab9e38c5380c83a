#include "mvmocap/fusion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "fusion/average_weights.hpp"
#include "fusion/best_view_weights.hpp"
#include "fusion/bone_length_weights.hpp"
#include "fusion/motion_weights.hpp"
#include "fusion/physical_weights.hpp"
#include "fusion/rigid_fit.hpp"
#include "fusion/robust_weights.hpp"
#include "fusion/state_weights.hpp"
#include "fusion/view_weights.hpp"

namespace mvmocap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct MethodName {
  FusionMethod method;
  const char* name;
};
constexpr MethodName kMethods[] = {
    {FusionMethod::Average, "average"},       {FusionMethod::State, "state"},
    {FusionMethod::BoneLength, "bone_length"}, {FusionMethod::Physical, "physical"},
    {FusionMethod::BestView, "best_view"},    {FusionMethod::Motion, "motion"},
    {FusionMethod::Robust, "robust"},
};

std::string position_label(int f, int k, int n, bool batch) {
  std::string s = "[";
  if (batch) s += std::to_string(f) + ", ";
  return s + std::to_string(k) + ", " + std::to_string(n) + "]";
}

// Eq. 2 (the confidence-weighted mean), joint by joint over the sensors (the sums in registers, sensors in order); K: the sensor
// count when known at compile time (0: k). Branch-free: a joint that is not used (NotTracked, or
// no weight) adds 0 and its position (maybe NaN) is never read into a sum. given: the raw weights,
// or (Weigh) the terms, weighted here by sw[state]; used: the weights used, unnormalised;
// inv_total: 1 / each joint's total weight, 0 where it has none.
template <int K, bool Weigh>
void weighted_mean(int k, int n, const double* given, const double* __restrict sw,
                   const std::uint8_t* __restrict states, const double* __restrict positions, double* used,
                   double* __restrict inv_total, const FusedSkeletonView& out) {
  const int sensors = K > 0 ? K : k;
  double* __restrict op = out.positions;
  std::uint8_t* __restrict os = out.states;
  for (int j = 0; j < n; ++j) {
    double total = 0.0, x = 0.0, y = 0.0, z = 0.0;
    std::uint8_t best = 0;
    for (int s = 0; s < sensors; ++s) {
      const std::size_t i = static_cast<std::size_t>(s) * n + j;
      const std::uint8_t sr = states[i];
      const double wr = Weigh ? given[i] * sw[sr] : given[i];
      const double px = positions[3 * i], py = positions[3 * i + 1], pz = positions[3 * i + 2];
      const bool use = (sr != 0) & (wr > 0.0);
      const double wj = use ? wr : 0.0;
      used[i] = wj;
      total += wj;
      x += wj * (use ? px : 0.0);
      y += wj * (use ? py : 0.0);
      z += wj * (use ? pz : 0.0);
      best = use && sr > best ? sr : best;
    }
    const double inv = total > 0.0 ? 1.0 / total : kNaN;  // NaN positions where nobody gives the joint
    op[3 * j] = x * inv;
    op[3 * j + 1] = y * inv;
    op[3 * j + 2] = z * inv;
    os[j] = total > 0.0 ? best : 0;
    inv_total[j] = total > 0.0 ? inv : 0.0;
  }
}

// The weighted mean for k sensors, unrolled for 2-4.
template <bool Weigh>
auto weighted_mean_kernel(int k) {
  switch (k) {
    case 2: return &weighted_mean<2, Weigh>;
    case 3: return &weighted_mean<3, Weigh>;
    case 4: return &weighted_mean<4, Weigh>;
    default: return &weighted_mean<0, Weigh>;
  }
}

}  // namespace

FusionMethod method_from_name(std::string_view name) {
  for (const auto& m : kMethods)
    if (name == m.name) return m.method;
  std::string known;
  for (const auto& m : kMethods) known += (known.empty() ? "" : ", ") + std::string(m.name);
  throw std::invalid_argument("method: unknown fusion method '" + std::string(name) + "' (known: " + known + ")");
}

const char* method_name(FusionMethod method) {
  for (const auto& m : kMethods)
    if (m.method == method) return m.name;
  return "?";
}

bool method_needs_profile(FusionMethod method) {
  return method == FusionMethod::BoneLength || method == FusionMethod::Physical || method == FusionMethod::Robust;
}

std::vector<std::string> method_names() {
  std::vector<std::string> out;
  for (const auto& m : kMethods) out.emplace_back(m.name);
  return out;
}

// Each method's per-view weights, one unit each (fusion/*_weights.hpp, one interface): the fuser
// visits the one it holds once per call, so that every frame's path is the method's own, inlined.
using ViewWeights = std::variant<detail::AverageWeights, detail::StateWeights, detail::BoneLengthWeights,
                                 detail::PhysicalWeights, detail::BestViewWeights, detail::MotionWeights,
                                 detail::RobustWeights>;

namespace {
ViewWeights weights_of(FusionMethod method) {
  switch (method) {
    case FusionMethod::Average: return detail::AverageWeights{};
    case FusionMethod::State: return detail::StateWeights{};
    case FusionMethod::BoneLength: return detail::BoneLengthWeights{};
    case FusionMethod::Physical: return detail::PhysicalWeights{};
    case FusionMethod::BestView: return detail::BestViewWeights{};
    case FusionMethod::Motion: return detail::MotionWeights{};
    case FusionMethod::Robust: return detail::RobustWeights{};
  }
  throw std::invalid_argument("method: not a fusion method");
}
}  // namespace

struct Fuser::Impl {
  Impl(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options);
  void reset() { std::visit([](auto& w) { w.reset(); }, weights_); }
  void fuse(const SensorSkeletons& input, const FusedSkeletonView& output);
  void fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output);
  // first_frame: the batch index of the input's first frame for messages, -1 for a single frame.
  void validate(const SensorSkeletons& input, int num_frames, int first_frame) const;
  template <class Weights>
  void fuse_frames(Weights& weights, const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output);
  // frame: the frame's index in the block the weights were prepared for, -1 for a frame of its own.
  template <class Weights>
  void fuse_unchecked(Weights& weights, const SensorSkeletons& input, const FusedSkeletonView& output, int frame);
  detail::WeightContext context() const { return {confidence_, options_}; }

  FusionMethod method_;
  FuserOptions options_;
  ConfidenceModel confidence_;
  ViewWeights weights_;
  std::vector<double> raw_weights_, inv_total_;  // inv_total_: 1 / each joint's total weight
  std::vector<std::uint8_t> states_scratch_;       // a frame's states when the caller wants none
  std::vector<double> confidence_scratch_;         // rigid: a frame's confidences when the caller wants none
};

Fuser::Impl::Impl(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options)
    : method_(method),
      options_(std::move(options)),
      confidence_(std::move(model), std::move(profile), options_.confidence),
      weights_(weights_of(method)) {
  if (method_needs_profile(method_) && !confidence_.profile())
    throw std::invalid_argument(std::string("profile: method '") + method_name(method_) +
                                "' needs a body profile (pre-measured bone lengths)");
  if (!(std::isfinite(options_.motion_scale) && options_.motion_scale > 0.0))
    throw std::invalid_argument("motion_scale must be finite and > 0");
  if (method_ == FusionMethod::BestView && options_.sensor_positions.empty())
    throw std::invalid_argument(std::string("sensor_positions: method '") + method_name(method_) +
                                "' needs each sensor's position in the world frame");
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) throw std::invalid_argument(std::string(name) + " must be finite and > 0");
  };
  positive(options_.outlier_distance, "outlier_distance");
  positive(options_.filter_min_cutoff_hz, "filter_min_cutoff_hz");
  positive(options_.frame_rate_hz, "frame_rate_hz");
  if (!(std::isfinite(options_.filter_beta) && options_.filter_beta >= 0.0))
    throw std::invalid_argument("filter_beta must be finite and >= 0");
  if (options_.rigid && !confidence_.profile())
    throw std::invalid_argument("rigid: needs a body profile (the bone lengths to keep)");
  if (options_.rigid_iterations < 0) throw std::invalid_argument("rigid_iterations must be >= 0");
  for (const auto& c : options_.sensor_positions)
    if (!c.allFinite()) throw std::invalid_argument("sensor_positions contains NaN or inf");
  inv_total_.resize(confidence_.model().num_joints());
}

void Fuser::Impl::validate(const SensorSkeletons& in, int num_frames, int first_frame) const {
  if (in.sensors < 1) throw std::invalid_argument("positions: at least one sensor is needed");
  if (num_frames < 0) throw std::invalid_argument("number of frames must be >= 0");
  if (in.positions == nullptr || in.states == nullptr) throw std::invalid_argument("positions and states are required");
  const int k = in.sensors, n = confidence_.model().num_joints();
  std::visit([&](const auto& w) { w.check(context(), in); }, weights_);
  const std::size_t count = static_cast<std::size_t>(num_frames) * k * n;
  // Fast branch-free passes; the slow pass below only runs to name what is wrong.
  // (x - x is 0 for a finite x and NaN for NaN or inf.)
  const std::uint8_t* __restrict st = in.states;
  const double* __restrict p = in.positions;
  std::uint8_t max_state = 0;  // a max, not an |=, so that it vectorises
  for (std::size_t i = 0; i < count; ++i) max_state = st[i] > max_state ? st[i] : max_state;
  const bool bad_state = max_state >= kNumTrackingStates;
  // Every coordinate finite (the usual case, one vectorised pass), else only the tracked ones
  // (NaN and inf are allowed where a joint is NotTracked).
  double sum = 0.0;
#pragma omp simd reduction(+ : sum)
  for (std::size_t i = 0; i < 3 * count; ++i) sum += p[i] - p[i];
  if (sum != 0.0) {  // NaN
    sum = 0.0;
    for (std::size_t i = 0; i < count; ++i) {
      const double z = (p[3 * i] - p[3 * i]) + (p[3 * i + 1] - p[3 * i + 1]) + (p[3 * i + 2] - p[3 * i + 2]);
      sum += st[i] != 0 ? z : 0.0;
    }
  }
  bool bad_confidence = false;
  if (in.confidence)
    for (std::size_t i = 0; i < count; ++i) {
      const double c = in.confidence[i];
      bad_confidence |= st[i] != 0 && !(c - c == 0.0 && c >= 0.0);
    }
  if (!bad_state && sum == 0.0 && !bad_confidence) return;
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint8_t s = in.states[i];
    const int f = first_frame + static_cast<int>(i / (static_cast<std::size_t>(k) * n)),
              kk = static_cast<int>(i / n % k), nn = static_cast<int>(i % n);
    const bool batch = first_frame >= 0;
    if (s >= kNumTrackingStates)
      throw std::invalid_argument("states" + position_label(f, kk, nn, batch) + " = " + std::to_string(s) +
                                  " is not a tracking state (0 NotTracked, 1 Inferred, 2 Tracked)");
    if (s == 0) continue;
    const double* q = in.positions + 3 * i;
    const bool bad_conf = in.confidence != nullptr && !(std::isfinite(in.confidence[i]) && in.confidence[i] >= 0.0);
    if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2]) || bad_conf) {
      const std::string where =
          position_label(f, kk, nn, batch) + " (joint " + confidence_.model().joint_names()[nn] + ")";
      if (bad_conf)
        throw std::invalid_argument("confidence" + where + " must be finite and >= 0 where the joint is tracked");
      throw std::invalid_argument("positions" + where + " is NaN or inf but its state is " +
                                  (s == 1 ? "Inferred" : "Tracked"));
    }
  }
}

template <class Weights>
void Fuser::Impl::fuse_unchecked(Weights& weights, const SensorSkeletons& given, const FusedSkeletonView& asked,
                                 int frame) {
  const detail::WeightContext c = context();
  const SensorSkeletons in = weights.view(c, given);
  const int k = in.sensors, n = confidence_.model().num_joints();
  FusedSkeletonView out = asked;
  if (!out.states) {  // not asked for: the frame's states still decide (robust's filter reads them)
    if (states_scratch_.size() < static_cast<std::size_t>(n)) states_scratch_.resize(n);
    out.states = states_scratch_.data();
  }
  const std::size_t kn = static_cast<std::size_t>(k) * n;
  if (raw_weights_.size() < kn) raw_weights_.resize(kn);
  double* raw = raw_weights_.data();
  const detail::Eq2Weights w = weights.weigh(c, in, frame, raw);
  double* __restrict inv_total = inv_total_.data();
  const auto fuse = w.state_weights ? weighted_mean_kernel<true>(k) : weighted_mean_kernel<false>(k);
  fuse(k, n, w.given, w.state_weights, in.states, in.positions, raw, inv_total, out);
  if (out.weights)
    for (int s = 0; s < k; ++s) {
      const double* __restrict ws = raw + static_cast<std::size_t>(s) * n;
      double* __restrict ow = out.weights + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j) ow[j] = ws[j] * inv_total[j];
    }
  double* conf = out.confidence;
  if (!conf && options_.rigid) {
    if (confidence_scratch_.size() < static_cast<std::size_t>(n)) confidence_scratch_.resize(n);
    conf = confidence_scratch_.data();
  }
  if (conf) {  // sum_k w_kn c_kn = sum_k c_kn^2 / sum_k c_kn
    double* __restrict oc = conf;
    for (int j = 0; j < n; ++j) oc[j] = 0.0;
    for (int s = 0; s < k; ++s) {
      const double* __restrict ws = raw + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j) oc[j] += ws[j] * ws[j] * inv_total[j];
    }
  }
  weights.finish(c, out);
  if (options_.rigid)
    detail::rigid_fit(confidence_.model(), *confidence_.profile(), options_.rigid_iterations, out, conf);
}

void Fuser::Impl::fuse(const SensorSkeletons& input, const FusedSkeletonView& output) {
  validate(input, 1, -1);
  std::visit([&](auto& w) { fuse_unchecked(w, input, output, -1); }, weights_);
}

FusedSkeleton Fuser::fuse(const SensorSkeletons& input) {
  const int n = model().num_joints();
  FusedSkeleton result;
  result.positions.resize(static_cast<std::size_t>(n) * 3);
  result.states.resize(n);
  result.weights.resize(static_cast<std::size_t>(input.sensors > 0 ? input.sensors : 0) * n);
  result.confidence.resize(n);
  fuse(input, {result.positions.data(), result.states.data(), result.weights.data(), result.confidence.data()});
  return result;
}

void Fuser::Impl::fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output) {
  validate(frames, 0, 0);  // the shape checks, even for zero frames
  std::visit([&](auto& w) { fuse_frames(w, frames, num_frames, output); }, weights_);
}

template <class Weights>
void Fuser::Impl::fuse_frames(Weights& weights, const SensorSkeletons& frames, int num_frames,
                              const FusedSkeletonView& output) {
  const int k = frames.sensors, n = confidence_.model().num_joints();
  const std::size_t in_stride = static_cast<std::size_t>(k) * n;
  // Validated block by block just before fusing, while the block is in cache; a bad frame
  // leaves the fuser as it was before the call (the stateful methods' previous frames).
  const Weights saved = weights;
  constexpr int kBlock = 64;
  try {
    for (int first = 0; first < num_frames; first += kBlock) {
      const int count = num_frames - first < kBlock ? num_frames - first : kBlock;
      SensorSkeletons block = frames;
      block.positions = frames.positions + 3 * in_stride * first;
      block.states = frames.states + in_stride * first;
      if (frames.confidence) block.confidence = frames.confidence + in_stride * first;
      validate(block, count, first);
      weights.prepare(context(), block, count);
      for (int f = first; f < first + count; ++f) {
        SensorSkeletons one = frames;
        one.positions = frames.positions + 3 * in_stride * f;
        one.states = frames.states + in_stride * f;
        if (frames.confidence) one.confidence = frames.confidence + in_stride * f;
        FusedSkeletonView o;
        o.positions = output.positions + static_cast<std::size_t>(3) * n * f;
        o.states = output.states ? output.states + static_cast<std::size_t>(n) * f : nullptr;
        o.weights = output.weights ? output.weights + in_stride * f : nullptr;
        o.confidence = output.confidence ? output.confidence + static_cast<std::size_t>(n) * f : nullptr;
        fuse_unchecked(weights, one, o, f - first);
      }
    }
  } catch (...) {
    weights = saved;
    throw;
  }
}

Fuser::Fuser(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options)
    : impl_(std::make_unique<Impl>(std::move(model), std::move(profile), method, std::move(options))) {}
Fuser::~Fuser() = default;
Fuser::Fuser(const Fuser& other) : impl_(std::make_unique<Impl>(*other.impl_)) {}
Fuser& Fuser::operator=(const Fuser& other) {
  if (this != &other) impl_ = std::make_unique<Impl>(*other.impl_);
  return *this;
}
Fuser::Fuser(Fuser&&) noexcept = default;
Fuser& Fuser::operator=(Fuser&&) noexcept = default;

void Fuser::fuse(const SensorSkeletons& input, const FusedSkeletonView& output) { impl_->fuse(input, output); }
void Fuser::fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output) {
  impl_->fuse_batch(frames, num_frames, output);
}
void Fuser::reset() { impl_->reset(); }
const SkeletonModel& Fuser::model() const { return impl_->confidence_.model(); }
const std::optional<BodyProfile>& Fuser::profile() const { return impl_->confidence_.profile(); }
FusionMethod Fuser::method() const { return impl_->method_; }
const FuserOptions& Fuser::options() const { return impl_->options_; }

}  // namespace mvmocap
