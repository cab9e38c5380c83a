#pragma once
// The Azure Kinect SDKs, loaded at run time by soname (libk4a.so.1.4 / k4a.dll, libk4arecord.so.1.4 /
// k4arecord.dll, libk4abt.so.1.1 / k4abt.dll) through the dynamic loader's normal search
// (LD_LIBRARY_PATH, PATH), an --sdk-dir folder first. A failure is a Failure with its exit code.
#include "k4a_api.hpp"

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace mvmocap::sensor {

/// The exit codes of mvmocap-sensor (docs/sensor.md, --help).
enum Exit : int {
  kOk = 0,
  kRuntime = 1,          // no datagram could be sent, or the report cannot be written
  kUsage = 2,            // a bad option
  kNoLibrary = 3,        // an SDK library is not found
  kNoSymbol = 4,         // a library lacks a function this program needs
  kUnsupportedSdk = 5,   // Body Tracking 1.0.x
  kNoDevice = 6,         // no device, the device asked for is not there, or it does not open
  kCameras = 7,          // the device's calibration or its cameras do not start
  kTracker = 8,          // the body tracker does not start, or fails while running
  kNetwork = 9,          // the destination does not resolve, or no socket
  kPlayback = 10,        // the recording does not open or read
  kCloud = 11,           // no depth for the cloud, or the cloud file cannot be written
};

struct Failure : std::runtime_error {
  Failure(int code, const std::string& what) : std::runtime_error(what), code(code) {}
  int code;
};

/// A shared library found by name. It stays loaded until the process ends: the SDKs' threads and
/// their runtimes' (ONNX, CUDA) are not made to be unloaded before that.
class Library {
 public:
  Library() = default;
  Library(const Library&) = delete;
  Library& operator=(const Library&) = delete;
  /// `name` in `dir` (if not empty), else by the loader's search. False (and `error()`) if absent.
  bool open(const std::string& name, const std::string& dir);
  void* symbol(const char* name) const;  // nullptr if absent
  const std::string& path() const { return path_; }
  const std::string& error() const { return error_; }
  explicit operator bool() const { return handle_ != nullptr; }

 private:
  void* handle_ = nullptr;
  std::string path_, error_;
};

/// libk4a 1.4's functions that this program calls.
struct K4a {
  Library lib;
  std::uint32_t (*device_get_installed_count)();
  k4a::result_t (*device_open)(std::uint32_t, k4a::device_t*);
  void (*device_close)(k4a::device_t);
  k4a::buffer_result_t (*device_get_serialnum)(k4a::device_t, char*, std::size_t*);
  k4a::result_t (*device_get_calibration)(k4a::device_t, k4a::depth_mode_t, k4a::color_resolution_t,
                                          k4a::calibration_t*);
  k4a::result_t (*device_start_cameras)(k4a::device_t, const k4a::device_configuration_t*);
  void (*device_stop_cameras)(k4a::device_t);
  // Only for --sync master/subordinate (nullptr if the library lacks it; a standalone device runs
  // without it).
  k4a::result_t (*device_get_sync_jack)(k4a::device_t, bool*, bool*) = nullptr;
  k4a::wait_result_t (*device_get_capture)(k4a::device_t, k4a::capture_t*, std::int32_t);
  k4a::image_t (*capture_get_depth_image)(k4a::capture_t);
  void (*capture_release)(k4a::capture_t);
  std::uint8_t* (*image_get_buffer)(k4a::image_t);
  int (*image_get_width_pixels)(k4a::image_t);
  int (*image_get_height_pixels)(k4a::image_t);
  int (*image_get_stride_bytes)(k4a::image_t);
  k4a::image_format_t (*image_get_format)(k4a::image_t);
  std::uint64_t (*image_get_device_timestamp_usec)(k4a::image_t);
  std::uint64_t (*image_get_system_timestamp_nsec)(k4a::image_t);
  void (*image_release)(k4a::image_t);
  k4a::result_t (*calibration_2d_to_3d)(const k4a::calibration_t*, const k4a::float2_t*, float,
                                        k4a::calibration_type_t, k4a::calibration_type_t, k4a::float3_t*, int*);
};

/// libk4arecord 1.4's playback functions.
struct K4aRecord {
  Library lib;
  k4a::result_t (*playback_open)(const char*, k4a::playback_t*);
  k4a::result_t (*playback_get_calibration)(k4a::playback_t, k4a::calibration_t*);
  k4a::stream_result_t (*playback_get_next_capture)(k4a::playback_t, k4a::capture_t*);
  void (*playback_close)(k4a::playback_t);
};

/// libk4abt 1.1's functions.
struct K4abt {
  Library lib;
  k4a::result_t (*tracker_create)(const k4a::calibration_t*, k4a::tracker_configuration_t, k4a::tracker_t*);
  void (*tracker_destroy)(k4a::tracker_t);
  void (*tracker_shutdown)(k4a::tracker_t);
  k4a::wait_result_t (*tracker_enqueue_capture)(k4a::tracker_t, k4a::capture_t, std::int32_t);
  k4a::wait_result_t (*tracker_pop_result)(k4a::tracker_t, k4a::frame_t*, std::int32_t);
  void (*frame_release)(k4a::frame_t);
  std::uint32_t (*frame_get_num_bodies)(k4a::frame_t);
  k4a::result_t (*frame_get_body_skeleton)(k4a::frame_t, std::uint32_t, k4a::skeleton_t*);
  std::uint32_t (*frame_get_body_id)(k4a::frame_t, std::uint32_t);
  std::uint64_t (*frame_get_device_timestamp_usec)(k4a::frame_t);
  std::uint64_t (*frame_get_system_timestamp_nsec)(k4a::frame_t);  // new in 1.1: tells 1.1 from 1.0
};

// Each loads its library and every function above, or throws Failure (kNoLibrary, kNoSymbol,
// kUnsupportedSdk) naming the library, where it was looked for and what is missing.
void load(K4a& sdk, const std::string& sdk_dir);
void load(K4aRecord& sdk, const std::string& sdk_dir);
void load(K4abt& sdk, const std::string& sdk_dir);

}  // namespace mvmocap::sensor
