#pragma once
// The body profile: a person's pre-measured bone lengths and their joints' range of motion.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mvmocap/skeleton.hpp"

namespace mvmocap {

struct MeasureOptions {
  int min_frames = 10;         ///< frames in which both joints of a bone are Tracked, per bone
  bool allow_partial = false;  ///< leave bones with too few frames unmeasured (NaN) instead of failing
  /// from_views: a sensor's frame counts as still when its Tracked joints moved less than this
  /// (median) since its previous frame, at frame_rate_hz.
  double still_speed_m_s = 0.3;
  double frame_rate_hz = 30.0;
};

class BodyProfile {
 public:
  /// Bone lengths unknown (NaN), ranges of motion at the model's published defaults.
  explicit BodyProfile(SkeletonModel model);
  /// With the given bone lengths (N values in metres, the root's ignored; NaN = unknown).
  BodyProfile(SkeletonModel model, const std::vector<double>& bone_lengths);

  /// Measures bone lengths from F frames of one person in front of one sensor.
  /// positions: F x N x 3 (metres), states: F x N. A bone's length is the median over the frames
  /// in which both its joints are Tracked; its spread is 1.4826 x the median absolute deviation.
  /// Throws std::invalid_argument naming the bones that have fewer than min_frames such frames.
  static BodyProfile measure(const SkeletonModel& model, const double* positions,
                             const std::uint8_t* states, int num_frames, const MeasureOptions& options = {});
  /// Measures bone lengths from F frames of K sensors' views of one person, each in its own frame
  /// (bone lengths need no calibration): positions F x K x N x 3, states F x K x N. Every sensor's
  /// frames are pooled. A bone is measured over the frames in which the person stands still (detected
  /// per sensor: see MeasureOptions::still_speed_m_s), or over every frame where those are too few;
  /// one that is still short of min_frames takes its left/right counterpart's length (bone_frames
  /// 0). Then as measure(): std::invalid_argument naming what is left unless allow_partial.
  static BodyProfile from_views(const SkeletonModel& model, const double* positions, const std::uint8_t* states,
                                int num_frames, int num_sensors, const MeasureOptions& options = {});

  /// JSON text (format "mvmocap-body-profile"); save() writes it atomically (temp file + rename).
  std::string to_json() const;
  void save(const std::string& path) const;
  /// Reads a profile; the model is the one named in the file (a built-in) unless one is given.
  static BodyProfile from_json(const std::string& text, const SkeletonModel* model = nullptr);
  static BodyProfile load(const std::string& path, const SkeletonModel* model = nullptr);

  const SkeletonModel& model() const { return *model_; }
  /// Length of the bone from joint n's parent to joint n, metres; NaN at the root or unmeasured.
  const std::vector<double>& bone_lengths() const { return bone_lengths_; }
  const std::vector<double>& bone_spread() const { return bone_spread_; }
  /// Frames each bone was measured from (0 where not measured).
  const std::vector<int>& bone_frames() const { return bone_frames_; }
  void set_bone_length(int joint, double length_m);

  /// Range of motion of each of the model's angles, degrees.
  const std::vector<double>& angle_min_deg() const { return angle_min_deg_; }
  const std::vector<double>& angle_max_deg() const { return angle_max_deg_; }
  void set_angle_range(int angle, double min_deg, double max_deg);

 private:
  std::shared_ptr<const SkeletonModel> model_;
  std::vector<double> bone_lengths_, bone_spread_;
  std::vector<int> bone_frames_;
  std::vector<double> angle_min_deg_, angle_max_deg_;
};

}  // namespace mvmocap
