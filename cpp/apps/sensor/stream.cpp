#include "stream.hpp"

#include "camera.hpp"
#include "sdk.hpp"
#include "stop.hpp"

#include <mvmocap/sender.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace mvmocap::sensor {
namespace {

using Clock = std::chrono::steady_clock;

// The sync mode as the status lines say it: "sync subordinate +160 us", "sync master", ...
std::string sync_said(const Options& o) {
  if (!o.playback.empty()) return "a recording (no sync)";
  std::string said = std::string("sync ") + sync_name(o.sync);
  if (o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE) said += " +" + std::to_string(std::max(0L, o.sync_delay_us)) + " us";
  return said;
}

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
                 "%ld datagrams sent, %s\n",
                 o.sensor_id, (results - last_results) / dt, counts.bodies.load(), counts.dropped.load(),
                 counts.timeouts.load(), counts.sent.load(), sync_said(o).c_str());
    std::fflush(stderr);
    last_status = now;
    last_results = results;
  }

  // The tracker's results, sent as they come: runs beside the capture loop until `done` and every
  // capture enqueued has its result, or until the tracker fails (`failed` set: a lost GPU, a
  // crashed tracker; it gives no more results).
  void send_results(k4a::tracker_t tracker, const std::atomic<bool>& done, std::atomic<bool>& failed,
                    bool device_time) {
    std::vector<std::uint64_t> ids;
    std::vector<float> positions, confidence;
    std::vector<std::uint8_t> states;
    Clock::time_point finishing{};
    for (;;) {
      k4a::frame_t frame = nullptr;
      const k4a::wait_result_t r = bt.tracker_pop_result(tracker, &frame, 100);
      if (r == k4a::WAIT_FAILED) {
        failed = true;
        return;
      }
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
      // The age at send: this PC's monotonic clock now minus the capture's system timestamp (the
      // same clock), i.e. the capture-to-send latency of the tracker. A device timestamp is on the
      // camera's own clock, unrelated to this one: sent as version 1 (no age).
      int rc;
      if (system_ns != 0) {
        const std::int64_t now_us =
            std::chrono::duration_cast<std::chrono::microseconds>(Clock::now().time_since_epoch()).count();
        const std::int64_t age = std::clamp<std::int64_t>(now_us - t_us, 0, 0xFFFFFFFFLL);
        rc = mvm_sender_send_aged(sender, t_us, static_cast<std::uint32_t>(age), kept, k4a::kJointCount, ids.data(),
                                  positions.data(), states.data(), confidence.data());
      } else {
        rc = mvm_sender_send(sender, t_us, kept, k4a::kJointCount, ids.data(), positions.data(), states.data(),
                             confidence.data());
      }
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

  // One opened camera until it is lost (true), the recording ends, the limit is reached or a signal;
  // Failure(kTracker) when the tracker fails on the way.
  bool run(Camera& cam) {
    const bool from_file = cam.playback != nullptr;
    k4a::tracker_t tracker = start_tracker(cam.calibration);
    std::atomic<bool> done{false}, failed{false};
    std::thread results([&] { send_results(tracker, done, failed, from_file); });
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
    const auto tracker_failed = [&](const char* call) {
      return Failure(kTracker, std::string("the body tracker failed while running (") + call + " after " +
                                   std::to_string(counts.results.load()) + " results: a lost GPU or a crashed tracker?)");
    };
    while (!g_stop.load() && !failed.load()) {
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
          // A subordinate captures nothing until its master runs: said once, it goes on waiting.
          if (counts.timeouts.fetch_add(1) == 0 && counts.captures.load() == 0 &&
              o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE) {
            std::fprintf(stderr, "mvmocap-sensor: sensor %d: no capture yet: a subordinate captures once its master "
                                 "runs (start the master last)\n", o.sensor_id);
            std::fflush(stderr);
          }
          continue;
        }
        if (r != k4a::WAIT_SUCCEEDED) {
          lost = true;
          break;
        }
      }
      counts.captures.fetch_add(1);
      // A live device waits for no one: a full queue drops this capture. A recording waits, as long
      // as the tracker gives results.
      k4a::wait_result_t q = bt.tracker_enqueue_capture(tracker, capture, from_file ? 100 : 0);
      while (from_file && q == k4a::WAIT_TIMEOUT && !failed.load()) q = bt.tracker_enqueue_capture(tracker, capture, 100);
      k4a_sdk.capture_release(capture);
      if (q == k4a::WAIT_SUCCEEDED) counts.enqueued.fetch_add(1);
      else if (failed.load()) break;
      else if (q == k4a::WAIT_TIMEOUT) counts.dropped.fetch_add(1);
      else {
        stop_tracker();
        throw tracker_failed("k4abt_tracker_enqueue_capture");
      }
    }
    stop_tracker();
    if (failed.load()) throw tracker_failed("k4abt_tracker_pop_result");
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
    const long delay_us = o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE ? std::max(0L, o.sync_delay_us) : 0L;
    f << "{\"sensor_id\": " << o.sensor_id << ", \"sync\": \"" << (o.playback.empty() ? sync_name(o.sync) : "none")
      << "\", \"sync_delay_us\": " << delay_us << ", \"captures\": " << c.captures << ", \"enqueued\": " << c.enqueued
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

}  // namespace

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
    std::fprintf(stderr, "mvmocap-sensor: sensor %d: device %s streaming to %s:%u (%s), %s\n", o.sensor_id,
                 opened.empty() ? std::to_string(o.device).c_str() : opened.c_str(), o.host.c_str(), o.port,
                 key.empty() ? "unsigned" : "signed", sync_said(o).c_str());
    if (o.sync == k4a::WIRED_SYNC_MODE_SUBORDINATE && o.sync_delay_us <= 0)
      std::fprintf(stderr, "mvmocap-sensor: warning: --sync subordinate with no delay: its depth laser fires with "
                           "the master's; give each subordinate --sync-delay-us 160 x its place in the chain\n");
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

}  // namespace mvmocap::sensor
