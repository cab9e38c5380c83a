#pragma once
// Depth capture (OpenNI2 inside; this header shows none of it) and depth images to point clouds.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mvmocap/geometry.hpp"

namespace mvmocap {

/// Pinhole intrinsics of a depth camera, pixels.
struct Intrinsics {
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  bool valid() const { return fx > 0.0 && fy > 0.0; }
  /// From the image size and the horizontal and vertical fields of view (degrees).
  static Intrinsics from_fov(int width, int height, double hfov_deg, double vfov_deg);
};

/// Axes of the clouds made from depth: Kinect camera space (x to the sensor's left, y up, z out of
/// the lens: the skeletons' space) or the optical convention (x right, y down, z forward: PCL,
/// OpenNI, OpenCV).
enum class CameraConvention { Kinect, Optical };

struct DepthFrame {
  int width = 0, height = 0;
  std::vector<std::uint16_t> depth_mm;  ///< row-major, 0 = no reading
  std::int64_t timestamp_us = 0;        ///< the device's
};

/// Per-pixel median of several frames of one size (zeros ignored): less noise than any one.
DepthFrame median_depth(const std::vector<DepthFrame>& frames);

/// The depth range a Kinect v2 class sensor specifies, metres (it reports up to 8 m): what depth
/// becomes points by default, and what the simulated sensors see.
inline constexpr double kMinDepthM = 0.5;
inline constexpr double kMaxDepthM = 4.5;

/// Depth (millimetres, 0 = none) to points in metres; pixels outside [min_m, max_m] are dropped.
Points3 depth_to_points(const std::uint16_t* depth_mm, int width, int height, const Intrinsics& intrinsics,
                        double min_m = kMinDepthM, double max_m = kMaxDepthM,
                        CameraConvention convention = CameraConvention::Kinect);

struct DeviceInfo {
  std::string uri, name, vendor;
};

/// A depth stream of an OpenNI2 device: a real sensor by URI, an .oni recording (its path) or the
/// test device "Dummy". std::runtime_error with OpenNI2's reason when it cannot be opened. A
/// recording plays once, frame by frame as read (every frame in order); reading past its end is
/// a std::runtime_error.
class DepthCamera {
 public:
  explicit DepthCamera(const std::string& uri);
  ~DepthCamera();
  DepthCamera(const DepthCamera&) = delete;
  DepthCamera& operator=(const DepthCamera&) = delete;

  /// The next frame (blocks up to timeout_ms; std::runtime_error on timeout or a stream error).
  DepthFrame read(int timeout_ms = 2000);
  /// The stream's intrinsics from its reported field of view; invalid (0) when it reports none.
  Intrinsics intrinsics() const;
  int width() const;
  int height() const;
  /// Starts recording the stream's frames from now on into an .oni file; stop_recording() ends it
  /// (and completes the file so that OpenNI2's player delivers its frames, see capture.cpp).
  void start_recording(const std::string& path);
  void stop_recording();
  const std::string& uri() const;
  /// For an .oni recording: the number of depth frames in it; -1 for a live device.
  int recorded_frames() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Devices OpenNI2 can see (recordings and the Dummy device are not listed; open them by name).
std::vector<DeviceInfo> list_devices();

}  // namespace mvmocap
