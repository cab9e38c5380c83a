#pragma once
// Skeleton models: joint sets with their parent tree, body frames and the joint angles used by the
// range-of-motion term. Models are data (JSON); Kinect v2 and Azure Kinect are built in.
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace mvmocap {

/// Per-joint tracking state, with the Kinect v2 SDK's values.
enum class TrackingState : std::uint8_t { NotTracked = 0, Inferred = 1, Tracked = 2 };
constexpr int kNumTrackingStates = 3;

/// A body-fixed frame built from joints: `up` from up[0] to up[1]; `right` from right[0] to
/// right[1], made orthogonal to up; forward = up x right (the way the body faces, right-handed).
struct BodyFrameDef {
  std::string name;
  int up_from = -1, up_to = -1;
  int right_from = -1, right_to = -1;
};

enum class AngleKind {
  Hinge,        ///< unsigned angle between segments a->b and b->c (0 = straight), in [0, 180] deg
  SignedHinge,  ///< the same, signed by the bend's direction about a body-frame axis
  Elevation,    ///< segment a->b in a body-frame plane: atan2(sign * d.axis, -d.up) (0 = hanging down)
  Inclination,  ///< segment a->b out of the plane normal to a body-frame axis: asin(sign * d.axis / |d|)
};
enum class FrameAxis { Up, Right, Forward };

/// One joint angle of a model. Its range-of-motion term applies to `joint` and, down the chain,
/// to every descendant of `joint`.
struct JointAngleDef {
  std::string name;
  int joint = -1;
  AngleKind kind = AngleKind::Hinge;
  int a = -1, b = -1, c = -1;  ///< joints: hinge a->b->c; elevation and inclination use a->b
  int frame = -1;              ///< index into SkeletonModel::frames(), -1 for Hinge
  FrameAxis axis = FrameAxis::Right;
  double sign = 1.0;
  double default_min_deg = -180.0, default_max_deg = 180.0;  ///< published normal range
};

class SkeletonModel {
 public:
  /// Parses a model from its JSON text (format "mvmocap-skeleton", see docs/method.md).
  static SkeletonModel from_json(const std::string& text);
  /// Reads a model file. Throws IoError when it cannot be read or parsed.
  static SkeletonModel load(const std::string& path);
  /// A built-in model by name (builtin_names(): the files of cpp/models/); std::invalid_argument otherwise.
  static SkeletonModel builtin(std::string_view name);
  static std::vector<std::string> builtin_names();
  /// A built-in model by name, else a model file by its path (IoError naming it).
  static SkeletonModel named(const std::string& name_or_path);

  std::string to_json() const;

  const std::string& name() const { return name_; }
  int num_joints() const { return static_cast<int>(joint_names_.size()); }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  /// parents()[n] is the parent of joint n, -1 for the root.
  const std::vector<int>& parents() const { return parents_; }
  int root() const { return root_; }
  /// Joints ordered so that every parent comes before its children.
  const std::vector<int>& topological_order() const { return order_; }
  /// (parent, child) for every non-root joint, in joint order.
  std::vector<std::pair<int, int>> bones() const;
  /// Each joint's left/right counterpart by name ("HipLeft" <-> "HipRight", "SHOULDER_LEFT" <->
  /// "SHOULDER_RIGHT"); a joint on the midline is its own.
  std::vector<int> mirror_joints() const;
  const std::vector<BodyFrameDef>& frames() const { return frames_; }
  const std::vector<JointAngleDef>& angles() const { return angles_; }

  /// Index of a joint by name. Case, '_' and '-' are ignored ("HIP_RIGHT" finds "HipRight").
  /// Throws std::invalid_argument for an unknown name.
  int index(std::string_view joint_name) const;
  /// Index of an angle by name; std::invalid_argument when unknown.
  int angle_index(std::string_view angle_name) const;

 private:
  std::string name_;
  std::string description_;
  std::vector<std::string> joint_names_;
  std::vector<int> parents_;
  int root_ = -1;
  std::vector<int> order_;
  std::vector<BodyFrameDef> frames_;
  std::vector<JointAngleDef> angles_;
};

/// For each joint of `to`, the joint of `from` at the same place of the body, or -1 where `from` has
/// none: by name (case, '_' and '-' ignored: "HIP_LEFT" is "HipLeft"), and Kinect v2's SpineBase,
/// SpineMid and SpineShoulder as Azure Kinect's PELVIS, SPINE_NAVEL and SPINE_CHEST. Kinect v2's
/// 25 joints all have an Azure Kinect joint; NOSE, the eyes, ears and clavicles only Azure Kinect has.
std::vector<int> joint_mapping(const SkeletonModel& from, const SkeletonModel& to);

/// The Kinect v2 joint set: 25 joints in JointType order, rooted at SpineBase.
SkeletonModel kinect_v2();
/// The Azure Kinect joint set: 32 joints in k4abt order, rooted at PELVIS.
SkeletonModel azure_kinect();

}  // namespace mvmocap
