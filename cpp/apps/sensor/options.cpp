#include "options.hpp"

#include <mvmocap/sender.h>
#include <mvmocap/version.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <utility>

namespace mvmocap::sensor {
namespace {

constexpr const char* kHelp = R"help(usage: mvmocap-sensor --source k4a [--device INDEX | --serial S | --playback FILE.mkv]
                      --to HOST:PORT --sensor-id N [options]
       mvmocap-sensor --source k4a [--device INDEX | --serial S | --playback FILE.mkv]
                      --capture-cloud FILE.pcd [--frames N]

Reads the bodies of an Azure Kinect DK (or, untested, an Orbbec Femto through Orbbec's K4A wrapper)
from Microsoft's Body Tracking SDK 1.1 and streams them to mvmocap-server over UDP: 32 joints in
k4abt order (model azure_kinect), metres in the depth camera's axes (x right, y down, z forward),
confidence NONE as NotTracked, LOW as Inferred, MEDIUM and HIGH as Tracked (and as per-joint
confidence NONE 0, LOW 0.5, MEDIUM and HIGH 1), k4abt's body ids as tracking ids, the capture's
system timestamp (this PC's clock; the device timestamp for --playback) in microseconds.

The SDKs are loaded when it starts: libk4a.so.1.4 (k4a.dll), libk4arecord.so.1.4 (k4arecord.dll)
for --playback, libk4abt.so.1.1 (k4abt.dll), by the dynamic loader's search (LD_LIBRARY_PATH /
PATH), --sdk-dir first.

options:
  --source k4a              the body tracker (the only one so far)
  --device INDEX            the device's index (default 0)
  --serial S                the device with this serial number
  --playback FILE.mkv       a recording (Azure Kinect Recorder's .mkv) instead of a device
  --to HOST:PORT            the server
  --sensor-id N             this sensor's id in the rig, 0..65534
  --keys FILE               sign the datagrams with this sensor's key from a key file
  --frames N                stop after N captures (default: run until stopped)
  --seconds S               stop after S seconds
  --processing MODE         the tracker's processing: gpu (the SDK's default GPU path), cpu,
                            cuda, tensorrt, directml (default gpu)
  --model PATH              the tracker's model file (default: the SDK's own)
  --depth-mode MODE         nfov_unbinned, nfov_2x2binned, wfov_unbinned, wfov_2x2binned
                            (default nfov_unbinned)
  --fps 5|15|30             camera frame rate (default 30; wfov_unbinned: 15 at most)
  --sync MODE               wired sync over the 3.5 mm sync cables: standalone (default: no
                            sync), master, subordinate. The master runs its colour camera too
                            (720p MJPG, captures with both images), as the SDK needs for the
                            sync signal. Start the subordinates first, the master last. The SDK
                            refuses a subordinate without a cable in its sync-in jack and a
                            master without one in its sync-out jack (exit 7)
  --sync-delay-us N         a subordinate's delay off the master, microseconds, 0 to one frame
                            period (33333 at 30 fps); give each subordinate 160 x its place in
                            the chain (160, 320, ...) so that the depth lasers do not interfere
                            (default 0). Only with --sync subordinate
  --sdk-dir DIR             look for the SDK's libraries in DIR first
  --capture-cloud FILE.pcd  write the per-pixel median of --frames depth frames (default 30) as a
                            point cloud (metres, the same camera frame as the skeletons) and exit
  --status S                a status line every S seconds (default 5; 0: none)
  --report FILE.json        at the end, write the counts and the latency from tracker result to
                            datagram sent (median, p99) as JSON
  --version                 print the version
  -h, --help                this help

exit codes:
  0 done   1 no datagram could be sent / --report cannot be written   2 bad option
  3 an SDK library not found   4 a library lacks a function   5 Body Tracking 1.0.x (1.1 needed)
  6 no device / the device does not open
  7 calibration or cameras do not start (with --sync: no cable in the jack it needs)
  8 the tracker does not start / fails while running
  9 the server's address does not resolve / no socket
  10 the recording does not open or read   11 no depth for the cloud / it cannot be written

A device unplugged while running: it says so and retries with backoff until it is back or the
program is stopped. A tracker that fails while running (a lost GPU, a crashed tracker) stops it.
SIGINT or SIGTERM stops it cleanly: the tracker's last results are sent.

example:
  mvmocap-sensor --source k4a --serial 000123412345 --to 192.168.1.10:9750 --sensor-id 1 --keys key1.txt
)help";

long to_integer(const std::string& opt, const std::string& v, long lo, long hi) {
  char* end = nullptr;
  errno = 0;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno != 0 || x < lo || x > hi)
    throw usage(opt + ": '" + v + "' is not an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
  return x;
}

double to_number(const std::string& opt, const std::string& v, double lo) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x) || x < lo)
    throw usage(opt + ": '" + v + "' is not a number of at least " + std::to_string(lo));
  return x;
}

}  // namespace

const char* sync_name(k4a::wired_sync_mode_t mode) {
  return mode == k4a::WIRED_SYNC_MODE_MASTER        ? "master"
         : mode == k4a::WIRED_SYNC_MODE_SUBORDINATE ? "subordinate"
                                                    : "standalone";
}

long frame_period_us(int fps) { return 1000000L / fps; }

Failure usage(const std::string& what) { return Failure(kUsage, what + " (see --help)"); }

Options parse(int argc, char** argv) {
  Options o;
  bool processing_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::fputs(kHelp, stdout);
      std::exit(0);
    }
    if (arg == "--version") {
      std::printf("mvmocap-sensor %s\n", kVersion);
      std::exit(0);
    }
    if (arg.rfind("--", 0) != 0) throw usage("unexpected argument '" + arg + "'");
    if (i + 1 >= argc) throw usage(arg + " needs a value");
    const std::string v = argv[++i];
    if (arg == "--source") {
      if (v != "k4a") throw usage("--source: '" + v + "' is not a body tracker this program reads (k4a)");
      o.source = v;
    } else if (arg == "--device") {
      o.device = static_cast<int>(to_integer(arg, v, 0, 255));
      o.device_given = true;
    } else if (arg == "--serial") {
      if (v.empty()) throw usage("--serial: empty");
      o.serial = v;
    } else if (arg == "--playback") {
      o.playback = v;
    } else if (arg == "--to") {
      const auto colon = v.rfind(':');
      if (colon == std::string::npos || colon == 0) throw usage("--to: '" + v + "' is not HOST:PORT");
      o.host = v.substr(0, colon);
      if (o.host.size() > 2 && o.host.front() == '[' && o.host.back() == ']') o.host = o.host.substr(1, o.host.size() - 2);
      o.port = static_cast<std::uint16_t>(to_integer("--to's port", v.substr(colon + 1), 1, 65535));
    } else if (arg == "--sensor-id") {
      o.sensor_id = static_cast<int>(to_integer(arg, v, 0, MVM_FUSED_SENSOR_ID - 1));
    } else if (arg == "--keys") {
      o.keys = v;
    } else if (arg == "--frames") {
      o.frames = to_integer(arg, v, 1, 1000000000L);
    } else if (arg == "--seconds") {
      o.seconds = to_number(arg, v, 0.0);
    } else if (arg == "--processing") {
      static const std::pair<const char*, k4a::processing_mode_t> modes[] = {
          {"gpu", k4a::PROCESSING_GPU}, {"cpu", k4a::PROCESSING_CPU}, {"cuda", k4a::PROCESSING_GPU_CUDA},
          {"tensorrt", k4a::PROCESSING_GPU_TENSORRT}, {"directml", k4a::PROCESSING_GPU_DIRECTML}};
      const auto* m = std::find_if(std::begin(modes), std::end(modes), [&](const auto& p) { return v == p.first; });
      if (m == std::end(modes)) throw usage("--processing: '" + v + "' is not gpu, cpu, cuda, tensorrt or directml");
      o.processing = m->second;
      processing_given = true;
    } else if (arg == "--model") {
      o.model = v;
    } else if (arg == "--depth-mode") {
      static const std::pair<const char*, k4a::depth_mode_t> modes[] = {
          {"nfov_unbinned", k4a::DEPTH_MODE_NFOV_UNBINNED}, {"nfov_2x2binned", k4a::DEPTH_MODE_NFOV_2X2BINNED},
          {"wfov_unbinned", k4a::DEPTH_MODE_WFOV_UNBINNED}, {"wfov_2x2binned", k4a::DEPTH_MODE_WFOV_2X2BINNED}};
      const auto* m = std::find_if(std::begin(modes), std::end(modes), [&](const auto& p) { return v == p.first; });
      if (m == std::end(modes))
        throw usage("--depth-mode: '" + v + "' is not nfov_unbinned, nfov_2x2binned, wfov_unbinned or wfov_2x2binned");
      o.depth_mode = m->second;
    } else if (arg == "--fps") {
      if (v != "5" && v != "15" && v != "30") throw usage("--fps: '" + v + "' is not 5, 15 or 30");
      o.fps = std::atoi(v.c_str());
    } else if (arg == "--sync") {
      if (v == "standalone") o.sync = k4a::WIRED_SYNC_MODE_STANDALONE;
      else if (v == "master") o.sync = k4a::WIRED_SYNC_MODE_MASTER;
      else if (v == "subordinate") o.sync = k4a::WIRED_SYNC_MODE_SUBORDINATE;
      else throw usage("--sync: '" + v + "' is not standalone, master or subordinate");
      o.sync_given = true;
    } else if (arg == "--sync-delay-us") {
      o.sync_delay_us = to_integer(arg, v, 0, frame_period_us(5));
    } else if (arg == "--sdk-dir") {
      o.sdk_dir = v;
    } else if (arg == "--capture-cloud") {
      o.cloud = v;
    } else if (arg == "--status") {
      o.status = to_number(arg, v, 0.0);
    } else if (arg == "--report") {
      o.report = v;
    } else {
      throw usage("unknown option " + arg);
    }
  }
  if (o.source.empty()) throw usage("--source k4a is required");
  if ((o.device_given ? 1 : 0) + (o.serial.empty() ? 0 : 1) + (o.playback.empty() ? 0 : 1) > 1)
    throw usage("give one of --device, --serial and --playback");
  if (o.frames > 0 && o.seconds >= 0) throw usage("give one of --frames and --seconds");
  if (o.depth_mode == k4a::DEPTH_MODE_WFOV_UNBINNED && o.fps == 30)
    throw usage("--depth-mode wfov_unbinned runs at 15 fps at most: add --fps 15 or 5");
  if (!o.playback.empty() && (o.sync_given || o.sync_delay_us >= 0))
    throw usage("--playback takes no --sync or --sync-delay-us (a recording has no sync cable)");
  if (o.sync_delay_us >= 0 && o.sync != k4a::WIRED_SYNC_MODE_SUBORDINATE)
    throw usage("--sync-delay-us is for --sync subordinate only (the SDK delays only a subordinate)");
  if (o.sync_delay_us > frame_period_us(o.fps))
    throw usage("--sync-delay-us: '" + std::to_string(o.sync_delay_us) + "' is more than one frame period at " +
                std::to_string(o.fps) + " fps (0.." + std::to_string(frame_period_us(o.fps)) + ")");
  if (!o.cloud.empty()) {
    if (!o.host.empty() || o.sensor_id >= 0 || !o.keys.empty() || processing_given || !o.model.empty())
      throw usage("--capture-cloud takes no --to, --sensor-id, --keys, --processing or --model");
    return o;
  }
  if (o.host.empty()) throw usage("--to HOST:PORT is required");
  if (o.sensor_id < 0) throw usage("--sensor-id N is required");
  return o;
}

}  // namespace mvmocap::sensor
