// The temporal stage's cost per person and output frame: fusion at instants (each sensor's body
// interpolated to the instant) beside grouping by capture time, in one run. Three sensors at 30 fps,
// one person of 25 joints; the world frame, association and fusion that follow are the same for both
// and not timed. Usage: mvmocap-bench-temporal [FRAMES] (default 200000)
// Prints one JSON line: {"instants_us": ..., "groups_us": ..., "frames": ...} (microseconds per output frame).
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "server/grouping.hpp"
#include "server/instants.hpp"

using namespace mvmocap;
using namespace mvmocap::detail;

namespace {
Frame person(int sensor, std::uint32_t seq, std::int64_t t) {
  Frame f;
  f.sensor_id = static_cast<std::uint16_t>(sensor);
  f.sequence = seq;
  f.timestamp_us = t;
  f.joints = 25;
  f.body_ids = {7};
  f.positions.resize(75);
  for (int j = 0; j < 75; ++j) f.positions[j] = 0.01 * j + 1e-6 * static_cast<double>(t);
  f.states.assign(25, 2);
  return f;
}
}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::stoi(argv[1]) : 200000;
  constexpr std::int64_t kPeriod = 33333;
  std::vector<Frame> input[3];
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < frames; ++i) input[k].push_back(person(k, i, 1'000'000 + i * kPeriod + k * 11000));
  std::size_t out_instants = 0, out_groups = 0, sink = 0;
  std::vector<Slot> ready;

  Instants instants(0.0, 40'000);
  auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t c = input[k][i].timestamp_us;
      instants.add(k, input[k][i], c, c + 1000);
      ready.clear();
      instants.due(c + 1000, ready);
      out_instants += ready.size();
      for (const Slot& s : ready) sink += s.frames.size();
    }
  const double instants_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  ServerOptions o;  // lockstep captures for grouping (its best case: complete groups)
  SensorTable sensors;
  for (int k = 0; k < 3; ++k) sensors[k].stats.live = true;
  Grouper grouper(o, sensors);
  grouper.arrived(0);
  t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t c = 1'000'000 + i * kPeriod + k * 300;
      ready.clear();
      grouper.place(k, input[k][i], c, c + 1'000'000, ready);
      out_groups += ready.size();
      for (const Slot& s : ready) sink += s.frames.size();
    }
  const double groups_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("{\"frames\": %d, \"instants_frames\": %zu, \"instants_us\": %.3f, \"groups_frames\": %zu, "
              "\"groups_us\": %.3f, \"sink\": %zu}\n",
              frames, out_instants, 1e6 * instants_s / static_cast<double>(out_instants), out_groups,
              1e6 * groups_s / static_cast<double>(out_groups), sink);
  return 0;
}
