#pragma once
// The depth cloud of --capture-cloud: the per-pixel median of several 16-bit depth frames (mm),
// turned into points by the device's own 2-D to 3-D conversion, written as a binary PCD file.
#include "options.hpp"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace mvmocap::sensor {

class DepthStack {
 public:
  /// One DEPTH16 frame (mm, 0: no depth); every frame must have the first one's size.
  void add(const std::uint8_t* buffer, int width, int height, int stride_bytes);
  std::size_t frames() const { return frames_; }
  /// The median of each pixel's non-zero depths where most frames have one, as points
  /// (x, y, z flattened) by `to_3d(u, v, depth_mm, out)` (false: no point there).
  std::vector<float> points(const std::function<bool(float, float, float, float*)>& to_3d) const;

 private:
  int width_ = 0, height_ = 0;
  std::size_t frames_ = 0;
  std::vector<std::uint16_t> depth_;  // frame after frame
};

/// Writes the points (x, y, z flattened, metres) as a binary PCD file, through a temporary file
/// so that an existing one is only replaced by a whole new one. False and `error` on failure.
bool write_pcd(const std::string& path, const std::vector<float>& xyz, std::string* error);

/// --capture-cloud: --frames depth frames (default 30) of the device or recording, their cloud
/// written; kOk, or a Failure (kCloud when there is no depth or the file cannot be written).
int capture_cloud(const Options& o);

}  // namespace mvmocap::sensor
