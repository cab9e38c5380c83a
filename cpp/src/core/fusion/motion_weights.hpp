#pragma once
// Private: method "motion" (Miyatake et al.): the state weight x the joint's reliability from how
// far it moved since the previous frame (a Cauchy kernel of scale motion_scale). Stateful.
#include <cmath>
#include <string>
#include <vector>

#include "view_weights.hpp"

namespace mvmocap::detail {

struct MotionWeights : StatelessWeights {
  void check(const WeightContext&, const SensorSkeletons& in) const {
    if (previous_sensors_ >= 0 && previous_sensors_ != in.sensors)
      throw std::invalid_argument("positions: the sensor count changed from " + std::to_string(previous_sensors_) +
                                  " to " + std::to_string(in.sensors) + " (call reset() first)");
  }

  Eq2Weights weigh(const WeightContext& c, const SensorSkeletons& in, int, double* raw) {
    const int k = in.sensors, n = c.joints();
    const double* sw = c.state_weights();
    const bool have_previous = previous_sensors_ == k;
    for (int s = 0; s < k; ++s) {
      const double* p = positions_of(in, s, n);
      const std::uint8_t* st = states_of(in, s, n);
      double* w = raw + static_cast<std::size_t>(s) * n;
      const double* q = have_previous ? previous_positions_.data() + static_cast<std::size_t>(s) * n * 3 : nullptr;
      const std::uint8_t* qs = have_previous ? previous_states_.data() + static_cast<std::size_t>(s) * n : nullptr;
      for (int j = 0; j < n; ++j) {
        double reliability = 1.0;
        if (q && st[j] != 0 && qs[j] != 0) {
          const double dx = p[3 * j] - q[3 * j], dy = p[3 * j + 1] - q[3 * j + 1], dz = p[3 * j + 2] - q[3 * j + 2];
          reliability = kernel_value(Kernel::Cauchy, std::sqrt(dx * dx + dy * dy + dz * dz), c.options.motion_scale);
        }
        w[j] = sw[st[j]] * reliability;
      }
    }
    multiply_confidence(in, n, raw);
    const std::size_t count = static_cast<std::size_t>(k) * n;
    previous_positions_.assign(in.positions, in.positions + 3 * count);
    previous_states_.assign(in.states, in.states + count);
    previous_sensors_ = k;
    return {raw, nullptr};
  }

  void reset() {
    previous_positions_.clear();
    previous_states_.clear();
    previous_sensors_ = -1;
  }

 private:
  std::vector<double> previous_positions_;  // K x N x 3 of the last frame
  std::vector<std::uint8_t> previous_states_;
  int previous_sensors_ = -1;
};

}  // namespace mvmocap::detail
