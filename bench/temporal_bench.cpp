// The temporal stage's cost per person and output frame: fusion at instants (each sensor's body
// interpolated to the instant) beside grouping by capture time, in one run. Three sensors at 30 fps,
// one person of 25 joints; the world frame, association and fusion that follow are the same for both
// and not timed. Usage: build/cpp/mvmocap-bench-temporal [FRAMES] (default 200000 per sensor)
// Prints a table: microseconds per output frame, with --latency auto (the default) and 40 ms, and
// grouping, each with the output frames made.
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

  auto at_instants = [&](std::int64_t latency_us, std::size_t& out) {
    Instants instants(0.0, latency_us);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i)
      for (int k = 0; k < 3; ++k) {
        const std::int64_t c = input[k][i].timestamp_us;
        instants.add(k, input[k][i], c, c + 1000);
        ready.clear();
        instants.due(c + 1000, ready);
        out += ready.size();
        for (const Slot& s : ready) sink += s.frames.size();
      }
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::size_t out_auto = 0;
  const double auto_s = at_instants(-1, out_auto);
  const double instants_s = at_instants(40'000, out_instants);
  std::chrono::steady_clock::time_point t0;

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
  auto row = [](const char* name, double seconds, std::size_t out) {
    std::printf("%-28s%12.3f%12zu\n", name, 1e6 * seconds / static_cast<double>(out), out);
  };
  std::printf("3 sensors x %d frames at 30 fps, 1 person x 25 joints\n%-28s%12s%12s\n", frames, "temporal stage",
              "us/frame", "frames out");
  row("instants, --latency auto", auto_s, out_auto);
  row("instants, --latency 40", instants_s, out_instants);
  row("groups (lockstep captures)", groups_s, out_groups);
  if (sink == 0) return 1;  // (keeps the work from being optimised away)
  return 0;
}
