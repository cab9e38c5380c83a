// Native timing of Fuser::fuse_batch, driven by bench/fusion.py (which writes the input).
// Usage: mvmocap-bench-fusion INPUT.bin PROFILE.json METHOD REPEATS
// INPUT.bin: int32 F, K, N; then F*K*N*3 float64 positions; then F*K*N uint8 states.
// Prints one JSON line: {"method": ..., "frames": F, "seconds": [each repeat]}.
#include <mvmocap/mvmocap.hpp>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s INPUT.bin PROFILE.json METHOD REPEATS\n", argv[0]);
    return 2;
  }
  try {
    std::ifstream in(argv[1], std::ios::binary);
    std::int32_t dims[3];
    if (!in.read(reinterpret_cast<char*>(dims), sizeof dims)) throw std::runtime_error("cannot read header");
    const std::size_t f = dims[0], k = dims[1], n = dims[2];
    std::vector<double> positions(f * k * n * 3);
    std::vector<std::uint8_t> states(f * k * n);
    in.read(reinterpret_cast<char*>(positions.data()), static_cast<std::streamsize>(positions.size() * sizeof(double)));
    in.read(reinterpret_cast<char*>(states.data()), static_cast<std::streamsize>(states.size()));
    if (!in) throw std::runtime_error("input file is shorter than its header says");

    const mvmocap::SkeletonModel model = mvmocap::kinect_v2();
    const mvmocap::BodyProfile profile = mvmocap::BodyProfile::load(argv[2], &model);
    mvmocap::Fuser fuser(model, profile, mvmocap::method_from_name(argv[3]));
    std::vector<double> out_positions(f * n * 3), out_weights(f * k * n);
    std::vector<std::uint8_t> out_states(f * n);
    const int repeats = std::stoi(argv[4]);
    std::string seconds;
    for (int r = 0; r < repeats; ++r) {
      fuser.reset();
      const auto t0 = std::chrono::steady_clock::now();
      fuser.fuse_batch({positions.data(), states.data(), nullptr, static_cast<int>(k)}, static_cast<int>(f),
                       {out_positions.data(), out_states.data(), out_weights.data()});
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      seconds += (r ? ", " : "") + std::to_string(s);
    }
    double checksum = 0.0;
    for (std::size_t i = 0; i < out_positions.size(); ++i)
      if (out_positions[i] == out_positions[i]) checksum += out_positions[i];
    std::printf("{\"method\": \"%s\", \"frames\": %zu, \"seconds\": [%s], \"checksum\": %.9f}\n", argv[3], f,
                seconds.c_str(), checksum);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-bench-fusion: %s\n", e.what());
    return 1;
  }
  return 0;
}
