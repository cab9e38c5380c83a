#include "mvmocap/server_config.hpp"

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace mvmocap {
namespace {

double number(const std::string& key, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0') throw std::invalid_argument("--" + key + ": '" + value + "' is not a number");
  return v;
}

}  // namespace

void ServerSettings::apply(const std::string& key, const std::string& value) {
  auto& o = options;
  if (key == "listen") o.listen = value;
  else if (key == "rig") rig = value;
  else if (key == "profile") profile = value;
  else if (key == "keys") keys = value;
  else if (key == "method") method = value;
  else if (key == "model") o.model = value;
  else if (key == "output") o.outputs.push_back(value);
  else if (key == "raw-output") o.raw_outputs.push_back(value);
  else if (key == "record") o.record = value;
  else if (key == "stats-interval") o.stats_interval_s = number(key, value);
  else if (key == "stats-format") {
    if (value != "text" && value != "json") throw std::invalid_argument("--stats-format: '" + value + "' (text or json)");
    o.stats_json = value == "json";
  } else if (key == "sync-window") o.sync_window_ms = number(key, value);
  else if (key == "max-wait") o.max_wait_ms = number(key, value);
  else if (key == "sensor-timeout") o.sensor_timeout_s = number(key, value);
  else if (key == "association-distance") o.association_distance_m = number(key, value);
  else if (key == "max-sensors") {
    const double n = number(key, value);
    if (!(n >= 1 && n <= 65535 && n == static_cast<int>(n))) throw std::invalid_argument("--max-sensors: an integer 1..65535");
    o.max_sensors = static_cast<int>(n);
  } else if (key == "spin") {
    if (value != "true" && value != "false") throw std::invalid_argument("spin: true or false");
    o.spin = value == "true";
  } else
    throw std::invalid_argument("unknown option --" + key + " (see --help)");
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
    if (key == "config" || key == "help" || key == "version")
      throw std::invalid_argument(origin + ": key '" + raw_key + "' is not allowed");
    if (value.is_array() && key != "output" && key != "raw-output")
      throw std::invalid_argument(origin + ": only \"output\" and \"raw_output\" may be lists");
    const auto values = value.is_array() ? value : nlohmann::json::array({value});
    for (const auto& v : values) {
      if (!(v.is_string() || v.is_number() || v.is_boolean()))
        throw std::invalid_argument(origin + ": \"" + raw_key + "\" must be a string, number or boolean");
      try {
        apply(key, v.is_string() ? v.get<std::string>() : v.dump());
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(origin + ": " + e.what());
      }
    }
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
  if (method_needs_profile(o.method) && !o.profile)
    throw std::invalid_argument("--method " + method + " needs --profile FILE (pre-measured bone lengths)");
  return o;
}

}  // namespace mvmocap
