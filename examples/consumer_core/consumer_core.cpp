// Fuses two sensors' views of one standing skeleton with the 'state' method and prints it.
#include <mvmocap/fusion.hpp>

#include <cstdio>
#include <vector>

int main() {
  const mvmocap::SkeletonModel model = mvmocap::kinect_v2();
  const int n = model.num_joints();
  std::vector<double> positions(2 * n * 3);
  std::vector<std::uint8_t> states(2 * n, static_cast<std::uint8_t>(mvmocap::TrackingState::Tracked));
  for (int j = 0; j < n; ++j) {
    for (int c = 0; c < 3; ++c) {
      positions[3 * j + c] = 0.1 * j + c;           // sensor 0
      positions[3 * (n + j) + c] = 0.1 * j + c + 0.02;  // sensor 1, 2 cm off
    }
  }
  states[n + 3] = static_cast<std::uint8_t>(mvmocap::TrackingState::Inferred);  // sensor 1 infers the head

  mvmocap::Fuser fuser(model, std::nullopt, mvmocap::FusionMethod::State);
  const mvmocap::FusedSkeleton fused = fuser.fuse({positions.data(), states.data(), nullptr, 2});
  int tracked = 0;
  for (int j = 0; j < n; ++j) tracked += fused.states[j] == 2;
  std::printf("fused %d joints (%d tracked); head x = %.4f (sensor 0 weight %.3f)\n", n, tracked,
              fused.positions[3 * 3], fused.weights[3]);
  return tracked == n ? 0 : 1;
}
