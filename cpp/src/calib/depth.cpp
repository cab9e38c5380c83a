// Depth images to point clouds (no OpenNI2 here): intrinsics, the median of several frames, back-projection.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "mvmocap/capture.hpp"

namespace mvmocap {
namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

Intrinsics Intrinsics::from_fov(int width, int height, double hfov_deg, double vfov_deg) {
  if (width < 1 || height < 1 || !(hfov_deg > 0.0 && hfov_deg < 180.0) || !(vfov_deg > 0.0 && vfov_deg < 180.0))
    throw std::invalid_argument("intrinsics: need a positive image size and fields of view in (0, 180) degrees");
  Intrinsics k;
  k.fx = width / (2.0 * std::tan(hfov_deg * kPi / 360.0));
  k.fy = height / (2.0 * std::tan(vfov_deg * kPi / 360.0));
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  return k;
}

DepthFrame median_depth(const std::vector<DepthFrame>& frames) {
  if (frames.empty()) throw std::invalid_argument("frames: none to combine");
  DepthFrame out = frames.front();
  for (const auto& f : frames)
    if (f.width != out.width || f.height != out.height) throw std::invalid_argument("frames: sizes differ");
  std::vector<std::uint16_t> values;
  values.reserve(frames.size());
  for (std::size_t i = 0; i < out.depth_mm.size(); ++i) {
    values.clear();
    for (const auto& f : frames)
      if (f.depth_mm[i]) values.push_back(f.depth_mm[i]);
    if (values.empty()) {
      out.depth_mm[i] = 0;
      continue;
    }
    auto mid = values.begin() + values.size() / 2;
    std::nth_element(values.begin(), mid, values.end());
    out.depth_mm[i] = *mid;
  }
  return out;
}

Points3 depth_to_points(const std::uint16_t* depth, int width, int height, const Intrinsics& k, double min_m,
                        double max_m, CameraConvention convention) {
  if (!k.valid())
    throw std::invalid_argument("intrinsics: none (fx, fy must be > 0): the device reports no field of view; "
                                "give them (fx, fy, cx, cy)");
  if (width < 1 || height < 1) throw std::invalid_argument("depth: empty image");
  const double sx = convention == CameraConvention::Kinect ? -1.0 : 1.0, sy = sx;
  Points3 p(static_cast<Eigen::Index>(width) * height, 3);
  Eigen::Index n = 0;
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const double z = depth[static_cast<std::size_t>(v) * width + u] * 0.001;
      if (z <= 0.0 || z < min_m || z > max_m) continue;
      p.row(n++) << sx * (u - k.cx) * z / k.fx, sy * (v - k.cy) * z / k.fy, z;
    }
  p.conservativeResize(n, 3);
  return p;
}

}  // namespace mvmocap
