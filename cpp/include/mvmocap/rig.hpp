#pragma once
// A rig: the sensors and their poses in the world frame (T_world_sensor), as a small JSON file.
#include <map>
#include <string>

#include "mvmocap/geometry.hpp"

namespace mvmocap {

class Rig {
 public:
  /// "reference": the world is the reference sensor's camera space; "floor": Y up, origin on the floor.
  std::string world = "reference";
  int reference = -1;  ///< the reference sensor's id, -1 when unknown
  std::map<int, Transform> sensors;  ///< sensor id -> T_world_sensor
  /// Optional, per sensor: the source address its datagrams must come from, "IP" or "IP:PORT"
  /// (a server drops and counts datagrams of that sensor id from anywhere else).
  std::map<int, std::string> sources;
  /// Optional, per sensor: its skeleton model, a built-in name ("kinect_v2", "azure_kinect") or a
  /// model file (load() resolves a relative path against the rig's folder). A sensor without one
  /// sends the server's model; with one, its frames are mapped into the server's model by joint
  /// names (joint_mapping).
  std::map<int, std::string> models;
  /// Optional, per sensor: how it was calibrated, the text of a JSON object (in the file, the
  /// object itself), e.g. {"method": "skeletons+icp", "fitness": 0.93, ...}; see docs/calibration.md.
  std::map<int, std::string> calibrations;

  /// nullptr when the sensor is not in the rig.
  const Transform* pose(int sensor_id) const;
  std::string to_json() const;
  /// Written atomically (temporary file + rename): an existing rig is never left half-written.
  void save(const std::string& path) const;
  /// IoError naming the file and what is wrong (bad JSON, missing keys, a matrix that is not rigid).
  static Rig from_json(const std::string& text, const std::string& origin = "rig");
  /// Reads a rig file; a sensor's relative model path is taken from the rig's folder.
  static Rig load(const std::string& path);
};

}  // namespace mvmocap
