#include "camera.hpp"

#include <cstdint>
#include <cstdio>
#include <cstring>

namespace mvmocap::sensor {
namespace {

std::string serial_of(const K4a& sdk, k4a::device_t d) {
  char buf[64] = {};
  std::size_t size = sizeof buf;
  if (sdk.device_get_serialnum(d, buf, &size) != k4a::BUFFER_SUCCEEDED) return "";
  return std::string(buf, strnlen(buf, sizeof buf));
}

// Why the device cannot run in the sync mode asked for: a subordinate without a cable in its sync-in
// jack, a master without one in its sync-out (the SDK refuses both); "" if neither. Jacks that do not
// read: a warning, and the SDK decides when the cameras start.
std::string sync_jack_fault(const K4a& sdk, k4a::device_t device, const Options& o) {
  bool in = false, out = false;
  if (sdk.device_get_sync_jack == nullptr || sdk.device_get_sync_jack(device, &in, &out) != k4a::RESULT_SUCCEEDED) {
    std::fprintf(stderr, "mvmocap-sensor: warning: the sync jacks do not read (%s); the SDK checks them itself when "
                         "the cameras start\n",
                 sdk.device_get_sync_jack == nullptr ? "no k4a_device_get_sync_jack" : "k4a_device_get_sync_jack failed");
    std::fflush(stderr);
    return "";
  }
  if (o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE && !in)
    return "--sync subordinate: no cable in the device's sync-in jack (k4a_device_get_sync_jack); connect it to the "
           "sync-out of the master or of the subordinate before it";
  if (o.sync == k4a::WIRED_SYNC_MODE_MASTER && !out)
    return "--sync master: no cable in the device's sync-out jack (k4a_device_get_sync_jack); the SDK does not start "
           "a master without one: connect it to the first subordinate's sync-in";
  return "";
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
  const auto fail = [&](int code, const std::string& what) {
    sdk.device_close(device);
    device = nullptr;
    return Failure(code, what);
  };
  const bool master = o.sync == k4a::WIRED_SYNC_MODE_MASTER;
  const bool subordinate = o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE;
  // The SDK sends the master's sync signal from its colour camera: a master runs it too, at the
  // lightest setting the SDK offers at every frame rate (720p, MJPG: not decoded here).
  const k4a::color_resolution_t colour = master ? k4a::COLOR_RESOLUTION_720P : k4a::COLOR_RESOLUTION_OFF;
  if (sdk.device_get_calibration(device, o.depth_mode, colour, &calibration) != k4a::RESULT_SUCCEEDED)
    throw Failure(kCameras, "the device's calibration does not read");
  if (master || subordinate) {
    const std::string fault = sync_jack_fault(sdk, device, o);
    if (!fault.empty()) throw fail(kCameras, fault);
  }
  k4a::device_configuration_t config{};
  config.color_format = master ? k4a::IMAGE_FORMAT_COLOR_MJPG : k4a::IMAGE_FORMAT_COLOR_BGRA32;
  config.color_resolution = colour;
  config.depth_mode = o.depth_mode;
  config.camera_fps = o.fps == 5 ? k4a::FRAMES_PER_SECOND_5
                                 : o.fps == 15 ? k4a::FRAMES_PER_SECOND_15 : k4a::FRAMES_PER_SECOND_30;
  // With the colour camera on, a capture could come with its colour image alone: the tracker needs
  // the depth image in every capture it is given.
  config.synchronized_images_only = master;
  config.wired_sync_mode = o.sync;
  config.subordinate_delay_off_master_usec = subordinate && o.sync_delay_us > 0 ? static_cast<std::uint32_t>(o.sync_delay_us) : 0;
  if (sdk.device_start_cameras(device, &config) != k4a::RESULT_SUCCEEDED) {
    const std::string fps = std::to_string(o.fps) + " fps";
    if (master)
      throw fail(kCameras, "the cameras do not start (k4a_device_start_cameras refused depth and colour 720p MJPG, " +
                               fps + ", --sync master; a master needs a cable in its sync-out jack)");
    if (subordinate)
      throw fail(kCameras, "the depth camera does not start (k4a_device_start_cameras refused " + fps +
                               ", --sync subordinate, delay " + std::to_string(config.subordinate_delay_off_master_usec) +
                               " us; a subordinate needs a cable in its sync-in jack)");
    throw fail(kCameras, "the depth camera does not start (" + fps + ")");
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
