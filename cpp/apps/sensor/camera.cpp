#include "camera.hpp"

#include <cstdint>
#include <cstring>

namespace mvmocap::sensor {
namespace {

std::string serial_of(const K4a& sdk, k4a::device_t d) {
  char buf[64] = {};
  std::size_t size = sizeof buf;
  if (sdk.device_get_serialnum(d, buf, &size) != k4a::BUFFER_SUCCEEDED) return "";
  return std::string(buf, strnlen(buf, sizeof buf));
}

}  // namespace

k4a::device_t open_device(const K4a& sdk, const Options& o, const std::string& serial, std::string* opened_serial) {
  const std::uint32_t count = sdk.device_get_installed_count();
  if (count == 0) throw Failure(kNoDevice, "no Azure Kinect or Femto device found (is it plugged in and powered?)");
  if (serial.empty()) {
    if (static_cast<std::uint32_t>(o.device) >= count)
      throw Failure(kNoDevice, "--device " + std::to_string(o.device) + ": only " + std::to_string(count) +
                                   " device(s) found (indices from 0)");
    k4a::device_t d = nullptr;
    if (sdk.device_open(static_cast<std::uint32_t>(o.device), &d) != k4a::RESULT_SUCCEEDED)
      throw Failure(kNoDevice, "device " + std::to_string(o.device) + " does not open (used by another program?)");
    *opened_serial = serial_of(sdk, d);
    return d;
  }
  std::string seen;
  for (std::uint32_t i = 0; i < count; ++i) {
    k4a::device_t d = nullptr;
    if (sdk.device_open(i, &d) != k4a::RESULT_SUCCEEDED) continue;
    const std::string s = serial_of(sdk, d);
    if (s == serial) {
      *opened_serial = s;
      return d;
    }
    sdk.device_close(d);
    seen += (seen.empty() ? "" : ", ") + s;
  }
  throw Failure(kNoDevice, "no device with serial " + serial + " (found: " + (seen.empty() ? "none that open" : seen) +
                               ")");
}

void Camera::open_recording(const K4aRecord& r, const std::string& path) {
  record = &r;
  if (r.playback_open(path.c_str(), &playback) != k4a::RESULT_SUCCEEDED) {
    playback = nullptr;
    throw Failure(kPlayback, "--playback: " + path + " does not open as an Azure Kinect recording");
  }
  if (r.playback_get_calibration(playback, &calibration) != k4a::RESULT_SUCCEEDED)
    throw Failure(kPlayback, "--playback: " + path + " has no device calibration");
}

void Camera::start(const Options& o, k4a::device_t d) {
  device = d;
  if (sdk.device_get_calibration(device, o.depth_mode, k4a::COLOR_RESOLUTION_OFF, &calibration) !=
      k4a::RESULT_SUCCEEDED)
    throw Failure(kCameras, "the device's calibration does not read");
  k4a::device_configuration_t config{};
  config.color_format = k4a::IMAGE_FORMAT_COLOR_BGRA32;
  config.color_resolution = k4a::COLOR_RESOLUTION_OFF;
  config.depth_mode = o.depth_mode;
  config.camera_fps = o.fps == 5 ? k4a::FRAMES_PER_SECOND_5
                                 : o.fps == 15 ? k4a::FRAMES_PER_SECOND_15 : k4a::FRAMES_PER_SECOND_30;
  config.wired_sync_mode = k4a::WIRED_SYNC_MODE_STANDALONE;
  if (sdk.device_start_cameras(device, &config) != k4a::RESULT_SUCCEEDED) {
    sdk.device_close(device);
    device = nullptr;
    throw Failure(kCameras, "the depth camera does not start (" + std::to_string(o.fps) + " fps)");
  }
}

void Camera::close() {
  if (device != nullptr) {
    sdk.device_stop_cameras(device);
    sdk.device_close(device);
    device = nullptr;
  }
  if (playback != nullptr) {
    record->playback_close(playback);
    playback = nullptr;
  }
}

}  // namespace mvmocap::sensor
