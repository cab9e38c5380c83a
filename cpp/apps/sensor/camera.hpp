#pragma once
// The camera that mvmocap-sensor reads: an Azure Kinect / Femto device through libk4a, or a
// recording through libk4arecord; a failure is a Failure with its exit code.
#include "options.hpp"
#include "sdk.hpp"

#include <string>

namespace mvmocap::sensor {

/// The device asked for (--device or `serial`), opened, its serial in `opened_serial`;
/// Failure(kNoDevice) naming why not.
k4a::device_t open_device(const K4a& sdk, const Options& o, const std::string& serial, std::string* opened_serial);

/// A device with its depth camera started, or a recording open; closed when it goes.
struct Camera {
  const K4a& sdk;
  const K4aRecord* record = nullptr;
  k4a::device_t device = nullptr;
  k4a::playback_t playback = nullptr;
  k4a::calibration_t calibration{};

  explicit Camera(const K4a& sdk) : sdk(sdk) {}
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;
  ~Camera() { close(); }

  /// Failure(kPlayback) when the file does not open as a recording or has no calibration.
  void open_recording(const K4aRecord& r, const std::string& path);
  /// Takes the opened device `d` and starts its depth camera (and, for --sync master, its colour
  /// camera) in the wired sync mode of --sync; Failure(kCameras) when its calibration does not
  /// read, a sync cable it needs is not in its jack, or the cameras do not start.
  void start(const Options& o, k4a::device_t d);
  void close();
};

}  // namespace mvmocap::sensor
