// The server's options checked, and its statistics as text and JSON.
#include "mvmocap/server_options.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace mvmocap {

void ServerOptions::validate() const {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) throw std::invalid_argument(std::string(name) + " must be finite and > 0");
  };
  positive(sync_window_ms, "sync_window_ms");
  positive(max_wait_ms, "max_wait_ms");
  if (!(std::isfinite(rate_hz) && rate_hz >= 0.0 && rate_hz <= 1000.0))
    throw std::invalid_argument("rate must be 0 (the fastest sensor's) or up to 1000 Hz");
  if (!(latency_ms == kLatencyAuto || (std::isfinite(latency_ms) && latency_ms >= 0.0 && latency_ms <= 1000.0)))
    throw std::invalid_argument("latency must be auto or 0..1000 ms");
  positive(sensor_timeout_s, "sensor_timeout");
  positive(association_distance_m, "association_distance");
  positive(offset_window_s, "offset_window");
  if (max_sensors < 1 || max_sensors > 65535) throw std::invalid_argument("max_sensors must be 1..65535");
  if (!(std::isfinite(stats_interval_s) && stats_interval_s >= 0.0))
    throw std::invalid_argument("stats_interval must be finite and >= 0");
  if (profile && !save_profile.empty())
    throw std::invalid_argument("save_profile: only a profile learned online is saved; the server has --profile");
}

std::string ServerStats::to_json() const {
  nlohmann::json doc;
  doc["fused_frames"] = fused_frames;
  doc["fused_bodies"] = fused_bodies;
  doc["malformed_unattributed"] = malformed_unattributed;
  doc["over_sensor_limit"] = over_sensor_limit;
  doc["unknown_sensor"] = unknown_sensor;
  doc["recording"] = {{"bytes", recorded_bytes}, {"error", recording_error}};
  doc["latency_us"] = {{"p50", latency_p50_us}, {"p99", latency_p99_us}, {"max", latency_max_us}};
  doc["profile"] = {{"state", profile}, {"bones_steady", profile_bones_steady}};
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : sensors)
    list.push_back({{"id", s.sensor_id}, {"live", s.live}, {"received", s.received}, {"malformed", s.malformed},
                    {"duplicate", s.duplicate}, {"out_of_order", s.out_of_order}, {"late", s.late},
                    {"rejected", s.rejected}, {"unauthenticated", s.unauthenticated}, {"forged", s.forged},
                    {"replayed", s.replayed}, {"wrong_source", s.wrong_source}, {"dropouts", s.dropouts},
                    {"buffered", s.buffered},
                    {"clock_offset_us", s.clock_offset_us}, {"protocol_version", s.protocol_version},
                    {"latency_p50_us", s.latency_p50_us}, {"latency_p99_us", s.latency_p99_us},
                    {"drift_ppm", s.drift_ppm}, {"clock_steps", s.clock_steps}, {"clock_suspect", s.clock_suspect}});
  doc["sensors"] = list;
  return doc.dump();
}

ServerStats ServerStats::from_json(const std::string& text) {
  try {
    const nlohmann::json doc = nlohmann::json::parse(text);
    ServerStats st;
    st.fused_frames = doc.at("fused_frames").get<std::uint64_t>();
    st.fused_bodies = doc.at("fused_bodies").get<std::uint64_t>();
    st.malformed_unattributed = doc.at("malformed_unattributed").get<std::uint64_t>();
    st.over_sensor_limit = doc.at("over_sensor_limit").get<std::uint64_t>();
    st.unknown_sensor = doc.at("unknown_sensor").get<std::uint64_t>();
    st.recorded_bytes = doc.at("recording").at("bytes").get<std::uint64_t>();
    st.recording_error = doc.at("recording").at("error").get<std::string>();
    st.latency_p50_us = doc.at("latency_us").at("p50").get<double>();
    st.latency_p99_us = doc.at("latency_us").at("p99").get<double>();
    st.latency_max_us = doc.at("latency_us").at("max").get<double>();
    st.profile = doc.at("profile").at("state").get<std::string>();
    st.profile_bones_steady = doc.at("profile").at("bones_steady").get<int>();
    for (const auto& s : doc.at("sensors")) {
      SensorStats x;
      x.sensor_id = s.at("id").get<int>();
      x.live = s.at("live").get<bool>();
      for (auto [name, field] : {std::pair{"received", &x.received}, {"malformed", &x.malformed},
                                 {"duplicate", &x.duplicate}, {"out_of_order", &x.out_of_order}, {"late", &x.late},
                                 {"rejected", &x.rejected}, {"unauthenticated", &x.unauthenticated},
                                 {"forged", &x.forged}, {"replayed", &x.replayed}, {"wrong_source", &x.wrong_source},
                                 {"dropouts", &x.dropouts}, {"buffered", &x.buffered}})
        *field = s.at(name).get<std::uint64_t>();
      x.clock_offset_us = s.at("clock_offset_us").get<std::int64_t>();
      x.protocol_version = s.value("protocol_version", 0);  // absent from older servers' lines
      x.latency_p50_us = s.value("latency_p50_us", -1.0);
      x.latency_p99_us = s.value("latency_p99_us", -1.0);
      x.drift_ppm = s.value("drift_ppm", 0.0);
      x.clock_steps = s.value("clock_steps", std::uint64_t{0});
      x.clock_suspect = s.value("clock_suspect", std::uint64_t{0});
      st.sensors.push_back(x);
    }
    return st;
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("server statistics: not the JSON of ServerStats::to_json: ") + e.what());
  }
}

std::string ServerStats::to_text() const {
  char line[512];
  std::snprintf(line, sizeof line,
                "fused %llu frames (%llu bodies), latency p50 %.0f us p99 %.0f us, unattributed bad %llu, "
                "unknown sensor %llu, over the sensor limit %llu\n",
                static_cast<unsigned long long>(fused_frames), static_cast<unsigned long long>(fused_bodies),
                latency_p50_us, latency_p99_us, static_cast<unsigned long long>(malformed_unattributed),
                static_cast<unsigned long long>(unknown_sensor), static_cast<unsigned long long>(over_sensor_limit));
  std::string out = line;
  if (profile != "given") out += "  profile: " + profile + " (" + std::to_string(profile_bones_steady) + " bones steady)\n";
  if (!recording_error.empty()) out += "  recording stopped: " + recording_error + "\n";
  for (const auto& s : sensors) {
    std::snprintf(line, sizeof line,
                  "  sensor %5d %-4s received %llu malformed %llu duplicate %llu out-of-order %llu late %llu "
                  "rejected %llu unauthenticated %llu forged %llu replayed %llu wrong-source %llu dropouts %llu "
                  "offset %+.3f s",
                  s.sensor_id, s.live ? "live" : "gone", static_cast<unsigned long long>(s.received),
                  static_cast<unsigned long long>(s.malformed), static_cast<unsigned long long>(s.duplicate),
                  static_cast<unsigned long long>(s.out_of_order), static_cast<unsigned long long>(s.late),
                  static_cast<unsigned long long>(s.rejected), static_cast<unsigned long long>(s.unauthenticated),
                  static_cast<unsigned long long>(s.forged), static_cast<unsigned long long>(s.replayed),
                  static_cast<unsigned long long>(s.wrong_source), static_cast<unsigned long long>(s.dropouts),
                  s.clock_offset_us * 1e-6);
    out += line;
    if (s.latency_p50_us >= 0)
      std::snprintf(line, sizeof line, " latency p50 %.1f ms p99 %.1f ms", s.latency_p50_us * 1e-3, s.latency_p99_us * 1e-3);
    else
      std::snprintf(line, sizeof line, " latency unknown (protocol v%d)", s.protocol_version);
    out += line;
    std::snprintf(line, sizeof line, " drift %+.1f ppm clock-steps %llu clock-suspect %llu\n", s.drift_ppm,
                  static_cast<unsigned long long>(s.clock_steps), static_cast<unsigned long long>(s.clock_suspect));
    out += line;
  }
  return out;
}

}  // namespace mvmocap
