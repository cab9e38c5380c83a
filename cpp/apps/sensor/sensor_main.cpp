// mvmocap-sensor: one per sensor PC. Reads an Azure Kinect / Orbbec Femto body tracker (the Body
// Tracking SDK over libk4a, loaded at run time) and streams its bodies to mvmocap-server through
// the C sender; or writes a depth cloud of the same camera for the ICP refinement. See --help and
// docs/sensor.md.
#include "cloud.hpp"
#include "sdk.hpp"

#include <mvmocap/sender.h>
#include <mvmocap/version.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace mvmocap::sensor {
namespace {

using Clock = std::chrono::steady_clock;
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

constexpr const char* kHelp = R"help(usage: mvmocap-sensor --source k4a [--device INDEX | --serial S | --playback FILE.mkv]
                      --to HOST:PORT --sensor-id N [options]
       mvmocap-sensor --source k4a [--device INDEX | --serial S | --playback FILE.mkv]
                      --capture-cloud FILE.pcd [--frames N]

Reads the bodies of an Azure Kinect DK or Orbbec Femto (through Orbbec's K4A wrapper) from
Microsoft's Body Tracking SDK 1.1 and streams them to mvmocap-server over UDP: 32 joints in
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
  --sdk-dir DIR             look for the SDK's libraries in DIR first
  --capture-cloud FILE.pcd  write the per-pixel median of --frames depth frames (default 30) as a
                            point cloud (metres, the same camera frame as the skeletons) and exit
  --status S                a status line every S seconds (default 5; 0: none)
  --report FILE.json        at the end, write the counts and the latency from tracker result to
                            datagram sent (median, p99) as JSON
  --version                 print the version
  -h, --help                this help

exit codes:
  0 done   1 the tracker or the network failed while running   2 bad option
  3 an SDK library not found   4 a library lacks a function   5 Body Tracking 1.0.x (1.1 needed)
  6 no device / the device does not open   7 calibration or cameras do not start
  8 the tracker does not start   9 the server's address does not resolve / no socket
  10 the recording does not open or read   11 no depth for the cloud / it cannot be written

A device unplugged while running: it says so and retries with backoff until it is back or the
program is stopped. SIGINT or SIGTERM stops it cleanly: the tracker's last results are sent.

example:
  mvmocap-sensor --source k4a --serial 000123412345 --to 192.168.1.10:9750 --sensor-id 1 --keys key1.txt
)help";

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
};

Failure usage(const std::string& what) { return Failure(kUsage, what + " (see --help)"); }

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
  if (!o.cloud.empty()) {
    if (!o.host.empty() || o.sensor_id >= 0 || !o.keys.empty() || processing_given || !o.model.empty())
      throw usage("--capture-cloud takes no --to, --sensor-id, --keys, --processing or --model");
    return o;
  }
  if (o.host.empty()) throw usage("--to HOST:PORT is required");
  if (o.sensor_id < 0) throw usage("--sensor-id N is required");
  return o;
}

// ---- the camera: a device, or a recording ---------------------------------------------------

std::string serial_of(const K4a& sdk, k4a::device_t d) {
  char buf[64] = {};
  std::size_t size = sizeof buf;
  if (sdk.device_get_serialnum(d, buf, &size) != k4a::BUFFER_SUCCEEDED) return "";
  return std::string(buf, strnlen(buf, sizeof buf));
}

// The device asked for, opened; Failure(kNoDevice) naming why not.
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

struct Camera {
  const K4a& sdk;
  const K4aRecord* record = nullptr;
  k4a::device_t device = nullptr;
  k4a::playback_t playback = nullptr;
  k4a::calibration_t calibration{};

  Camera(const K4a& sdk) : sdk(sdk) {}
  Camera(const Camera&) = delete;
  ~Camera() { close(); }

  void open_recording(const K4aRecord& r, const std::string& path) {
    record = &r;
    if (r.playback_open(path.c_str(), &playback) != k4a::RESULT_SUCCEEDED) {
      playback = nullptr;
      throw Failure(kPlayback, "--playback: " + path + " does not open as an Azure Kinect recording");
    }
    if (r.playback_get_calibration(playback, &calibration) != k4a::RESULT_SUCCEEDED)
      throw Failure(kPlayback, "--playback: " + path + " has no device calibration");
  }

  void start(const Options& o, k4a::device_t d) {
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

  void close() {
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
};

// ---- streaming -------------------------------------------------------------------------------

struct Counts {
  std::atomic<long> captures{0}, dropped{0}, timeouts{0}, enqueued{0}, results{0}, sent{0}, send_errors{0};
  std::atomic<int> bodies{0};
  std::atomic<long> reconnects{0};
  std::mutex latency_mutex;
  std::vector<float> latency_us;  // tracker result -> datagram sent, per result
};

struct Stream {
  const Options& o;
  const K4a& k4a_sdk;
  const K4abt& bt;
  mvm_sender* sender;
  Counts& counts;
  Clock::time_point started = Clock::now();
  Clock::time_point last_status = Clock::now();
  long last_results = 0;

  bool limit_reached() const {
    if (o.frames > 0 && counts.captures.load() >= o.frames) return true;
    return o.seconds >= 0 && Clock::now() - started >= std::chrono::duration<double>(o.seconds);
  }

  void status() {
    if (o.status <= 0) return;
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - last_status).count();
    if (dt < o.status) return;
    const long results = counts.results.load();
    std::fprintf(stderr,
                 "mvmocap-sensor: sensor %d: %.1f fps, %d bodies, %ld dropped (tracker queue full), %ld timeouts, "
                 "%ld datagrams sent\n",
                 o.sensor_id, (results - last_results) / dt, counts.bodies.load(), counts.dropped.load(),
                 counts.timeouts.load(), counts.sent.load());
    std::fflush(stderr);
    last_status = now;
    last_results = results;
  }

  // The tracker's results, sent as they come: runs beside the capture loop until `done` and every
  // capture enqueued has its result (or the tracker is shut down).
  void send_results(k4a::tracker_t tracker, const std::atomic<bool>& done, bool device_time) {
    std::vector<std::uint64_t> ids;
    std::vector<float> positions, confidence;
    std::vector<std::uint8_t> states;
    Clock::time_point finishing{};
    for (;;) {
      k4a::frame_t frame = nullptr;
      const k4a::wait_result_t r = bt.tracker_pop_result(tracker, &frame, 100);
      if (r == k4a::WAIT_FAILED) return;
      if (r == k4a::WAIT_TIMEOUT) {
        if (!done.load()) continue;
        if (finishing == Clock::time_point{}) finishing = Clock::now();
        if (counts.results.load() >= counts.enqueued.load() || Clock::now() - finishing > std::chrono::seconds(5))
          return;
        continue;
      }
      const auto t0 = Clock::now();
      const std::uint32_t found = bt.frame_get_num_bodies(frame);
      const std::uint32_t n = std::min<std::uint32_t>(found, MVM_MAX_BODIES);
      ids.resize(n);
      positions.resize(static_cast<std::size_t>(n) * k4a::kJointCount * 3);
      states.resize(static_cast<std::size_t>(n) * k4a::kJointCount);
      confidence.resize(states.size());
      std::uint32_t kept = 0;
      for (std::uint32_t b = 0; b < n; ++b) {
        k4a::skeleton_t sk;
        if (bt.frame_get_body_skeleton(frame, b, &sk) != k4a::RESULT_SUCCEEDED) continue;
        ids[kept] = bt.frame_get_body_id(frame, b);
        for (int j = 0; j < k4a::kJointCount; ++j) {
          const k4a::joint_t& joint = sk.joints[j];
          const std::size_t at = static_cast<std::size_t>(kept) * k4a::kJointCount + j;
          const int level = std::clamp(static_cast<int>(joint.confidence_level), 0, 3);
          states[at] = level == k4a::CONFIDENCE_NONE  ? MVM_NOT_TRACKED
                       : level == k4a::CONFIDENCE_LOW ? MVM_INFERRED
                                                      : MVM_TRACKED;
          // MEDIUM, the best the SDK gives, weighs as much as a Kinect v2's Tracked joint (which
          // carries no confidence: 1); LOW half of that, on top of its Inferred state.
          confidence[at] = static_cast<float>(std::min(level, 2)) / 2.0f;
          const bool usable = std::isfinite(joint.position.x) && std::isfinite(joint.position.y) &&
                              std::isfinite(joint.position.z) && level != k4a::CONFIDENCE_NONE;
          if (!usable) states[at] = MVM_NOT_TRACKED;
          positions[at * 3 + 0] = usable ? joint.position.x / 1000.0f : 0.0f;
          positions[at * 3 + 1] = usable ? joint.position.y / 1000.0f : 0.0f;
          positions[at * 3 + 2] = usable ? joint.position.z / 1000.0f : 0.0f;
        }
        ++kept;
      }
      // The system timestamp (this PC's clock); the device's where there is none (a recording, or
      // a wrapper that leaves it 0).
      const std::uint64_t system_ns = device_time ? 0 : bt.frame_get_system_timestamp_nsec(frame);
      const std::int64_t t_us = system_ns != 0 ? static_cast<std::int64_t>(system_ns / 1000)
                                               : static_cast<std::int64_t>(bt.frame_get_device_timestamp_usec(frame));
      const int rc = mvm_sender_send(sender, t_us, kept, k4a::kJointCount, ids.data(), positions.data(),
                                     states.data(), confidence.data());
      const auto t1 = Clock::now();
      bt.frame_release(frame);
      counts.bodies.store(static_cast<int>(kept));
      if (rc == MVM_OK) {
        counts.sent.fetch_add(1);
        std::lock_guard<std::mutex> lock(counts.latency_mutex);
        if (counts.latency_us.size() < 10000000)
          counts.latency_us.push_back(std::chrono::duration<float, std::micro>(t1 - t0).count());
      } else if (counts.send_errors.fetch_add(1) % 100 == 0) {
        std::fprintf(stderr, "mvmocap-sensor: warning: a datagram was not sent: %s\n", mvm_sender_error(sender));
      }
      counts.results.fetch_add(1);
    }
  }

  k4a::tracker_t start_tracker(const k4a::calibration_t& calibration) {
    k4a::tracker_configuration_t config{};
    config.processing_mode = o.processing;
    config.model_path = o.model.empty() ? nullptr : o.model.c_str();
    k4a::tracker_t tracker = nullptr;
    if (bt.tracker_create(&calibration, config, &tracker) != k4a::RESULT_SUCCEEDED || tracker == nullptr)
      throw Failure(kTracker, std::string("the body tracker does not start (") +
                                  (o.model.empty() ? "the SDK's default model" : "model " + o.model) +
                                  "; with --processing gpu/cuda/tensorrt/directml it needs that GPU runtime, "
                                  "--processing cpu does not)");
    return tracker;
  }

  // One opened camera until it is lost (true), the recording ends, the limit is reached or a signal.
  bool run(Camera& cam) {
    const bool from_file = cam.playback != nullptr;
    k4a::tracker_t tracker = start_tracker(cam.calibration);
    std::atomic<bool> done{false};
    std::thread results([&] { send_results(tracker, done, from_file); });
    // The results still in the tracker are sent, then it stops: on every way out.
    const auto stop_tracker = [&] {
      done = true;
      results.join();
      bt.tracker_shutdown(tracker);
      bt.tracker_destroy(tracker);
    };
    bool lost = false;
    std::uint64_t first_us = 0;
    Clock::time_point first_at{};
    while (!g_stop.load()) {
      if (limit_reached()) break;
      status();
      k4a::capture_t capture = nullptr;
      if (from_file) {
        const k4a::stream_result_t r = cam.record->playback_get_next_capture(cam.playback, &capture);
        if (r == k4a::STREAM_EOF) break;
        if (r != k4a::STREAM_SUCCEEDED) {
          stop_tracker();
          throw Failure(kPlayback, "--playback: " + o.playback + " does not read past capture " +
                                       std::to_string(counts.captures.load()));
        }
        // At the recording's own pace: the server times sensors by their datagrams' arrival.
        k4a::image_t depth = k4a_sdk.capture_get_depth_image(capture);
        if (depth == nullptr) {
          k4a_sdk.capture_release(capture);
          continue;
        }
        const std::uint64_t t = k4a_sdk.image_get_device_timestamp_usec(depth);
        k4a_sdk.image_release(depth);
        if (first_at == Clock::time_point{}) {
          first_at = Clock::now();
          first_us = t;
        } else if (t > first_us) {
          std::this_thread::sleep_until(first_at + std::chrono::microseconds(t - first_us));
        }
      } else {
        const k4a::wait_result_t r = k4a_sdk.device_get_capture(cam.device, &capture, 1000);
        if (r == k4a::WAIT_TIMEOUT) {
          counts.timeouts.fetch_add(1);
          continue;
        }
        if (r != k4a::WAIT_SUCCEEDED) {
          lost = true;
          break;
        }
      }
      counts.captures.fetch_add(1);
      // A live device waits for no one: a full queue drops this capture. A recording waits.
      const k4a::wait_result_t q = bt.tracker_enqueue_capture(tracker, capture, from_file ? k4a::kWaitInfinite : 0);
      k4a_sdk.capture_release(capture);
      if (q == k4a::WAIT_SUCCEEDED) counts.enqueued.fetch_add(1);
      else if (q == k4a::WAIT_TIMEOUT) counts.dropped.fetch_add(1);
      else {
        stop_tracker();
        throw Failure(kRuntime, "the body tracker failed (k4abt_tracker_enqueue_capture)");
      }
    }
    stop_tracker();
    return lost;
  }
};

// Sleeps up to `seconds`, returning early on a signal.
void nap(double seconds) {
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  while (!g_stop.load() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

std::vector<std::uint8_t> key_of(const Options& o) {
  if (o.keys.empty()) return {};
  std::vector<std::uint8_t> key(MVM_MAX_KEY);
  std::size_t size = 0;
  char why[512];
  if (mvm_read_key_file(o.keys.c_str(), static_cast<std::uint16_t>(o.sensor_id), key.data(), &size, why,
                        sizeof why) != MVM_OK)
    throw usage(std::string("--keys: ") + why);
  key.resize(size);
  return key;
}

void write_report(const Options& o, Counts& c, double p50, double p99) {
  const std::string tmp = o.report + ".tmp";
  {
    std::ofstream f(tmp);
    f << "{\"sensor_id\": " << o.sensor_id << ", \"captures\": " << c.captures << ", \"enqueued\": " << c.enqueued
      << ", \"dropped\": " << c.dropped << ", \"timeouts\": " << c.timeouts << ", \"results\": " << c.results
      << ", \"sent\": " << c.sent << ", \"send_errors\": " << c.send_errors << ", \"reconnects\": " << c.reconnects
      << ", \"latency_us\": {\"count\": " << c.latency_us.size() << ", \"median\": " << p50 << ", \"p99\": " << p99
      << "}}\n";
    if (!f) throw Failure(kRuntime, "--report: " + o.report + " cannot be written");
  }
  if (std::rename(tmp.c_str(), o.report.c_str()) != 0)
    throw Failure(kRuntime, "--report: " + o.report + " cannot be written");
}

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

int stream(const Options& o) {
  const std::vector<std::uint8_t> key = key_of(o);
  K4a k4a_sdk;
  load(k4a_sdk, o.sdk_dir);
  K4aRecord record;
  if (!o.playback.empty()) load(record, o.sdk_dir);
  K4abt bt;
  load(bt, o.sdk_dir);

  mvm_sender* sender = nullptr;
  const int rc = mvm_sender_open(&sender, o.host.c_str(), o.port, static_cast<std::uint16_t>(o.sensor_id),
                                 key.empty() ? nullptr : key.data(), key.size());
  if (rc != MVM_OK) {
    const std::string why = sender ? mvm_sender_error(sender) : mvm_strerror(rc);
    if (sender) mvm_sender_close(sender);
    throw Failure(kNetwork, "--to " + o.host + ":" + std::to_string(o.port) + ": " + why);
  }
  struct CloseSender {
    mvm_sender* s;
    ~CloseSender() { mvm_sender_close(s); }
  } close_sender{sender};

  Counts counts;
  Stream s{o, k4a_sdk, bt, sender, counts};
  Camera cam(k4a_sdk);
  std::string serial = o.serial;
  if (!o.playback.empty()) {
    cam.open_recording(record, o.playback);
    std::fprintf(stderr, "mvmocap-sensor: sensor %d: playing %s to %s:%u\n", o.sensor_id, o.playback.c_str(),
                 o.host.c_str(), o.port);
    s.run(cam);
  } else {
    std::string opened;
    cam.start(o, open_device(k4a_sdk, o, serial, &opened));
    if (serial.empty()) serial = opened;  // a reconnect looks for this very device
    std::fprintf(stderr, "mvmocap-sensor: sensor %d: device %s streaming to %s:%u (%s)\n", o.sensor_id,
                 opened.empty() ? std::to_string(o.device).c_str() : opened.c_str(), o.host.c_str(), o.port,
                 key.empty() ? "unsigned" : "signed");
    std::fflush(stderr);
    while (s.run(cam) && !g_stop.load()) {
      cam.close();
      const auto lost_at = Clock::now();
      double backoff = 0.5;
      std::fprintf(stderr, "mvmocap-sensor: device %s lost (no capture); retrying until it is back\n", serial.c_str());
      std::fflush(stderr);
      for (;;) {
        nap(backoff);
        if (g_stop.load()) break;
        try {
          std::string again;
          cam.start(o, open_device(k4a_sdk, o, serial, &again));
          break;
        } catch (const Failure& e) {
          if (e.code != kNoDevice) throw;
          backoff = std::min(backoff * 2.0, 8.0);
          std::fprintf(stderr, "mvmocap-sensor: device %s not back (%s); next try in %.1f s\n", serial.c_str(),
                       e.what(), backoff);
          std::fflush(stderr);
        }
      }
      if (g_stop.load()) break;
      counts.reconnects.fetch_add(1);
      std::fprintf(stderr, "mvmocap-sensor: device %s back after %.1f s\n", serial.c_str(),
                   std::chrono::duration<double>(Clock::now() - lost_at).count());
      std::fflush(stderr);
    }
  }
  cam.close();
  const double p50 = percentile(counts.latency_us, 0.5), p99 = percentile(counts.latency_us, 0.99);
  std::fprintf(stderr,
               "mvmocap-sensor: stopped: %ld captures, %ld body frames sent, %ld dropped (tracker queue full), "
               "%ld timeouts, %ld reconnects; tracker result to datagram sent: median %.1f us, p99 %.1f us\n",
               counts.captures.load(), counts.sent.load(), counts.dropped.load(), counts.timeouts.load(),
               counts.reconnects.load(), p50, p99);
  if (!o.report.empty()) write_report(o, counts, p50, p99);
  return counts.send_errors.load() > 0 && counts.sent.load() == 0 ? kRuntime : kOk;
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

}  // namespace
}  // namespace mvmocap::sensor

int main(int argc, char** argv) {
  using namespace mvmocap::sensor;
  try {
    const Options o = parse(argc, argv);
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
#ifdef SIGPIPE
    std::signal(SIGPIPE, SIG_IGN);
#endif
    return o.cloud.empty() ? stream(o) : capture_cloud(o);
  } catch (const Failure& e) {
    std::fprintf(stderr, "mvmocap-sensor: %s\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-sensor: %s\n", e.what());
    return kRuntime;
  }
}
