#include "mvmocap/fusion.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "body_frame.hpp"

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
};

std::string position_label(int f, int k, int n, bool batch) {
  std::string s = "[";
  if (batch) s += std::to_string(f) + ", ";
  return s + std::to_string(k) + ", " + std::to_string(n) + "]";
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
  return method == FusionMethod::BoneLength || method == FusionMethod::Physical;
}

std::vector<std::string> method_names() {
  std::vector<std::string> out;
  for (const auto& m : kMethods) out.emplace_back(m.name);
  return out;
}

Fuser::Fuser(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options)
    : method_(method), options_(std::move(options)), confidence_(std::move(model), std::move(profile), options_.confidence) {
  if (method_needs_profile(method_) && !confidence_.profile())
    throw std::invalid_argument(std::string("profile: method '") + method_name(method_) +
                                "' needs a body profile (pre-measured bone lengths)");
  if (!(std::isfinite(options_.motion_scale) && options_.motion_scale > 0.0))
    throw std::invalid_argument("motion_scale must be finite and > 0");
  if (method_ == FusionMethod::BestView && options_.sensor_positions.empty())
    throw std::invalid_argument("sensor_positions: method 'best_view' needs each sensor's position in the world frame");
  for (const auto& c : options_.sensor_positions)
    if (!c.allFinite()) throw std::invalid_argument("sensor_positions contains NaN or inf");
  const int n = confidence_.model().num_joints();
  term_.resize(n);
  accumulator_.resize(static_cast<std::size_t>(4) * n);
  best_state_.resize(n);
}

void Fuser::reset() {
  previous_positions_.clear();
  previous_states_.clear();
  previous_sensors_ = -1;
}

void Fuser::validate(const SensorSkeletons& in, int num_frames, int first_frame) const {
  if (in.sensors < 1) throw std::invalid_argument("positions: at least one sensor is needed");
  if (num_frames < 0) throw std::invalid_argument("number of frames must be >= 0");
  if (in.positions == nullptr || in.states == nullptr) throw std::invalid_argument("positions and states are required");
  const int k = in.sensors, n = confidence_.model().num_joints();
  if (method_ == FusionMethod::BestView && static_cast<int>(options_.sensor_positions.size()) != k)
    throw std::invalid_argument("positions: " + std::to_string(k) + " sensors, but sensor_positions gives " +
                                std::to_string(options_.sensor_positions.size()));
  if (method_ == FusionMethod::Motion && previous_sensors_ >= 0 && previous_sensors_ != k)
    throw std::invalid_argument("positions: the sensor count changed from " + std::to_string(previous_sensors_) +
                                " to " + std::to_string(k) + " (call reset() first)");
  const std::size_t count = static_cast<std::size_t>(num_frames) * k * n;
  // Fast branch-free passes; the slow pass below only runs to name what is wrong.
  // (x - x is 0 for a finite x and NaN for NaN or inf.)
  const std::uint8_t* __restrict st = in.states;
  const double* __restrict p = in.positions;
  bool bad_state = false;
  for (std::size_t i = 0; i < count; ++i) bad_state |= st[i] >= kNumTrackingStates;
  double sum = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    const double z = (p[3 * i] - p[3 * i]) + (p[3 * i + 1] - p[3 * i + 1]) + (p[3 * i + 2] - p[3 * i + 2]);
    sum += st[i] != 0 ? z : 0.0;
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

void Fuser::best_view_weights(const SensorSkeletons& in, double* raw) const {
  const SkeletonModel& model = confidence_.model();
  const int k = in.sensors, n = model.num_joints();
  // How directly the body faces each sensor, judged from that sensor's own skeleton.
  std::vector<double> score(k, -std::numeric_limits<double>::infinity());
  for (int s = 0; s < k; ++s) {
    const double* p = in.positions + static_cast<std::size_t>(s) * n * 3;
    const std::uint8_t* st = in.states + static_cast<std::size_t>(s) * n;
    Eigen::Vector3d forward = Eigen::Vector3d::Zero();
    for (const auto& def : model.frames()) {
      const detail::BodyFrame f = detail::make_body_frame(def, p, st);
      if (f.valid) forward += f.forward;
    }
    if (forward.norm() < 1e-9 || st[model.root()] == 0) continue;
    const Eigen::Vector3d to_sensor = options_.sensor_positions[s] - detail::joint_position(p, model.root());
    if (to_sensor.norm() < 1e-9) continue;
    score[s] = forward.normalized().dot(to_sensor.normalized());
  }
  // Each joint from the best-scoring sensor that tracks it; sensors that tie share it equally,
  // so that the result does not depend on the order of the sensors.
  for (int j = 0; j < n; ++j) {
    double best = 0.0;
    bool any = false;
    for (int s = 0; s < k; ++s) {
      const std::size_t i = static_cast<std::size_t>(s) * n + j;
      if (in.states[i] == 0 || (in.confidence && !(in.confidence[i] > 0.0))) continue;
      if (!any || score[s] > best) best = score[s];
      any = true;
    }
    for (int s = 0; s < k; ++s) {
      const std::size_t i = static_cast<std::size_t>(s) * n + j;
      const bool usable = in.states[i] != 0 && !(in.confidence && !(in.confidence[i] > 0.0));
      raw[i] = any && usable && score[s] == best ? 1.0 : 0.0;
    }
  }
}

void Fuser::compute_weights(const SensorSkeletons& in, double* raw) {
  const SkeletonModel& model = confidence_.model();
  const int k = in.sensors, n = model.num_joints();
  if (method_ == FusionMethod::BestView) {
    best_view_weights(in, raw);
    return;
  }
  const auto& sw = options_.confidence.state_weights;
  const bool have_previous = method_ == FusionMethod::Motion && previous_sensors_ == k;
  for (int s = 0; s < k; ++s) {
    const double* p = in.positions + static_cast<std::size_t>(s) * n * 3;
    const std::uint8_t* st = in.states + static_cast<std::size_t>(s) * n;
    double* w = raw + static_cast<std::size_t>(s) * n;
    switch (method_) {
      case FusionMethod::Average:
        for (int j = 0; j < n; ++j) w[j] = st[j] != 0 ? 1.0 : 0.0;
        break;
      case FusionMethod::State:
        for (int j = 0; j < n; ++j) w[j] = sw[st[j]];
        break;
      case FusionMethod::BoneLength:
        confidence_.bone_length_term(p, st, term_.data());
        for (int j = 0; j < n; ++j) w[j] = sw[st[j]] * term_[j];
        break;
      case FusionMethod::Physical:
        confidence_.physical_term(p, st, term_.data());
        for (int j = 0; j < n; ++j) w[j] = sw[st[j]] * term_[j];
        break;
      case FusionMethod::Motion: {
        const double* q = have_previous ? previous_positions_.data() + static_cast<std::size_t>(s) * n * 3 : nullptr;
        const std::uint8_t* qs = have_previous ? previous_states_.data() + static_cast<std::size_t>(s) * n : nullptr;
        for (int j = 0; j < n; ++j) {
          double reliability = 1.0;
          if (q && st[j] != 0 && qs[j] != 0) {
            const double dx = p[3 * j] - q[3 * j], dy = p[3 * j + 1] - q[3 * j + 1], dz = p[3 * j + 2] - q[3 * j + 2];
            reliability = kernel_value(Kernel::Cauchy, std::sqrt(dx * dx + dy * dy + dz * dz), options_.motion_scale);
          }
          w[j] = sw[st[j]] * reliability;
        }
        break;
      }
      case FusionMethod::BestView:
        break;
    }
    if (in.confidence) {
      const double* c = in.confidence + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j)
        if (st[j] != 0) w[j] *= c[j];
    }
  }
  if (method_ == FusionMethod::Motion) {
    const std::size_t count = static_cast<std::size_t>(k) * n;
    previous_positions_.assign(in.positions, in.positions + 3 * count);
    previous_states_.assign(in.states, in.states + count);
    previous_sensors_ = k;
  }
}

namespace {

template <bool First>
void accumulate_sensor(int n, double* __restrict w, const std::uint8_t* __restrict st, const double* __restrict p,
                       double* __restrict acc, std::uint8_t* __restrict best) {
  // Branch-free so that it vectorises; a NotTracked joint's position (maybe NaN) is never used.
  // w: the sensor's raw weights in, the weights used (0 where the joint is not used) out.
  for (int j = 0; j < n; ++j) {
    const double wr = w[j], px = p[3 * j], py = p[3 * j + 1], pz = p[3 * j + 2];
    const std::uint8_t sr = st[j];
    const bool use = (sr != 0) & (wr > 0.0);
    const double wj = use ? wr : 0.0, x = use ? px : 0.0, y = use ? py : 0.0, z = use ? pz : 0.0;
    const std::uint8_t sj = use ? sr : 0;
    w[j] = wj;
    if constexpr (First) {
      acc[j] = wj;
      acc[n + j] = wj * x;
      acc[2 * n + j] = wj * y;
      acc[3 * n + j] = wj * z;
      best[j] = sj;
    } else {
      acc[j] += wj;
      acc[n + j] += wj * x;
      acc[2 * n + j] += wj * y;
      acc[3 * n + j] += wj * z;
      best[j] = sj > best[j] ? sj : best[j];
    }
  }
}

}  // namespace

void Fuser::fuse_unchecked(const SensorSkeletons& in, const FusedSkeletonView& out) {
  const int k = in.sensors, n = confidence_.model().num_joints();
  const std::size_t kn = static_cast<std::size_t>(k) * n;
  if (raw_weights_.size() < kn) raw_weights_.resize(kn);
  double* raw = raw_weights_.data();
  compute_weights(in, raw);
  // Eq. 2, accumulated sensor by sensor into W, W x, W y, W z (each N long).
  double* __restrict acc = accumulator_.data();
  std::uint8_t* __restrict best = best_state_.data();
  for (int s = 0; s < k; ++s) {
    double* w = raw + static_cast<std::size_t>(s) * n;
    const std::uint8_t* st = in.states + static_cast<std::size_t>(s) * n;
    const double* p = in.positions + static_cast<std::size_t>(s) * n * 3;
    if (s == 0) accumulate_sensor<true>(n, w, st, p, acc, best);
    else accumulate_sensor<false>(n, w, st, p, acc, best);
  }
  double* __restrict op = out.positions;
  std::uint8_t* __restrict os = out.states;
  for (int j = 0; j < n; ++j) {
    const double total = acc[j];
    const double inv = total > 0.0 ? 1.0 / total : kNaN;  // NaN positions where nobody gives the joint
    acc[j] = total > 0.0 ? inv : 0.0;                      // reused below for the weights
    op[3 * j] = acc[n + j] * inv;
    op[3 * j + 1] = acc[2 * n + j] * inv;
    op[3 * j + 2] = acc[3 * n + j] * inv;
    os[j] = total > 0.0 ? best[j] : 0;
  }
  if (out.weights)
    for (int s = 0; s < k; ++s) {
      const double* __restrict w = raw + static_cast<std::size_t>(s) * n;
      double* __restrict ow = out.weights + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j) ow[j] = w[j] * acc[j];
    }
}

void Fuser::fuse(const SensorSkeletons& input, const FusedSkeletonView& output) {
  validate(input, 1, -1);
  fuse_unchecked(input, output);
}

FusedSkeleton Fuser::fuse(const SensorSkeletons& input) {
  const int n = confidence_.model().num_joints();
  FusedSkeleton result;
  result.positions.resize(static_cast<std::size_t>(n) * 3);
  result.states.resize(n);
  result.weights.resize(static_cast<std::size_t>(input.sensors > 0 ? input.sensors : 0) * n);
  fuse(input, {result.positions.data(), result.states.data(), result.weights.data()});
  return result;
}

void Fuser::fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output) {
  validate(frames, 0, 0);  // the shape checks, even for zero frames
  const int k = frames.sensors, n = confidence_.model().num_joints();
  const std::size_t in_stride = static_cast<std::size_t>(k) * n;
  // Validated block by block just before fusing, while the block is in cache; a bad frame
  // leaves the fuser as it was before the call (Motion's previous frame).
  const auto saved_positions = previous_positions_;
  const auto saved_states = previous_states_;
  const int saved_sensors = previous_sensors_;
  constexpr int kBlock = 64;
  try {
    for (int first = 0; first < num_frames; first += kBlock) {
      const int count = num_frames - first < kBlock ? num_frames - first : kBlock;
      SensorSkeletons block = frames;
      block.positions = frames.positions + 3 * in_stride * first;
      block.states = frames.states + in_stride * first;
      if (frames.confidence) block.confidence = frames.confidence + in_stride * first;
      validate(block, count, first);
      for (int f = first; f < first + count; ++f) {
        SensorSkeletons one = frames;
        one.positions = frames.positions + 3 * in_stride * f;
        one.states = frames.states + in_stride * f;
        if (frames.confidence) one.confidence = frames.confidence + in_stride * f;
        FusedSkeletonView o;
        o.positions = output.positions + static_cast<std::size_t>(3) * n * f;
        o.states = output.states + static_cast<std::size_t>(n) * f;
        o.weights = output.weights ? output.weights + in_stride * f : nullptr;
        fuse_unchecked(one, o);
      }
    }
  } catch (...) {
    previous_positions_ = saved_positions;
    previous_states_ = saved_states;
    previous_sensors_ = saved_sensors;
    throw;
  }
}

}  // namespace mvmocap
