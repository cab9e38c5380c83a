#pragma once
// Rigs that mix sensor models: each sensor's skeleton model (the rig's "model", else the server's)
// and how its frames map into the server's model by joint names (joint_mapping). A joint of the
// server's model that a sensor's model lacks is NotTracked in that sensor's frames, so it is fused
// from the sensors that have it alone.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "mvmocap/protocol.hpp"
#include "mvmocap/rig.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap::detail {

struct SensorModel {
  std::string name;
  int joints = 0;
  std::vector<int> to_output;  ///< per output joint, the sensor's joint or -1; empty: the output model itself
};

class SensorModels {
 public:
  /// std::invalid_argument naming the sensor when a rig model does not load or shares no joint
  /// with the output model.
  SensorModels(const SkeletonModel& output, const std::optional<Rig>& rig);
  const SensorModel& of(int sensor_id) const;
  /// The frame, in its sensor's model, rewritten in the output model's joints.
  void to_output(const SensorModel& model, Frame& frame);

 private:
  SensorModel output_;
  std::map<int, SensorModel> sensors_;
  Frame scratch_;
};

}  // namespace mvmocap::detail
