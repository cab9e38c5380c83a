#pragma once
// Private: method "best_view" (Yoshimoto et al.): each joint from the sensor the body faces most
// directly, judged from that sensor's own skeleton; sensors that tie share it equally.
#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

#include "../body_frame.hpp"
#include "view_weights.hpp"

namespace mvmocap::detail {

struct BestViewWeights : StatelessWeights {
  void check(const WeightContext& c, const SensorSkeletons& in) const {
    if (static_cast<int>(c.options.sensor_positions.size()) != in.sensors)
      throw std::invalid_argument("positions: " + std::to_string(in.sensors) + " sensors, but sensor_positions gives " +
                                  std::to_string(c.options.sensor_positions.size()));
  }

  /// 1 for the best-facing sensors that give the joint, 0 for the rest; no state weight or
  /// confidence beyond whether the joint is given (a confidence of 0 does not give it).
  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int, double* raw) {
    const SkeletonModel& model = c.confidence.model();
    const int k = in.sensors, n = model.num_joints();
    // How directly the body faces each sensor, judged from that sensor's own skeleton.
    std::vector<double> score(k, -std::numeric_limits<double>::infinity());
    for (int s = 0; s < k; ++s) {
      const double* p = positions_of(in, s, n);
      const std::uint8_t* st = states_of(in, s, n);
      Eigen::Vector3d forward = Eigen::Vector3d::Zero();
      for (const auto& def : model.frames()) {
        const BodyFrame f = make_body_frame(def, p, st);
        if (f.valid) forward += f.forward();
      }
      if (forward.norm() < 1e-9 || st[model.root()] == 0) continue;
      const Eigen::Vector3d to_sensor =
          c.options.sensor_positions[s] - Eigen::Map<const Eigen::Vector3d>(p + 3 * model.root());
      if (to_sensor.norm() < 1e-9) continue;
      score[s] = forward.normalized().dot(to_sensor.normalized());
    }
    // Each joint from the best-scoring sensor that gives it, so that the result does not depend on
    // the order of the sensors.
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
    return {raw, nullptr};
  }
};

}  // namespace mvmocap::detail
