// mvmocap-server: the native UDP fusion server. See --help and docs/server.md.
#include <mvmocap/mvmocap.hpp>
#include <mvmocap/server.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

constexpr const char* kHelp = R"(usage: mvmocap-server [options]

Receives skeleton frames from sensor PCs over UDP (docs/protocol.md), brings them into the
world frame with the rig, groups the frames captured together, associates the bodies across
sensors, fuses them and sends the fused frames (sensor id 65535) to every --output.

options:
  --listen HOST:PORT        where sensors send to (default 0.0.0.0:9750; port 0: any free port)
  --rig FILE                sensor poses (mvmocap calibrate); without it every sensor's frame
                            is the world frame
  --profile FILE            the person's body profile (mvmocap profile); bone_length and
                            physical need it
  --method NAME             average, state, bone_length, physical, best_view, motion
                            (default state)
  --model NAME|FILE         skeleton model: kinect_v2 (default), azure_kinect or a JSON file
  --output udp://HOST:PORT  send fused frames there; repeatable
  --record FILE             append raw and fused frames to this recording
  --stats-interval SECONDS  print per-sensor statistics this often (default 0: only at exit)
  --stats-format text|json  statistics as text (default) or as JSON lines ("stats {...}")
  --sync-window MS          frames captured within this of each other are one frame (default 12)
  --max-wait MS             how long a frame waits for a late sensor (default 30)
  --sensor-timeout SECONDS  a silent sensor leaves fusion after this (default 1)
  --association-distance M  bodies closer than this are the same person (default 0.5)
  --max-sensors N           keep state for at most N sensors (default 64); datagrams of
                            further sensor ids are dropped and counted
  --spin                    poll without sleeping: the lowest latency (no wake-up delay of a
                            sleeping thread), at the cost of one busy core
  --config FILE             a JSON object with any of these options (keys as above without
                            the dashes, e.g. {"method": "physical", "output": ["udp://..."]});
                            flags given after it override it
  --version                 print the version
  -h, --help                this help

It prints "mvmocap-server: listening on HOST:PORT" once ready. SIGINT or SIGTERM stops it:
pending frames are fused, the recording is flushed and closed, the statistics printed.
)";

struct Usage : std::runtime_error {
  using std::runtime_error::runtime_error;
};

double number(const std::string& flag, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0') throw Usage(flag + ": '" + value + "' is not a number");
  return v;
}

struct Settings {
  mvmocap::ServerOptions options;
  std::string rig, profile, method = "state";
};

void apply(Settings& s, const std::string& key, const std::string& value) {
  auto& o = s.options;
  if (key == "listen") o.listen = value;
  else if (key == "rig") s.rig = value;
  else if (key == "profile") s.profile = value;
  else if (key == "method") s.method = value;
  else if (key == "model") o.model = value;
  else if (key == "output") o.outputs.push_back(value);
  else if (key == "record") o.record = value;
  else if (key == "stats-interval") o.stats_interval_s = number("--" + key, value);
  else if (key == "stats-format") {
    if (value != "text" && value != "json") throw Usage("--stats-format: '" + value + "' (text or json)");
    o.stats_json = value == "json";
  } else if (key == "sync-window") o.sync_window_ms = number("--" + key, value);
  else if (key == "max-wait") o.max_wait_ms = number("--" + key, value);
  else if (key == "sensor-timeout") o.sensor_timeout_s = number("--" + key, value);
  else if (key == "association-distance") o.association_distance_m = number("--" + key, value);
  else if (key == "max-sensors") o.max_sensors = static_cast<int>(number("--" + key, value));
  else if (key == "spin") {
    if (value != "true" && value != "false") throw Usage("spin: true or false");
    o.spin = value == "true";
  }
  else throw Usage("unknown option --" + key + " (see --help)");
}

void apply_config(Settings& s, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Usage("--config: cannot open '" + path + "'");
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.str());
  } catch (const std::exception& e) {
    throw Usage("--config '" + path + "': not valid JSON: " + e.what());
  }
  if (!doc.is_object()) throw Usage("--config '" + path + "': expected a JSON object");
  for (const auto& [raw_key, value] : doc.items()) {
    std::string key = raw_key;
    for (char& c : key)
      if (c == '_') c = '-';
    if (key == "config" || key == "help" || key == "version") throw Usage("--config: key '" + raw_key + "' is not allowed");
    const auto values = value.is_array() ? value : nlohmann::json::array({value});
    if (value.is_array() && key != "output") throw Usage("--config: only \"output\" may be a list");
    for (const auto& v : values) {
      if (!(v.is_string() || v.is_number() || v.is_boolean()))
        throw Usage("--config: \"" + raw_key + "\" must be a string, number or boolean");
      try {
        apply(s, key, v.is_string() ? v.get<std::string>() : v.dump());
      } catch (const Usage& e) {
        throw Usage("--config '" + path + "': " + e.what());
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  Settings s;
  try {
    bool outputs_flagged = false;
    for (int i = 1; i < argc; ++i) {
      std::string arg = argv[i];
      if (arg == "-h" || arg == "--help") {
        std::fputs(kHelp, stdout);
        return 0;
      }
      if (arg == "--version") {
        std::printf("mvmocap-server %s\n", mvmocap::kVersion);
        return 0;
      }
      if (arg.rfind("--", 0) != 0) throw Usage("unexpected argument '" + arg + "' (see --help)");
      if (arg == "--spin") {  // the one flag without a value
        s.options.spin = true;
        continue;
      }
      std::string key = arg.substr(2), value;
      const auto eq = key.find('=');
      if (eq != std::string::npos) {
        value = key.substr(eq + 1);
        key = key.substr(0, eq);
      } else {
        if (i + 1 >= argc) throw Usage("--" + key + " needs a value");
        value = argv[++i];
      }
      if (key == "config") {
        apply_config(s, value);
      } else if (key == "output") {  // flags replace the config file's outputs
        if (!outputs_flagged) s.options.outputs.clear();
        outputs_flagged = true;
        s.options.outputs.push_back(value);
      } else {
        apply(s, key, value);
      }
    }
    s.options.method = mvmocap::method_from_name(s.method);
    if (!s.rig.empty()) s.options.rig = mvmocap::Rig::load(s.rig);
    if (!s.profile.empty()) s.options.profile = mvmocap::BodyProfile::load(s.profile);
    if (mvmocap::method_needs_profile(s.options.method) && !s.options.profile)
      throw Usage("--method " + s.method + " needs --profile FILE (pre-measured bone lengths)");

    mvmocap::Server server(s.options);
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: poll() returns at once
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    std::signal(SIGPIPE, SIG_IGN);
    std::fprintf(stderr, "mvmocap-server: listening on %s (method %s%s%s)\n", server.address().c_str(), s.method.c_str(),
                 s.options.rig ? ", rig " : "", s.rig.c_str());
    std::fflush(stderr);
    server.run(g_stop);
    const mvmocap::ServerStats st = server.stats();
    if (s.options.stats_json) std::fprintf(stderr, "final %s\n", st.to_json().c_str());
    else std::fprintf(stderr, "mvmocap-server: stopped\n%s", st.to_text().c_str());
    return 0;
  } catch (const Usage& e) {
    std::fprintf(stderr, "mvmocap-server: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-server: %s\n", e.what());
    return 1;
  }
}
