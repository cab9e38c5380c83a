// The server's options, defined once: each one's name, value, help, how it is applied and how its
// current value reads. --help, --config files and mm.Server's arguments all come from this table.
#include "mvmocap/server_config.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "file_io.hpp"

namespace mvmocap {
namespace {

double number(const std::string& key, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0') throw std::invalid_argument("--" + key + ": '" + value + "' is not a number");
  return v;
}

std::string text_of(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string joined(const std::vector<std::string>& list) {
  std::string out;
  for (const auto& s : list) out += (out.empty() ? "" : ", ") + s;
  return out;
}

ServerOption option(std::string name, std::string metavar, std::string help, bool repeatable = false) {
  return {std::move(name), std::move(metavar), std::move(help), repeatable, ""};
}

struct Entry {
  ServerOption info;
  void (*apply)(ServerSettings&, const std::string& key, const std::string& value);
  std::string (*get)(const ServerSettings&);
  void (*clear)(ServerSettings&) = nullptr;  // a repeatable option's list emptied
};

const std::vector<Entry>& table() {
  using S = ServerSettings;
  using K = const std::string&;
  static const std::vector<Entry> entries = {
      {option("listen", "HOST:PORT", "where sensors send to (port 0: any free port)"),
       [](S& s, K, K v) { s.options.listen = v; }, [](const S& s) { return s.options.listen; }},
      {option("rig", "FILE",
        "sensor poses (mvmocap calibrate); without it every sensor's frame is the world frame. With a rig only "
        "its sensors are fused (from their \"source\" addresses where it gives them); others are counted"),
       [](S& s, K, K v) { s.rig = v; }, [](const S& s) { return s.rig; }},
      {option("keys", "FILE",
        "per-sensor HMAC-SHA256 keys, one line \"<sensor id> <key hex>\" (mvmocap keys makes one): only "
        "signed, fresh datagrams of sensors with a key are fused. Without it anyone may send"),
       [](S& s, K, K v) { s.keys = v; }, [](const S& s) { return s.keys; }},
      {option("profile", "FILE",
        "the person's body profile (mvmocap profile). Without it one is learned from the fused frames in which one "
        "person is seen; bone_length, physical, robust and --rigid fuse as state until it is steady"),
       [](S& s, K, K v) { s.profile = v; }, [](const S& s) { return s.profile; }},
      {option("save-profile", "FILE", "write the profile learned online here once it is steady"),
       [](S& s, K, K v) { s.options.save_profile = v; }, [](const S& s) { return s.options.save_profile; }},
      {option("method", "NAME", "the fusion method: " + joined(method_names())),
       [](S& s, K, K v) { s.method = v; }, [](const S& s) { return s.method; }},
      {option("rigid", "",
        "bone-consistent output: each fused frame given the profile's bone lengths, the less confident joint of a "
        "bone moved the more (with the profile given or learned)"),
       [](S& s, K, K v) {
         if (v != "true" && v != "false") throw std::invalid_argument("rigid: true or false");
         s.options.fuser.rigid = v == "true";
       },
       [](const S& s) { return std::string(s.options.fuser.rigid ? "true" : ""); }},
      {option("model", "NAME|FILE", "skeleton model: " + joined(SkeletonModel::builtin_names()) + " or a JSON file"),
       [](S& s, K, K v) { s.options.model = v; }, [](const S& s) { return s.options.model; }},
      {option("output", "udp://HOST:PORT", "send fused frames there", true),
       [](S& s, K, K v) { s.options.outputs.push_back(v); }, [](const S& s) { return joined(s.options.outputs); },
       [](S& s) { s.options.outputs.clear(); }},
      {option("raw-output", "udp://HOST:PORT",
        "send every accepted sensor datagram there as it came (for a live viewer: mvmocap view --listen)", true),
       [](S& s, K, K v) { s.options.raw_outputs.push_back(v); },
       [](const S& s) { return joined(s.options.raw_outputs); }, [](S& s) { s.options.raw_outputs.clear(); }},
      {option("record", "FILE", "append raw and fused frames to this recording"),
       [](S& s, K, K v) { s.options.record = v; }, [](const S& s) { return s.options.record; }},
      {option("stats-interval", "SECONDS", "print per-sensor statistics this often (0: only at exit)"),
       [](S& s, K k, K v) { s.options.stats_interval_s = number(k, v); },
       [](const S& s) { return text_of(s.options.stats_interval_s); }},
      {option("stats-format", "text|json", "statistics as text or as JSON lines (\"stats {...}\")"),
       [](S& s, K, K v) {
         if (v != "text" && v != "json") throw std::invalid_argument("--stats-format: '" + v + "' (text or json)");
         s.options.stats_json = v == "json";
       },
       [](const S& s) { return std::string(s.options.stats_json ? "json" : "text"); }},
      {option("fuse-at", "instants|groups",
        "instants: one fused frame per output instant, each sensor's bodies interpolated to it (free-running sensors); "
        "groups: the frames captured within --sync-window of each other fused together (wired-synchronised sensors)"),
       [](S& s, K, K v) {
         if (v != "instants" && v != "groups") throw std::invalid_argument("--fuse-at: '" + v + "' (instants or groups)");
         s.options.fuse_at = v == "instants" ? ServerOptions::FuseAt::Instants : ServerOptions::FuseAt::Groups;
       },
       [](const S& s) { return std::string(s.options.fuse_at == ServerOptions::FuseAt::Instants ? "instants" : "groups"); }},
      {option("rate", "HZ", "instants: output rate (0: the fastest sensor's, measured from its frames, at most 60)"),
       [](S& s, K k, K v) { s.options.rate_hz = number(k, v); },
       [](const S& s) { return text_of(s.options.rate_hz); }},
      {option("latency", "auto|MS",
        "instants: auto: each instant is fused once every sensor's frame after it has come (or is overdue: its "
        "measured delay + one frame + 5 ms); MS: this long after it, later frames left out (0: predicted to the present)"),
       [](S& s, K k, K v) { s.options.latency_ms = v == "auto" ? ServerOptions::kLatencyAuto : number(k, v); },
       [](const S& s) {
         return s.options.latency_ms == ServerOptions::kLatencyAuto ? std::string("auto") : text_of(s.options.latency_ms);
       }},
      {option("sync-window", "MS", "groups: frames captured within this of each other are one frame"),
       [](S& s, K k, K v) { s.options.sync_window_ms = number(k, v); },
       [](const S& s) { return text_of(s.options.sync_window_ms); }},
      {option("max-wait", "MS", "how long a frame waits for a late sensor"),
       [](S& s, K k, K v) { s.options.max_wait_ms = number(k, v); },
       [](const S& s) { return text_of(s.options.max_wait_ms); }},
      {option("sensor-timeout", "SECONDS", "a silent sensor leaves fusion after this"),
       [](S& s, K k, K v) { s.options.sensor_timeout_s = number(k, v); },
       [](const S& s) { return text_of(s.options.sensor_timeout_s); }},
      {option("association-distance", "M", "bodies closer than this are the same person"),
       [](S& s, K k, K v) { s.options.association_distance_m = number(k, v); },
       [](const S& s) { return text_of(s.options.association_distance_m); }},
      {option("max-sensors", "N", "keep state for at most N sensors; datagrams of further sensor ids are dropped and counted"),
       [](S& s, K k, K v) {
         const double n = number(k, v);
         if (!(n >= 1 && n <= 65535 && n == static_cast<int>(n)))
           throw std::invalid_argument("--max-sensors: an integer 1..65535");
         s.options.max_sensors = static_cast<int>(n);
       },
       [](const S& s) { return std::to_string(s.options.max_sensors); }},
      {option("spin", "",
        "poll without sleeping: the lowest latency (no wake-up delay of a sleeping thread), at the cost of one busy core"),
       [](S& s, K, K v) {
         if (v != "true" && v != "false") throw std::invalid_argument("spin: true or false");
         s.options.spin = v == "true";
       },
       [](const S& s) { return std::string(s.options.spin ? "true" : ""); }},
  };
  return entries;
}

const Entry* find(const std::string& key) {
  for (const Entry& e : table())
    if (e.info.name == key) return &e;
  return nullptr;
}

}  // namespace

const std::vector<ServerOption>& server_options() {
  static const std::vector<ServerOption> options = [] {
    const ServerSettings defaults;
    std::vector<ServerOption> out;
    for (const Entry& e : table()) {
      out.push_back(e.info);
      out.back().default_value = e.get(defaults);
    }
    return out;
  }();
  return options;
}

std::string server_options_help() {
  constexpr std::size_t kColumn = 28, kWidth = 98;
  std::string out;
  for (const ServerOption& o : server_options()) {
    std::string flag = "  --" + o.name + (o.metavar.empty() ? "" : " " + o.metavar);
    std::string text = o.help;
    if (!o.default_value.empty()) text += " (default " + o.default_value + ")";
    if (o.repeatable) text += "; repeatable";
    // The flag, then the text wrapped in its column (on the next line when the flag is too long).
    std::string line = flag.size() + 2 > kColumn ? flag + "\n" + std::string(kColumn, ' ') : flag + std::string(kColumn - flag.size(), ' ');
    std::size_t width = line.size() - line.rfind('\n') - 1;
    std::size_t pos = 0;
    while (pos < text.size()) {
      std::size_t end = text.find(' ', pos);
      if (end == std::string::npos) end = text.size();
      const std::string word = text.substr(pos, end - pos);
      if (width + word.size() > kWidth && width > kColumn) {
        line.pop_back();  // the space after the last word
        line += "\n" + std::string(kColumn, ' ');
        width = kColumn;
      }
      line += word + " ";
      width += word.size() + 1;
      pos = end + 1;
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    out += line + "\n";
  }
  return out;
}

void ServerSettings::apply(const std::string& key, const std::string& value) {
  const Entry* e = find(key);
  if (!e) throw std::invalid_argument("unknown option --" + key + " (see --help)");
  e->apply(*this, key, value);
}

void ServerSettings::apply_config(const std::string& text, const std::string& origin) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw std::invalid_argument(origin + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object()) throw std::invalid_argument(origin + ": expected a JSON object");
  for (const auto& [raw_key, value] : doc.items()) {
    std::string key = raw_key;
    for (char& c : key)
      if (c == '_') c = '-';
    const Entry* e = find(key);
    if (!e) throw std::invalid_argument(origin + ": key '" + raw_key + "' is not an option (see --help)");
    if (value.is_array() && !e->info.repeatable)
      throw std::invalid_argument(origin + ": \"" + raw_key + "\" may not be a list (only repeatable options may)");
    const auto values = value.is_array() ? value : nlohmann::json::array({value});
    for (const auto& v : values) {
      if (!(v.is_string() || v.is_number() || v.is_boolean()))
        throw std::invalid_argument(origin + ": \"" + raw_key + "\" must be a string, number or boolean");
      try {
        apply(key, v.is_string() ? v.get<std::string>() : v.dump());
      } catch (const std::invalid_argument& ex) {
        throw std::invalid_argument(origin + ": " + ex.what());
      }
    }
  }
}

void ServerSettings::apply_arguments(const std::vector<std::pair<std::string, std::string>>& options) {
  std::vector<std::string> replaced;  // the repeatable options given here: theirs replace a config file's lists
  for (const auto& [key, value] : options) {
    if (key == "config") {
      apply_config(detail::read_text_file(value, "server config"), "--config '" + value + "'");
      continue;
    }
    const Entry* e = find(key);
    if (e && e->clear && std::find(replaced.begin(), replaced.end(), key) == replaced.end()) {
      e->clear(*this);
      replaced.push_back(key);
    }
    apply(key, value);
  }
}

ServerOptions ServerSettings::resolve() const {
  ServerOptions o = options;
  o.method = method_from_name(method);
  if (!rig.empty()) o.rig = Rig::load(rig);
  if (!profile.empty()) o.profile = BodyProfile::load(profile);
  if (!keys.empty()) {
    o.keys = load_key_file(keys);
    if (o.keys.empty()) throw std::invalid_argument("--keys '" + keys + "': no keys in the file");
  }
  return o;
}

}  // namespace mvmocap
