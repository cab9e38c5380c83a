#include "cloud.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace mvmocap::sensor {

void DepthStack::add(const std::uint8_t* buffer, int width, int height, int stride_bytes) {
  if (frames_ == 0) {
    width_ = width;
    height_ = height;
  } else if (width != width_ || height != height_) {
    throw std::runtime_error("the depth frames change size");
  }
  const std::size_t at = depth_.size();
  depth_.resize(at + static_cast<std::size_t>(width) * height);
  for (int v = 0; v < height; ++v)
    std::memcpy(&depth_[at + static_cast<std::size_t>(v) * width], buffer + static_cast<std::size_t>(v) * stride_bytes,
                static_cast<std::size_t>(width) * sizeof(std::uint16_t));
  ++frames_;
}

std::vector<float> DepthStack::points(const std::function<bool(float, float, float, float*)>& to_3d) const {
  std::vector<float> out;
  std::vector<std::uint16_t> samples;
  const std::size_t pixels = static_cast<std::size_t>(width_) * height_;
  for (std::size_t i = 0; i < pixels; ++i) {
    samples.clear();
    for (std::size_t f = 0; f < frames_; ++f)
      if (const std::uint16_t d = depth_[f * pixels + i]; d != 0) samples.push_back(d);
    if (samples.size() * 2 <= frames_) continue;  // depth in at most half the frames: an edge or noise
    const std::size_t mid = samples.size() / 2;
    std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(mid), samples.end());
    float median = samples[mid];
    if (samples.size() % 2 == 0) {
      const std::uint16_t below = *std::max_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(mid));
      median = 0.5f * (median + below);
    }
    float p[3];
    if (to_3d(static_cast<float>(i % width_), static_cast<float>(i / width_), median, p)) out.insert(out.end(), p, p + 3);
  }
  return out;
}

bool write_pcd(const std::string& path, const std::vector<float>& xyz, std::string* error) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    *error = path + " cannot be written (" + std::strerror(errno) + ")";
    return false;
  }
  const std::size_t n = xyz.size() / 3;
  std::fprintf(f,
               "# .PCD v0.7 - mvmocap-sensor --capture-cloud (metres, depth camera space)\nVERSION 0.7\n"
               "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH %zu\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
               "POINTS %zu\nDATA binary\n",
               n, n);
  const bool wrote = std::fwrite(xyz.data(), sizeof(float), xyz.size(), f) == xyz.size();
  if (std::fclose(f) != 0 || !wrote || std::rename(tmp.c_str(), path.c_str()) != 0) {
    *error = path + " cannot be written (" + std::strerror(errno) + ")";
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace mvmocap::sensor
