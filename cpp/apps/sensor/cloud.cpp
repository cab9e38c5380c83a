#include "cloud.hpp"

#include "camera.hpp"
#include "sdk.hpp"
#include "stop.hpp"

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

int capture_cloud(const Options& o) {
  K4a k4a_sdk;
  load(k4a_sdk, o.sdk_dir);
  K4aRecord record;
  Camera cam(k4a_sdk);
  if (!o.playback.empty()) {
    load(record, o.sdk_dir);
    cam.open_recording(record, o.playback);
  } else {
    std::string opened;
    cam.start(o, open_device(k4a_sdk, o, o.serial, &opened));
  }
  const long want = o.frames > 0 ? o.frames : 30;
  DepthStack stack;
  int timeouts = 0;
  while (static_cast<long>(stack.frames()) < want && !g_stop.load()) {
    k4a::capture_t capture = nullptr;
    if (cam.playback != nullptr) {
      const k4a::stream_result_t r = record.playback_get_next_capture(cam.playback, &capture);
      if (r == k4a::STREAM_EOF) break;
      if (r != k4a::STREAM_SUCCEEDED) throw Failure(kPlayback, "--playback: " + o.playback + " does not read");
    } else {
      const k4a::wait_result_t r = k4a_sdk.device_get_capture(cam.device, &capture, 1000);
      if (r == k4a::WAIT_TIMEOUT && ++timeouts < 10) continue;
      if (r != k4a::WAIT_SUCCEEDED)
        throw Failure(kCloud, "only " + std::to_string(stack.frames()) + " of " + std::to_string(want) +
                                  " depth frames came from the device (" +
                                  (r == k4a::WAIT_TIMEOUT ? "10 s without one)" : "it failed)"));
    }
    k4a::image_t depth = k4a_sdk.capture_get_depth_image(capture);
    if (depth != nullptr) {
      if (k4a_sdk.image_get_format(depth) == k4a::IMAGE_FORMAT_DEPTH16)
        stack.add(k4a_sdk.image_get_buffer(depth), k4a_sdk.image_get_width_pixels(depth),
                  k4a_sdk.image_get_height_pixels(depth), k4a_sdk.image_get_stride_bytes(depth));
      k4a_sdk.image_release(depth);
    }
    k4a_sdk.capture_release(capture);
  }
  if (stack.frames() == 0) throw Failure(kCloud, "no depth frames to make the cloud of");
  const std::vector<float> points = stack.points([&](float u, float v, float mm, float out[3]) {
    const k4a::float2_t p{u, v};
    k4a::float3_t q{};
    int valid = 0;
    if (k4a_sdk.calibration_2d_to_3d(&cam.calibration, &p, mm, k4a::CALIBRATION_TYPE_DEPTH, k4a::CALIBRATION_TYPE_DEPTH,
                                     &q, &valid) != k4a::RESULT_SUCCEEDED || !valid)
      return false;
    out[0] = q.x / 1000.0f, out[1] = q.y / 1000.0f, out[2] = q.z / 1000.0f;
    return true;
  });
  cam.close();
  if (points.empty()) throw Failure(kCloud, "no pixel has depth in most of the frames: nothing to write");
  std::string error;
  if (!write_pcd(o.cloud, points, &error)) throw Failure(kCloud, "--capture-cloud: " + error);
  std::fprintf(stderr,
               "mvmocap-sensor: wrote %zu points to %s (per-pixel median of %zu depth frames; metres, depth camera "
               "space)\n",
               points.size() / 3, o.cloud.c_str(), stack.frames());
  return kOk;
}

}  // namespace mvmocap::sensor
