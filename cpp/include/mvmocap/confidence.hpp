#pragma once
// Per-sensor, per-joint confidence terms (paper section 3.3, as docs/method.md reads it):
// tracking state x bone length (propagated down the chain) x range of motion (likewise).
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "mvmocap/profile.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap {

/// A decreasing function g(x) of a non-negative error x with scale s, g(0) = 1.
enum class Kernel {
  Inverse,   ///< 1 / (1 + x/s)
  Cauchy,    ///< 1 / (1 + (x/s)^2)
  Gaussian,  ///< exp(-(x/s)^2)
};
Kernel kernel_from_name(std::string_view name);  ///< "inverse", "cauchy", "gaussian"
const char* kernel_name(Kernel kernel);

struct ConfidenceOptions {
  /// Weight of NotTracked, Inferred, Tracked (the paper's 0, 0.3, 0.7).
  std::array<double, kNumTrackingStates> state_weights{0.0, 0.3, 0.7};
  Kernel bone_kernel = Kernel::Cauchy;
  double bone_scale = 0.03;  ///< metres
  Kernel rom_kernel = Kernel::Cauchy;
  double rom_scale_below_deg = 10.0;  ///< scale past the lower bound of a range, degrees
  double rom_scale_above_deg = 10.0;  ///< scale past the upper bound, degrees
  /// Throws std::invalid_argument naming the bad option (negative weights, non-positive scales).
  void validate() const;
};

/// Joint angles of one skeleton (positions N x 3, states N), in degrees, one per model angle;
/// NaN where a joint it needs is NotTracked or the angle is undefined (degenerate geometry).
void joint_angles(const SkeletonModel& model, const double* positions, const std::uint8_t* states,
                  double* angles_deg);

/// g(error) for a kernel and scale.
double kernel_value(Kernel kernel, double error, double scale);


/// Computes the three terms for one skeleton (positions N x 3, states N). Terms are in [0, 1]; without a profile the bone-length term is 1 and the ranges of
/// motion are the model's defaults.
class ConfidenceModel {
 public:
  /// Throws std::invalid_argument for bad options or a profile of another model.
  ConfidenceModel(SkeletonModel model, std::optional<BodyProfile> profile, const ConfidenceOptions& options);

  void state_term(const std::uint8_t* states, double* out) const;
  /// g(|l_pre - l|) of each joint's own bone times its parent's term; 1 at the root, and a bone
  /// whose length is unmeasured or with a NotTracked end contributes 1.
  void bone_length_term(const double* positions, const std::uint8_t* states, double* out) const;
  /// Product of the joint's own angles' terms and its parent's term; 1 inside every range.
  void range_of_motion_term(const double* positions, const std::uint8_t* states, double* out) const;
  /// Each model angle's own range-of-motion term, in model().angles() order, not propagated: 1
  /// inside its range, where it is undefined and where its range is the full circle.
  void angle_terms(const double* positions, const std::uint8_t* states, double* out) const;
  /// bone_length_term x range_of_motion_term, in one pass.
  void physical_term(const double* positions, const std::uint8_t* states, double* out) const;
  /// The same terms for `count` skeletons at once, vectorised across them: skeleton i's joints
  /// begin at joint i * stride of positions (x 3 doubles), states and out. (In F x K x N arrays,
  /// one sensor's skeletons in consecutive frames are K x N joints apart.) Equal to the
  /// one-skeleton calls.
  void bone_length_terms(int count, std::size_t stride, const double* positions, const std::uint8_t* states,
                         double* out) const;
  void physical_terms(int count, std::size_t stride, const double* positions, const std::uint8_t* states,
                      double* out) const;

  const SkeletonModel& model() const;
  const std::optional<BodyProfile>& profile() const;
  const ConfidenceOptions& options() const;

 private:
  struct Impl;  // the model, profile and options flattened for the hot loops (confidence.cpp)
  std::shared_ptr<const Impl> impl_;  // immutable: copies share it
};

}  // namespace mvmocap
