#pragma once
// mvmocap-sensor's command line: its options, checked; --help and --version.
#include "sdk.hpp"

#include <cstdint>
#include <string>

namespace mvmocap::sensor {

struct Options {
  std::string source, serial, playback, host, keys, model, sdk_dir, cloud, report;
  int device = 0;
  bool device_given = false;
  std::uint16_t port = 0;
  int sensor_id = -1;
  long frames = -1;
  double seconds = -1.0;
  k4a::processing_mode_t processing = k4a::PROCESSING_GPU;
  k4a::depth_mode_t depth_mode = k4a::DEPTH_MODE_NFOV_UNBINNED;
  int fps = 30;
  double status = 5.0;
  k4a::wired_sync_mode_t sync = k4a::WIRED_SYNC_MODE_STANDALONE;
  bool sync_given = false;
  long sync_delay_us = -1;  // --sync-delay-us; -1: not given (0 is used)
};

/// "standalone", "master" or "subordinate".
const char* sync_name(k4a::wired_sync_mode_t mode);

/// One frame period at `fps`, microseconds, as the SDK computes it (1000000 / fps): the largest
/// subordinate delay it accepts.
long frame_period_us(int fps);

/// The options, or Failure(kUsage) naming what is wrong; --help and --version print and exit 0.
Options parse(int argc, char** argv);

/// A Failure(kUsage) that points to --help.
Failure usage(const std::string& what);

}  // namespace mvmocap::sensor
