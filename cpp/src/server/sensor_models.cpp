#include "server/sensor_models.hpp"

#include <algorithm>
#include <stdexcept>

namespace mvmocap::detail {

SensorModels::SensorModels(const SkeletonModel& output, const std::optional<Rig>& rig)
    : output_{output.name(), output.num_joints(), {}} {
  if (!rig) return;
  for (const auto& [id, name] : rig->models) {
    SkeletonModel model = output;
    try {
      model = SkeletonModel::named(name);
    } catch (const std::exception& e) {
      throw std::invalid_argument("rig: sensor " + std::to_string(id) + "'s model: " + e.what());
    }
    SensorModel& s = sensors_[id];
    s.name = model.name();
    s.joints = model.num_joints();
    if (model.name() == output.name() && model.joint_names() == output.joint_names()) continue;
    s.to_output = joint_mapping(model, output);
    if (std::all_of(s.to_output.begin(), s.to_output.end(), [](int j) { return j < 0; }))
      throw std::invalid_argument("rig: sensor " + std::to_string(id) + "'s model '" + model.name() +
                                  "' has no joint of the server's model '" + output.name() + "'");
  }
}

const SensorModel& SensorModels::of(int sensor_id) const {
  const auto it = sensors_.find(sensor_id);
  return it == sensors_.end() ? output_ : it->second;
}

void SensorModels::to_output(const SensorModel& model, Frame& frame) {
  if (model.to_output.empty()) return;
  const int bodies = frame.bodies(), from = frame.joints, to = static_cast<int>(model.to_output.size());
  const bool confidence = !frame.confidence.empty();
  scratch_.positions.assign(static_cast<std::size_t>(bodies) * to * 3, 0.0);
  scratch_.states.assign(static_cast<std::size_t>(bodies) * to, 0);
  scratch_.confidence.assign(confidence ? static_cast<std::size_t>(bodies) * to : 0, 0.0);
  for (int b = 0; b < bodies; ++b)
    for (int n = 0; n < to; ++n) {
      const int m = model.to_output[static_cast<std::size_t>(n)];
      if (m < 0) continue;  // NotTracked: the sensor's model has no such joint
      const std::size_t dst = static_cast<std::size_t>(b) * to + n, src = static_cast<std::size_t>(b) * from + m;
      std::copy_n(&frame.positions[src * 3], 3, &scratch_.positions[dst * 3]);
      scratch_.states[dst] = frame.states[src];
      if (confidence) scratch_.confidence[dst] = frame.confidence[src];
    }
  frame.joints = to;
  frame.positions.swap(scratch_.positions);
  frame.states.swap(scratch_.states);
  frame.confidence.swap(scratch_.confidence);
}

}  // namespace mvmocap::detail
