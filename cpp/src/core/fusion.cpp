#include "mvmocap/fusion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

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
    {FusionMethod::Robust, "robust"},
};

std::string position_label(int f, int k, int n, bool batch) {
  std::string s = "[";
  if (batch) s += std::to_string(f) + ", ";
  return s + std::to_string(k) + ", " + std::to_string(n) + "]";
}

// Eq. 2, joint by joint over the sensors (the sums in registers, sensors in order); K: the sensor
// count when known at compile time (0: k). Branch-free: a joint that is not used (NotTracked, or
// no weight) adds 0 and its position (maybe NaN) is never read into a sum. given: the raw weights,
// or (Weigh) the terms, weighted here by sw[state]; used: the weights used, unnormalised;
// inv_total: 1 / each joint's total weight, 0 where it has none.
template <int K, bool Weigh>
void eq2(int k, int n, const double* given, const double* __restrict sw, const std::uint8_t* __restrict states,
         const double* __restrict positions, double* used, double* __restrict inv_total, const FusedSkeletonView& out) {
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

// Average's weights by state: any estimate counts once.
constexpr std::array<double, kNumTrackingStates> kAverageWeights{0.0, 1.0, 1.0};

// eq2 for k sensors, unrolled for 2-4.
template <bool Weigh>
auto eq2_for(int k) {
  switch (k) {
    case 2: return &eq2<2, Weigh>;
    case 3: return &eq2<3, Weigh>;
    case 4: return &eq2<4, Weigh>;
    default: return &eq2<0, Weigh>;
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

struct Fuser::Impl {
  Impl(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options);
  void reset();
  void fuse(const SensorSkeletons& input, const FusedSkeletonView& output);
  void fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output);
  // first_frame: the batch index of the input's first frame for messages, -1 for a single frame.
  void validate(const SensorSkeletons& input, int num_frames, int first_frame) const;
  // terms: null, or the frame's bone-length or physical terms (K x N) computed beforehand.
  void fuse_unchecked(const SensorSkeletons& input, const FusedSkeletonView& output, const double* terms = nullptr);
  void compute_weights(const SensorSkeletons& input, double* raw_weights, const double* terms);
  void best_view_weights(const SensorSkeletons& input, double* raw_weights) const;
  SensorSkeletons robust_unmirror(const SensorSkeletons& input);
  void robust_reject_outliers(const SensorSkeletons& input, double* raw_weights) const;
  void robust_filter(const FusedSkeletonView& output);
  void rigid_fit(const FusedSkeletonView& output, const double* confidence) const;
  FusionMethod method_;
  FuserOptions options_;
  ConfidenceModel confidence_;
  std::vector<double> raw_weights_, inv_total_;  // inv_total_: 1 / each joint's total weight
  std::vector<double> ones_;                       // state, average: eq. 2's terms, all 1
  std::vector<std::uint8_t> states_scratch_;       // a frame's states when the caller wants none
  std::vector<double> confidence_scratch_;         // rigid: a frame's confidences when the caller wants none
  std::vector<double> block_terms_;                // fuse_batch: a block's terms, F x K x N
  std::vector<double> previous_positions_;   // Motion: K x N x 3 of the last frame
  std::vector<int> mirror_;                  // joint -> its left/right counterpart (itself on the midline)
  std::vector<double> robust_positions_;     // Robust: the input with mirrored sensors swapped back
  std::vector<std::uint8_t> robust_states_;
  std::vector<double> filter_x_, filter_dx_;  // Robust: One Euro state, N x 3 each
  std::vector<std::uint8_t> filter_valid_;
  Eigen::Vector3d previous_forward_ = Eigen::Vector3d::Zero();  // Robust: the body's last facing
  std::vector<std::uint8_t> previous_states_;
  int previous_sensors_ = -1;
};

Fuser::Impl::Impl(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method, FuserOptions options)
    : method_(method), options_(std::move(options)), confidence_(std::move(model), std::move(profile), options_.confidence) {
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
  const int n = confidence_.model().num_joints();
  mirror_ = confidence_.model().mirror_joints();
  inv_total_.resize(n);
  filter_x_.assign(static_cast<std::size_t>(3) * n, 0.0);
  filter_dx_.assign(static_cast<std::size_t>(3) * n, 0.0);
  filter_valid_.assign(n, 0);
}

void Fuser::Impl::reset() {
  previous_positions_.clear();
  previous_states_.clear();
  previous_sensors_ = -1;
  std::fill(filter_valid_.begin(), filter_valid_.end(), 0);
  previous_forward_.setZero();
}

void Fuser::Impl::validate(const SensorSkeletons& in, int num_frames, int first_frame) const {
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

void Fuser::Impl::best_view_weights(const SensorSkeletons& in, double* raw) const {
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
      if (f.valid) forward += f.forward();
    }
    if (forward.norm() < 1e-9 || st[model.root()] == 0) continue;
    const Eigen::Vector3d to_sensor = options_.sensor_positions[s] - Eigen::Map<const Eigen::Vector3d>(p + 3 * model.root());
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

void Fuser::Impl::compute_weights(const SensorSkeletons& in, double* raw, const double* terms) {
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
      case FusionMethod::Physical:
      case FusionMethod::Robust:
        if (terms) std::copy(terms + static_cast<std::size_t>(s) * n, terms + static_cast<std::size_t>(s + 1) * n, w);
        else if (method_ == FusionMethod::BoneLength) confidence_.bone_length_term(p, st, w);
        else confidence_.physical_term(p, st, w);
        for (int j = 0; j < n; ++j) w[j] *= sw[st[j]];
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

void Fuser::Impl::fuse_unchecked(const SensorSkeletons& given, const FusedSkeletonView& asked, const double* terms) {
  const SensorSkeletons in = method_ == FusionMethod::Robust ? robust_unmirror(given) : given;
  const int k = in.sensors, n = confidence_.model().num_joints();
  FusedSkeletonView out = asked;
  if (!out.states) {  // not asked for: the frame's states still decide (robust's filter reads them)
    if (states_scratch_.size() < static_cast<std::size_t>(n)) states_scratch_.resize(n);
    out.states = states_scratch_.data();
  }
  const std::size_t kn = static_cast<std::size_t>(k) * n;
  if (raw_weights_.size() < kn) raw_weights_.resize(kn);
  double* raw = raw_weights_.data();
  // Precomputed terms (bone length, physical) are weighted by state inside eq. 2's loop, and so
  // are state's and average's weights, which are the state weights alone (times 1: exact).
  const bool by_state = (method_ == FusionMethod::State || method_ == FusionMethod::Average) && !in.confidence;
  const bool weigh_terms = (terms != nullptr && in.confidence == nullptr) || by_state;
  if (by_state && ones_.size() < kn) ones_.assign(kn, 1.0);
  if (!weigh_terms) compute_weights(in, raw, terms);
  if (method_ == FusionMethod::Robust) robust_reject_outliers(in, raw);
  double* __restrict inv_total = inv_total_.data();
  const double* sw = !weigh_terms ? nullptr
                     : method_ == FusionMethod::Average ? kAverageWeights.data()
                                                        : options_.confidence.state_weights.data();
  const double* given_weights = by_state ? ones_.data() : weigh_terms ? terms : raw;
  const auto fuse = weigh_terms ? eq2_for<true>(k) : eq2_for<false>(k);
  fuse(k, n, given_weights, sw, in.states, in.positions, raw, inv_total, out);
  if (out.weights)
    for (int s = 0; s < k; ++s) {
      const double* __restrict w = raw + static_cast<std::size_t>(s) * n;
      double* __restrict ow = out.weights + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j) ow[j] = w[j] * inv_total[j];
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
      const double* __restrict w = raw + static_cast<std::size_t>(s) * n;
      for (int j = 0; j < n; ++j) oc[j] += w[j] * w[j] * inv_total[j];
    }
  }
  if (method_ == FusionMethod::Robust) robust_filter(out);
  if (options_.rigid) rigid_fit(out, conf);
}

void Fuser::Impl::rigid_fit(const FusedSkeletonView& out, const double* confidence) const {
  // Position-based projection on the tree of bones: each pass moves a bone's two joints along it
  // until it has the profile's length, in inverse proportion to their confidences (a joint seen
  // well moves little); a last pass from the root outwards makes every length exact, each child
  // placed on the line from its (final) parent through where the passes left it.
  const SkeletonModel& model = confidence_.model();
  const std::vector<int>& parents = model.parents();
  const std::vector<double>& lengths = confidence_.profile()->bone_lengths();
  double* p = out.positions;
  const std::uint8_t* s = out.states;
  auto bone = [&](int j, double* d) {  // child - parent, its length; 0 when the bone is not there
    const int a = parents[j];
    if (a < 0 || !s[j] || !s[a] || !std::isfinite(lengths[j])) return 0.0;
    double len2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      d[c] = p[3 * j + c] - p[3 * a + c];
      len2 += d[c] * d[c];
    }
    return len2 > 1e-18 ? std::sqrt(len2) : 0.0;
  };
  double d[3];
  for (int pass = 0; pass < options_.rigid_iterations; ++pass)
    for (int j : model.topological_order()) {
      const double len = bone(j, d);
      if (len == 0.0) continue;
      const int a = parents[j];
      const double wa = 1.0 / (confidence[a] + 1e-3), wb = 1.0 / (confidence[j] + 1e-3);
      const double step = (len - lengths[j]) / (len * (wa + wb));
      for (int c = 0; c < 3; ++c) {
        p[3 * a + c] += wa * step * d[c];
        p[3 * j + c] -= wb * step * d[c];
      }
    }
  for (int j : model.topological_order()) {
    const double len = bone(j, d);
    if (len == 0.0) continue;
    const int a = parents[j];
    for (int c = 0; c < 3; ++c) p[3 * j + c] = p[3 * a + c] + d[c] * (lengths[j] / len);
  }
}

SensorSkeletons Fuser::Impl::robust_unmirror(const SensorSkeletons& in) {
  const SkeletonModel& model = confidence_.model();
  const int k = in.sensors, n = model.num_joints();
  const std::size_t kn = static_cast<std::size_t>(k) * n;
  robust_positions_.assign(in.positions, in.positions + 3 * kn);
  robust_states_.assign(in.states, in.states + kn);
  if (k < 2 || k > 12) return {robust_positions_.data(), robust_states_.data(), in.confidence, k};
  // Agreement of each pair of sensors as they are and with one of them mirrored (left and right
  // swapped): a capped sum of squared distances over the joints both give.
  constexpr double kCap = 0.3 * 0.3;
  auto cost = [&](int a, int b, bool mirrored) {
    double c = 0.0;
    const double* pa = in.positions + static_cast<std::size_t>(a) * n * 3;
    const double* pb = in.positions + static_cast<std::size_t>(b) * n * 3;
    const std::uint8_t* sa = in.states + static_cast<std::size_t>(a) * n;
    const std::uint8_t* sb = in.states + static_cast<std::size_t>(b) * n;
    for (int j = 0; j < n; ++j) {
      const int ja = mirrored ? mirror_[j] : j;
      if (!sa[ja] || !sb[j]) continue;
      const double dx = pa[3 * ja] - pb[3 * j], dy = pa[3 * ja + 1] - pb[3 * j + 1], dz = pa[3 * ja + 2] - pb[3 * j + 2];
      c += std::min(dx * dx + dy * dy + dz * dz, kCap);
    }
    return c;
  };
  std::vector<double> same(static_cast<std::size_t>(k) * k), diff(static_cast<std::size_t>(k) * k);
  for (int a = 0; a < k; ++a)
    for (int b = a + 1; b < k; ++b) {
      same[a * k + b] = cost(a, b, false);
      diff[a * k + b] = cost(a, b, true);
    }
  // The swap pattern (sensor 0 fixed: swapping every sensor agrees just as well) that agrees best.
  unsigned best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (unsigned mask = 0; mask < (1u << (k - 1)); ++mask) {
    const unsigned full = mask << 1;
    double c = 0.0;
    for (int a = 0; a < k; ++a)
      for (int b = a + 1; b < k; ++b) c += ((full >> a & 1u) == (full >> b & 1u)) ? same[a * k + b] : diff[a * k + b];
    if (c < best_cost) best_cost = c, best = full;
  }
  // Swaps the skeletons of the sensors in `mask` in robust_positions_ / robust_states_.
  auto apply = [&](unsigned mask) {
    for (int a = 0; a < k; ++a) {
      if (!(mask >> a & 1u)) continue;
      const std::size_t base = static_cast<std::size_t>(a) * n;
      for (int j = 0; j < n; ++j) {
        const int src = mirror_[j];
        for (int c = 0; c < 3; ++c) robust_positions_[3 * (base + j) + c] = in.positions[3 * (base + src) + c];
        robust_states_[base + j] = in.states[base + src];
      }
    }
  };
  const unsigned complement = ~best & ((1u << k) - 1u);
  // Under a pattern: the mean skeleton's forward direction (from the first body frame), and how
  // plausible the corrected skeletons are: the sum of their angles' own range-of-motion terms.
  // Seen mirrored, a body's feet point backwards, its knees bend forwards and it leans back.
  struct Reading {
    Eigen::Vector3d forward = Eigen::Vector3d::Zero();
    double plausibility = 0.0;
  };
  std::vector<double> mean(static_cast<std::size_t>(3) * n), angles(model.angles().size());
  std::vector<std::uint8_t> mean_states(n);
  auto read = [&](unsigned mask) {
    robust_positions_.assign(in.positions, in.positions + 3 * kn);
    robust_states_.assign(in.states, in.states + kn);
    apply(mask);
    Reading r;
    for (int a = 0; a < k; ++a) {
      const std::size_t base = static_cast<std::size_t>(a) * n;
      confidence_.angle_terms(robust_positions_.data() + 3 * base, robust_states_.data() + base, angles.data());
      for (double t : angles) r.plausibility += t;
    }
    std::fill(mean.begin(), mean.end(), 0.0);
    for (int j = 0; j < n; ++j) {
      int count = 0;
      for (int a = 0; a < k; ++a)
        if (robust_states_[static_cast<std::size_t>(a) * n + j]) {
          for (int c = 0; c < 3; ++c) mean[3 * j + c] += robust_positions_[3 * (static_cast<std::size_t>(a) * n + j) + c];
          ++count;
        }
      if (count)
        for (int c = 0; c < 3; ++c) mean[3 * j + c] /= count;
      mean_states[j] = count ? 2 : 0;
    }
    if (!model.frames().empty()) {
      const detail::BodyFrame f = detail::make_body_frame(model.frames().front(), mean.data(), mean_states.data());
      if (f.valid) r.forward = f.forward();
    }
    return r;
  };
  // The pattern or its complement: the one whose skeletons stay clearly more inside the range of
  // motion (by at least one angle's worth); failing that, the one whose body keeps facing the way
  // it faced last frame; at the start, the one that swaps fewer sensors.
  constexpr double kDecisive = 1.0;
  const Reading on_best = read(best), on_other = read(complement);  // in this order (see below)
  unsigned chosen = best;
  if (std::abs(on_best.plausibility - on_other.plausibility) >= kDecisive)
    chosen = on_other.plausibility > on_best.plausibility ? complement : best;
  else if (previous_forward_.squaredNorm() > 0.0)
    chosen = on_other.forward.dot(previous_forward_) > on_best.forward.dot(previous_forward_) ? complement : best;
  else if (__builtin_popcount(complement) < __builtin_popcount(best))
    chosen = complement;
  const Eigen::Vector3d& forward = chosen == best ? on_best.forward : on_other.forward;
  if (forward.squaredNorm() > 0.0) previous_forward_ = forward;
  if (chosen != complement) {  // the last read, complement's, left its swaps in place
    robust_positions_.assign(in.positions, in.positions + 3 * kn);
    robust_states_.assign(in.states, in.states + kn);
    apply(chosen);
  }
  return {robust_positions_.data(), robust_states_.data(), in.confidence, k};
}

void Fuser::Impl::robust_reject_outliers(const SensorSkeletons& in, double* raw) const {
  // With three or more estimates of a joint, one that no other comes within outlier_distance of
  // is an outlier (rotation- and order-invariant; two estimates cannot outvote each other).
  const int k = in.sensors, n = confidence_.model().num_joints();
  if (k < 3) return;
  std::vector<int> users, rejected;
  const double limit2 = options_.outlier_distance * options_.outlier_distance;
  for (int j = 0; j < n; ++j) {
    users.clear();
    for (int s = 0; s < k; ++s)
      if (in.states[static_cast<std::size_t>(s) * n + j] && raw[static_cast<std::size_t>(s) * n + j] > 0.0) users.push_back(s);
    if (users.size() < 3) continue;
    rejected.clear();
    for (int s : users) {
      const double* p = in.positions + 3 * (static_cast<std::size_t>(s) * n + j);
      double nearest = std::numeric_limits<double>::infinity();
      for (int o : users) {
        if (o == s) continue;
        const double* q = in.positions + 3 * (static_cast<std::size_t>(o) * n + j);
        nearest = std::min(nearest, (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]));
      }
      if (nearest > limit2) rejected.push_back(s);
    }
    if (rejected.size() < users.size())
      for (int s : rejected) raw[static_cast<std::size_t>(s) * n + j] = 0.0;
  }
}

void Fuser::Impl::robust_filter(const FusedSkeletonView& out) {
  // One Euro filter per joint (causal): a low-pass whose cut-off rises with the joint's speed.
  const int n = confidence_.model().num_joints();
  const double rate = options_.frame_rate_hz;
  auto alpha = [rate](double cutoff) { return 1.0 / (1.0 + rate / (2.0 * 3.14159265358979323846 * cutoff)); };
  const double a_d = alpha(1.0);
  for (int j = 0; j < n; ++j) {
    double* x = out.positions + 3 * j;
    double* fx = filter_x_.data() + 3 * j;
    double* fdx = filter_dx_.data() + 3 * j;
    if (!out.states[j]) {
      filter_valid_[j] = 0;
      continue;
    }
    if (!filter_valid_[j]) {
      for (int c = 0; c < 3; ++c) fx[c] = x[c], fdx[c] = 0.0;
      filter_valid_[j] = 1;
      continue;
    }
    double speed2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      fdx[c] += a_d * ((x[c] - fx[c]) * rate - fdx[c]);
      speed2 += fdx[c] * fdx[c];
    }
    const double a = alpha(options_.filter_min_cutoff_hz + options_.filter_beta * std::sqrt(speed2));
    for (int c = 0; c < 3; ++c) x[c] = fx[c] += a * (x[c] - fx[c]);
  }
}

void Fuser::Impl::fuse(const SensorSkeletons& input, const FusedSkeletonView& output) {
  validate(input, 1, -1);
  fuse_unchecked(input, output);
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
  const int k = frames.sensors, n = confidence_.model().num_joints();
  const std::size_t in_stride = static_cast<std::size_t>(k) * n;
  // Validated block by block just before fusing, while the block is in cache; a bad frame
  // leaves the fuser as it was before the call (Motion's previous frame).
  const auto saved_positions = previous_positions_;
  const auto saved_states = previous_states_;
  const int saved_sensors = previous_sensors_;
  const auto saved_filter = std::make_tuple(filter_x_, filter_dx_, filter_valid_, previous_forward_);
  constexpr int kBlock = 64;
  try {
    for (int first = 0; first < num_frames; first += kBlock) {
      const int count = num_frames - first < kBlock ? num_frames - first : kBlock;
      SensorSkeletons block = frames;
      block.positions = frames.positions + 3 * in_stride * first;
      block.states = frames.states + in_stride * first;
      if (frames.confidence) block.confidence = frames.confidence + in_stride * first;
      validate(block, count, first);
      // Bone-length and physical terms depend on the frame alone: the block's at once, vectorised
      // across frames, sensor by sensor.
      const bool batch_terms = method_ == FusionMethod::BoneLength || method_ == FusionMethod::Physical;
      if (batch_terms) {
        block_terms_.resize(in_stride * count);
        for (int s = 0; s < k; ++s) {
          const std::size_t at = static_cast<std::size_t>(s) * n;
          if (method_ == FusionMethod::BoneLength)
            confidence_.bone_length_terms(count, in_stride, block.positions + 3 * at, block.states + at, block_terms_.data() + at);
          else
            confidence_.physical_terms(count, in_stride, block.positions + 3 * at, block.states + at, block_terms_.data() + at);
        }
      }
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
        fuse_unchecked(one, o, batch_terms ? block_terms_.data() + in_stride * (f - first) : nullptr);
      }
    }
  } catch (...) {
    previous_positions_ = saved_positions;
    previous_states_ = saved_states;
    previous_sensors_ = saved_sensors;
    std::tie(filter_x_, filter_dx_, filter_valid_, previous_forward_) = saved_filter;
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
