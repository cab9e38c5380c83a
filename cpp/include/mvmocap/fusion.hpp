#pragma once
// Fusion of K sensors' skeletons, already in the world frame, into one (eq. 2: the
// confidence-weighted mean), with the paper's method, its baselines and its future work.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "mvmocap/confidence.hpp"
#include "mvmocap/profile.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap {

enum class FusionMethod {
  Average,     ///< plain mean of the sensors that track the joint at all
  State,       ///< tracking-state weights only (the paper's "existing method")
  BoneLength,  ///< state x bone length (the paper's proposal)
  Physical,    ///< state x bone length x range of motion
  BestView,    ///< Yoshimoto et al.: each joint from the sensor the body faces most directly (ties share)
  Motion,      ///< Miyatake et al.: state x reliability from the joint's motion since last frame
  /// Beyond the paper: sensors' skeletons tested against each other (mirrored ones swapped back),
  /// joints far from the others' median rejected, physical terms on the rest, a causal One Euro
  /// filter on the result (stateful). Needs a profile and the sensor positions.
  Robust,
};
FusionMethod method_from_name(std::string_view name);  ///< "average", "state", ...; invalid_argument otherwise
const char* method_name(FusionMethod method);
bool method_needs_profile(FusionMethod method);
std::vector<std::string> method_names();

struct FuserOptions {
  ConfidenceOptions confidence;
  /// Motion: scale of the per-frame displacement kernel (Cauchy), metres per frame.
  double motion_scale = 0.05;
  /// BestView: each sensor's position in the world frame (K entries); required by it.
  std::vector<Eigen::Vector3d> sensor_positions;
  /// Robust: with 3 or more estimates of a joint, one that no other comes within this of is
  /// rejected, metres.
  double outlier_distance = 0.15;
  /// Robust: One Euro filter (Casiez et al., CHI 2012): minimum cut-off, speed coefficient, rate.
  double filter_min_cutoff_hz = 1.0;
  double filter_beta = 20.0;  ///< per m/s
  double frame_rate_hz = 30.0;
  /// Bone-consistent output, for any method: each fused frame's joints are moved until every bone
  /// has the profile's length, the less confident joint of a bone the more (docs/method.md,
  /// "Rigid output"). Causal, frame by frame. Needs a profile; bones it leaves unknown stay free.
  bool rigid = false;
  /// Rigid: passes of the confidence-weighted bone-length projection before the exact one.
  int rigid_iterations = 2;
};

/// One frame of K sensors' skeletons (non-owning). positions: K x N x 3 world-frame metres,
/// states: K x N tracking states (0..2), confidence: null or K x N sensor-reported confidences
/// (multiplied into every method's weight).
struct SensorSkeletons {
  const double* positions = nullptr;
  const std::uint8_t* states = nullptr;
  const double* confidence = nullptr;
  int sensors = 0;
};

/// Where fuse() writes: positions N x 3 (NaN where not fused), states N (may be null), weights K x N
/// (normalised: each fused joint's column sums to 1; all 0 where the joint is NotTracked),
/// confidence N: the fused joint's confidence, the mean of the contributing sensors' confidences
/// weighted as in the fusion (sum_k w_kn c_kn; 0 where not fused; docs/method.md).
struct FusedSkeletonView {
  double* positions = nullptr;
  std::uint8_t* states = nullptr;
  double* weights = nullptr;     ///< may be null
  double* confidence = nullptr;  ///< may be null
};

struct FusedSkeleton {
  std::vector<double> positions;  ///< N x 3
  std::vector<std::uint8_t> states;
  std::vector<double> weights;    ///< K x N
  std::vector<double> confidence; ///< N
};

class Fuser {
 public:
  /// Throws std::invalid_argument when the method needs a profile and none is given, when the
  /// profile's model is not `model`, or when an option is out of range.
  Fuser(SkeletonModel model, std::optional<BodyProfile> profile, FusionMethod method,
        FuserOptions options = {});

  /// Fuses one frame. A joint's output state is Tracked if any sensor with non-zero weight
  /// tracks it, Inferred if only inferred estimates contribute, NotTracked when none does.
  /// Throws std::invalid_argument for state values outside 0..2, NaN/inf positions of a joint
  /// that is not NotTracked, or a sensor count that does not match earlier frames (Motion) or
  /// the sensor positions (BestView).
  void fuse(const SensorSkeletons& input, const FusedSkeletonView& output);
  FusedSkeleton fuse(const SensorSkeletons& input);
  /// F consecutive frames: input arrays F x K x N x 3 / F x K x N, outputs F x N x 3 / F x N (or null) /
  /// F x K x N / F x N. When a frame is invalid it throws naming the frame; the fuser's state is then
  /// as before the call and the outputs' contents are unspecified.
  void fuse_batch(const SensorSkeletons& frames, int num_frames, const FusedSkeletonView& output);
  /// Forgets the previous frame (Motion is stateful across frames).
  void reset();

  const SkeletonModel& model() const;
  const std::optional<BodyProfile>& profile() const;
  FusionMethod method() const;
  const FuserOptions& options() const;

  ~Fuser();
  Fuser(const Fuser& other);  ///< a copy with the other's state (Motion's and Robust's last frame)
  Fuser& operator=(const Fuser& other);
  Fuser(Fuser&&) noexcept;
  Fuser& operator=(Fuser&&) noexcept;

 private:
  struct Impl;  // the method's state (fusion.cpp)
  std::unique_ptr<Impl> impl_;
};

}  // namespace mvmocap
