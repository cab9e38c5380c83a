#pragma once
// The part of the Azure Kinect Sensor SDK (libk4a, libk4arecord 1.4) and Body Tracking SDK (libk4abt
// 1.1) that mvmocap-sensor uses, declared here from Microsoft's public API documentation so that
// building needs neither SDK: the libraries are loaded at run time (sdk.hpp). Layouts and values
// are the documented C ABI of those versions; only what this program touches is declared.
#include <cstddef>
#include <cstdint>

namespace mvmocap::k4a {

using device_t = struct device_s*;
using capture_t = struct capture_s*;
using image_t = struct image_s*;
using playback_t = struct playback_s*;
using tracker_t = struct tracker_s*;
using frame_t = struct body_frame_s*;

// k4a_result_t, k4a_wait_result_t, k4a_buffer_result_t, k4a_stream_result_t (all C enums: int).
enum result_t : int { RESULT_SUCCEEDED = 0, RESULT_FAILED = 1 };
enum wait_result_t : int { WAIT_SUCCEEDED = 0, WAIT_FAILED = 1, WAIT_TIMEOUT = 2 };
enum buffer_result_t : int { BUFFER_SUCCEEDED = 0, BUFFER_FAILED = 1, BUFFER_TOO_SMALL = 2 };
enum stream_result_t : int { STREAM_SUCCEEDED = 0, STREAM_FAILED = 1, STREAM_EOF = 2 };
constexpr std::int32_t kWaitInfinite = -1;

enum depth_mode_t : int {
  DEPTH_MODE_OFF = 0,
  DEPTH_MODE_NFOV_2X2BINNED = 1,
  DEPTH_MODE_NFOV_UNBINNED = 2,
  DEPTH_MODE_WFOV_2X2BINNED = 3,
  DEPTH_MODE_WFOV_UNBINNED = 4,
  DEPTH_MODE_PASSIVE_IR = 5,
};
enum color_resolution_t : int { COLOR_RESOLUTION_OFF = 0, COLOR_RESOLUTION_720P = 1 };
enum image_format_t : int { IMAGE_FORMAT_COLOR_MJPG = 0, IMAGE_FORMAT_COLOR_BGRA32 = 3, IMAGE_FORMAT_DEPTH16 = 4 };
enum fps_t : int { FRAMES_PER_SECOND_5 = 0, FRAMES_PER_SECOND_15 = 1, FRAMES_PER_SECOND_30 = 2 };
enum wired_sync_mode_t : int {
  WIRED_SYNC_MODE_STANDALONE = 0,
  WIRED_SYNC_MODE_MASTER = 1,
  WIRED_SYNC_MODE_SUBORDINATE = 2,
};
enum calibration_type_t : int { CALIBRATION_TYPE_DEPTH = 0, CALIBRATION_TYPE_COLOR = 1 };

// k4a_device_configuration_t, passed by pointer to k4a_device_start_cameras: 36 bytes.
struct device_configuration_t {
  image_format_t color_format;
  color_resolution_t color_resolution;
  depth_mode_t depth_mode;
  fps_t camera_fps;
  bool synchronized_images_only;
  std::int32_t depth_delay_off_color_usec;
  wired_sync_mode_t wired_sync_mode;
  std::uint32_t subordinate_delay_off_master_usec;
  bool disable_streaming_indicator;
};

struct calibration_extrinsics_t {
  float rotation[9];     // row major
  float translation[3];  // mm
};
struct calibration_intrinsics_t {
  int type;  // k4a_calibration_model_type_t
  unsigned int parameter_count;
  float parameters[15];  // cx, cy, fx, fy, k1..k6, codx, cody, p2, p1, metric_radius
};
struct calibration_camera_t {
  calibration_extrinsics_t extrinsics;
  calibration_intrinsics_t intrinsics;
  int resolution_width;
  int resolution_height;
  float metric_radius;
};
struct calibration_t {
  calibration_camera_t depth_camera_calibration;
  calibration_camera_t color_camera_calibration;
  calibration_extrinsics_t extrinsics[4][4];  // [source][target] over depth, color, gyro, accel
  depth_mode_t depth_mode;
  color_resolution_t color_resolution;
};

struct float2_t {
  float x, y;
};
struct float3_t {
  float x, y, z;
};

// Body Tracking 1.1.
constexpr int kJointCount = 32;  // K4ABT_JOINT_COUNT, in the order of the built-in azure_kinect model
enum joint_confidence_t : int { CONFIDENCE_NONE = 0, CONFIDENCE_LOW = 1, CONFIDENCE_MEDIUM = 2, CONFIDENCE_HIGH = 3 };
enum processing_mode_t : int {
  PROCESSING_GPU = 0,
  PROCESSING_CPU = 1,
  PROCESSING_GPU_CUDA = 2,
  PROCESSING_GPU_TENSORRT = 3,
  PROCESSING_GPU_DIRECTML = 4,
};
// Passed by value to k4abt_tracker_create. Body Tracking 1.0.x's struct lacks model_path: calling
// a 1.0 library with this one is undefined, hence the version check in sdk.cpp.
struct tracker_configuration_t {
  int sensor_orientation;  // K4ABT_SENSOR_ORIENTATION_DEFAULT = 0
  processing_mode_t processing_mode;
  std::int32_t gpu_device_id;
  const char* model_path;  // NULL: the SDK's default model
};
struct joint_t {
  float3_t position;       // mm, depth camera space
  float orientation[4];    // w, x, y, z
  joint_confidence_t confidence_level;
};
struct skeleton_t {
  joint_t joints[kJointCount];
};

static_assert(sizeof(device_configuration_t) == 36 && offsetof(device_configuration_t, synchronized_images_only) == 16 &&
                  offsetof(device_configuration_t, depth_delay_off_color_usec) == 20 &&
                  offsetof(device_configuration_t, wired_sync_mode) == 24 &&
                  offsetof(device_configuration_t, subordinate_delay_off_master_usec) == 28 &&
                  offsetof(device_configuration_t, disable_streaming_indicator) == 32,
              "k4a_device_configuration_t's documented layout");
static_assert(sizeof(calibration_t) == 1032, "k4a_calibration_t's documented layout");
static_assert(sizeof(joint_t) == 32 && sizeof(skeleton_t) == 1024, "k4abt_skeleton_t's documented layout");

}  // namespace mvmocap::k4a
