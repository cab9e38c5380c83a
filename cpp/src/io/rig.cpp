#include "mvmocap/rig.hpp"

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "file_io.hpp"
#include "mvmocap/error.hpp"
#include "mvmocap/skeleton.hpp"

namespace mvmocap {

using json = nlohmann::json;

const Transform* Rig::pose(int sensor_id) const {
  const auto it = sensors.find(sensor_id);
  return it == sensors.end() ? nullptr : &it->second;
}

std::string Rig::to_json() const {
  // Written by hand so that each matrix row stays on one line.
  auto number = [](double v) { return json(v).dump(); };
  std::string out = "{\n  \"format\": \"mvmocap-rig\",\n  \"version\": 1,\n  \"world\": " + json(world).dump() +
                    ",\n  \"reference\": " + std::to_string(reference) + ",\n  \"sensors\": [";
  bool first = true;
  for (const auto& [id, t] : sensors) {
    const Eigen::Matrix4d m = t.matrix();
    const auto source = sources.find(id);
    out += std::string(first ? "" : ",") + "\n    {\"id\": " + std::to_string(id) + ", \"rms\": " + number(t.rms()) +
           (source != sources.end() ? ", \"source\": " + json(source->second).dump() : std::string()) +
           (models.count(id) ? ", \"model\": " + json(models.at(id)).dump() : std::string()) +
           (calibrations.count(id) ? ", \"calibration\": " + json::parse(calibrations.at(id)).dump() : std::string()) +
           ", \"T_world_sensor\": [";
    for (int r = 0; r < 4; ++r) {
      out += std::string(r ? ",\n" : "\n") + "      [";
      for (int c = 0; c < 4; ++c) out += (c ? ", " : "") + number(m(r, c));
      out += "]";
    }
    out += "]}";
    first = false;
  }
  return out + "\n  ]\n}\n";
}

void Rig::save(const std::string& path) const { detail::write_file_atomic(path, to_json(), "rig"); }

Rig Rig::from_json(const std::string& text, const std::string& origin) try {
  auto bad = [&](const std::string& what) -> IoError { return IoError(origin + ": " + what); };
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    throw bad(std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || doc.value("format", "") != "mvmocap-rig")
    throw bad("not an mvmocap rig (expected \"format\": \"mvmocap-rig\")");
  // Checked as an integer first: a float such as 5e65 must not be converted to int (undefined).
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<long long>() != 1)
    throw bad("unsupported rig version (this build reads version 1)");
  Rig rig;
  rig.world = doc.value("world", "reference");
  if (rig.world != "reference" && rig.world != "floor") throw bad("world must be \"reference\" or \"floor\"");
  if (doc.contains("reference") && !doc["reference"].is_number_integer()) throw bad("reference must be a sensor id");
  rig.reference = doc.value("reference", -1);
  if (!doc.contains("sensors") || !doc["sensors"].is_array() || doc["sensors"].empty())
    throw bad("\"sensors\" must be a non-empty list");
  for (std::size_t i = 0; i < doc["sensors"].size(); ++i) {
    const json& s = doc["sensors"][i];
    const std::string at = "sensors[" + std::to_string(i) + "]";
    if (!s.is_object() || !s.contains("id") || !s["id"].is_number_integer() || s["id"].get<long long>() < 0 ||
        s["id"].get<long long>() > 65534)
      throw bad(at + ": \"id\" must be an integer sensor id 0..65534");
    const int id = s["id"].get<int>();
    if (rig.sensors.count(id)) throw bad(at + ": sensor " + std::to_string(id) + " appears twice");
    const json& m = s.value("T_world_sensor", json());
    Eigen::Matrix4d matrix;
    bool ok = m.is_array() && m.size() == 4;
    for (int r = 0; ok && r < 4; ++r) {
      ok = m[r].is_array() && m[r].size() == 4;
      for (int c = 0; ok && c < 4; ++c) {
        ok = m[r][c].is_number();
        if (ok) matrix(r, c) = m[r][c].get<double>();
      }
    }
    if (!ok) throw bad(at + ": \"T_world_sensor\" must be a 4x4 matrix of numbers");
    try {
      const Transform t = Transform::from_matrix(matrix);
      rig.sensors[id] = Transform(t.rotation(), t.translation(), s.value("rms", 0.0));
    } catch (const std::invalid_argument& e) {
      throw bad(at + ": " + e.what());
    }
    if (s.contains("source")) {
      if (!s["source"].is_string() || s["source"].get<std::string>().empty())
        throw bad(at + ": \"source\" must be an address string, \"IP\" or \"IP:PORT\"");
      rig.sources[id] = s["source"].get<std::string>();
    }
    if (s.contains("model")) {
      if (!s["model"].is_string() || s["model"].get<std::string>().empty())
        throw bad(at + ": \"model\" must be a skeleton model's name (\"kinect_v2\", \"azure_kinect\") or file");
      rig.models[id] = s["model"].get<std::string>();
    }
    if (s.contains("calibration")) {
      if (!s["calibration"].is_object()) throw bad(at + ": \"calibration\" must be an object (how the sensor was calibrated)");
      rig.calibrations[id] = s["calibration"].dump();
    }
  }
  if (rig.reference >= 0 && !rig.sensors.count(rig.reference))
    throw bad("reference sensor " + std::to_string(rig.reference) + " is not among the sensors");
  return rig;
} catch (const json::exception& e) {
  throw IoError(origin + ": a value of the wrong kind: " + e.what());
}

Rig Rig::load(const std::string& path) {
  Rig rig = from_json(detail::read_text_file(path, "rig"), "'" + path + "'");
  const auto builtin = SkeletonModel::builtin_names();
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  for (auto& [id, model] : rig.models)
    if (std::find(builtin.begin(), builtin.end(), model) == builtin.end() && std::filesystem::path(model).is_relative())
      model = (folder / model).string();
  return rig;
}

}  // namespace mvmocap
