#include "mvmocap/profile.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "file_io.hpp"
#include "mvmocap/error.hpp"

namespace mvmocap {
namespace {

using nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double median(std::vector<double>& values) {
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  double m = values[mid];
  if (values.size() % 2 == 0) m = 0.5 * (m + *std::max_element(values.begin(), values.begin() + mid));
  return m;
}

[[noreturn]] void bad_profile(const std::string& what) { throw std::invalid_argument("body profile: " + what); }

}  // namespace

BodyProfile::BodyProfile(SkeletonModel model)
    : model_(std::make_shared<const SkeletonModel>(std::move(model))),
      bone_lengths_(model_->num_joints(), kNaN),
      bone_spread_(model_->num_joints(), kNaN),
      bone_frames_(model_->num_joints(), 0) {
  for (const auto& a : model_->angles()) {
    angle_min_deg_.push_back(a.default_min_deg);
    angle_max_deg_.push_back(a.default_max_deg);
  }
}

BodyProfile::BodyProfile(SkeletonModel model, const std::vector<double>& bone_lengths)
    : BodyProfile(std::move(model)) {
  if (static_cast<int>(bone_lengths.size()) != model_->num_joints())
    bad_profile("bone_lengths has " + std::to_string(bone_lengths.size()) + " values, the model has " +
                std::to_string(model_->num_joints()) + " joints");
  for (int j = 0; j < model_->num_joints(); ++j)
    if (j != model_->root() && !std::isnan(bone_lengths[j])) set_bone_length(j, bone_lengths[j]);
}

void BodyProfile::set_bone_length(int joint, double length_m) {
  if (joint < 0 || joint >= model_->num_joints()) bad_profile("joint index " + std::to_string(joint) + " out of range");
  if (joint == model_->root()) bad_profile("the root joint has no bone");
  if (!(std::isfinite(length_m) && length_m > 0.0))
    bad_profile("bone length of " + model_->joint_names()[joint] + " must be a positive finite number of metres");
  bone_lengths_[joint] = length_m;
}

void BodyProfile::set_angle_range(int angle, double min_deg, double max_deg) {
  if (angle < 0 || angle >= static_cast<int>(angle_min_deg_.size()))
    bad_profile("angle index " + std::to_string(angle) + " out of range");
  if (!(std::isfinite(min_deg) && std::isfinite(max_deg) && min_deg <= max_deg && min_deg >= -360 && max_deg <= 360))
    bad_profile("range of " + model_->angles()[angle].name + " must satisfy -360 <= min <= max <= 360 degrees");
  angle_min_deg_[angle] = min_deg;
  angle_max_deg_[angle] = max_deg;
}

BodyProfile BodyProfile::measure(const SkeletonModel& model, const double* positions, const std::uint8_t* states,
                                 int num_frames, const MeasureOptions& options) {
  if (num_frames < 1) bad_profile("measure needs at least one frame");
  if (options.min_frames < 1) bad_profile("min_frames must be >= 1");
  const int n = model.num_joints();
  BodyProfile profile(model);
  std::vector<std::string> short_bones;
  std::vector<double> lengths;
  const auto tracked = static_cast<std::uint8_t>(TrackingState::Tracked);
  for (const auto& [parent, child] : model.bones()) {
    lengths.clear();
    for (int f = 0; f < num_frames; ++f) {
      const std::uint8_t* s = states + static_cast<std::size_t>(f) * n;
      if (s[parent] != tracked || s[child] != tracked) continue;
      const double* p = positions + static_cast<std::size_t>(f) * n * 3;
      const double dx = p[3 * child] - p[3 * parent], dy = p[3 * child + 1] - p[3 * parent + 1],
                   dz = p[3 * child + 2] - p[3 * parent + 2];
      const double l = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (!std::isfinite(l))
        bad_profile("frame " + std::to_string(f) + ": a Tracked joint of bone " + model.joint_names()[parent] + "-" +
                    model.joint_names()[child] + " has a NaN or inf position");
      lengths.push_back(l);
    }
    if (static_cast<int>(lengths.size()) < options.min_frames) {
      short_bones.push_back(model.joint_names()[parent] + "-" + model.joint_names()[child] + " (" +
                            std::to_string(lengths.size()) + ")");
      continue;
    }
    const double med = median(lengths);
    std::vector<double> dev(lengths.size());
    for (std::size_t i = 0; i < lengths.size(); ++i) dev[i] = std::abs(lengths[i] - med);
    const double mad = median(dev);
    if (!(med > 0.0)) {
      short_bones.push_back(model.joint_names()[parent] + "-" + model.joint_names()[child] + " (zero length)");
      continue;
    }
    profile.bone_lengths_[child] = med;
    profile.bone_spread_[child] = 1.4826 * mad;
    profile.bone_frames_[child] = static_cast<int>(lengths.size());
  }
  if (!short_bones.empty() && !options.allow_partial) {
    std::string list;
    for (const auto& b : short_bones) list += (list.empty() ? "" : ", ") + b;
    bad_profile("too few frames with both joints Tracked (need " + std::to_string(options.min_frames) +
                ") for bones: " + list + "; allow_partial (mvmocap profile --partial) leaves them unknown");
  }
  return profile;
}

BodyProfile BodyProfile::from_views(const SkeletonModel& model, const double* positions, const std::uint8_t* states,
                                    int num_frames, int num_sensors, const MeasureOptions& options) {
  if (num_frames < 1 || num_sensors < 1) bad_profile("from_views needs at least one frame of one sensor");
  if (!(std::isfinite(options.still_speed_m_s) && options.still_speed_m_s > 0.0 && std::isfinite(options.frame_rate_hz) &&
        options.frame_rate_hz > 0.0))
    bad_profile("still_speed_m_s and frame_rate_hz must be finite and > 0");
  const int n = model.num_joints();
  const std::size_t view = static_cast<std::size_t>(n);
  const auto tracked = static_cast<std::uint8_t>(TrackingState::Tracked);
  // Every (frame, sensor) view as one frame of measure(); the still ones apart.
  std::vector<double> all_p, still_p;
  std::vector<std::uint8_t> all_s, still_s;
  const double still_step = options.still_speed_m_s / options.frame_rate_hz;
  std::vector<double> moved;
  for (int f = 0; f < num_frames; ++f)
    for (int k = 0; k < num_sensors; ++k) {
      const std::size_t at = (static_cast<std::size_t>(f) * num_sensors + k) * view;
      const double* p = positions + 3 * at;
      const std::uint8_t* s = states + at;
      all_p.insert(all_p.end(), p, p + 3 * view);
      all_s.insert(all_s.end(), s, s + view);
      if (f == 0) continue;
      const std::size_t before = at - static_cast<std::size_t>(num_sensors) * view;
      moved.clear();
      for (int j = 0; j < n; ++j)
        if (s[j] == tracked && states[before + j] == tracked) {
          const double* q = positions + 3 * (before + j);
          moved.push_back(std::hypot(p[3 * j] - q[0], p[3 * j + 1] - q[1], p[3 * j + 2] - q[2]));
        }
      if (moved.size() >= 5 && median(moved) < still_step) {
        still_p.insert(still_p.end(), p, p + 3 * view);
        still_s.insert(still_s.end(), s, s + view);
      }
    }
  MeasureOptions partial = options;
  partial.allow_partial = true;
  BodyProfile profile = still_s.empty() ? BodyProfile(model)
                                        : measure(model, still_p.data(), still_s.data(),
                                                  static_cast<int>(still_s.size() / view), partial);
  const BodyProfile every = measure(model, all_p.data(), all_s.data(), static_cast<int>(all_s.size() / view), partial);
  const std::vector<int> mirror = model.mirror_joints();
  const auto& names = model.joint_names();
  std::vector<std::string> short_bones;
  for (const auto& [parent, child] : model.bones())
    if (!std::isfinite(profile.bone_lengths_[child]) && std::isfinite(every.bone_lengths_[child])) {
      profile.bone_lengths_[child] = every.bone_lengths_[child];
      profile.bone_spread_[child] = every.bone_spread_[child];
      profile.bone_frames_[child] = every.bone_frames_[child];
    }
  for (const auto& [parent, child] : model.bones()) {
    if (std::isfinite(profile.bone_lengths_[child])) continue;
    const int m = mirror[child];
    if (m != child && profile.bone_frames_[m] > 0 && mirror[parent] == model.parents()[m]) {
      profile.bone_lengths_[child] = profile.bone_lengths_[m];
      profile.bone_spread_[child] = profile.bone_spread_[m];
      continue;
    }
    short_bones.push_back(names[parent] + "-" + names[child]);
  }
  if (!short_bones.empty() && !options.allow_partial) {
    std::string list;
    for (const auto& b : short_bones) list += (list.empty() ? "" : ", ") + b;
    bad_profile("too few frames with both joints Tracked (need " + std::to_string(options.min_frames) +
                "), nor a measured left/right counterpart, for bones: " + list +
                "; allow_partial (mvmocap profile --partial) leaves them unknown");
  }
  return profile;
}

std::string BodyProfile::to_json() const {
  json doc;
  doc["format"] = "mvmocap-body-profile";
  doc["version"] = 1;
  doc["model"] = model_->name();
  json bones = json::object();
  for (const auto& [parent, child] : model_->bones()) {
    json b = {{"parent", model_->joint_names()[parent]}};
    b["length_m"] = std::isnan(bone_lengths_[child]) ? json(nullptr) : json(bone_lengths_[child]);
    b["spread_m"] = std::isnan(bone_spread_[child]) ? json(nullptr) : json(bone_spread_[child]);
    b["frames"] = bone_frames_[child];
    bones[model_->joint_names()[child]] = b;
  }
  doc["bones"] = bones;
  json angles = json::object();
  for (std::size_t i = 0; i < angle_min_deg_.size(); ++i)
    angles[model_->angles()[i].name] = {{"min_deg", angle_min_deg_[i]}, {"max_deg", angle_max_deg_[i]}};
  doc["range_of_motion"] = angles;
  return doc.dump(2) + "\n";
}

void BodyProfile::save(const std::string& path) const { detail::write_file_atomic(path, to_json(), "body profile"); }

BodyProfile BodyProfile::from_json(const std::string& text, const SkeletonModel* model) try {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    bad_profile(std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || doc.value("format", std::string()) != "mvmocap-body-profile")
    bad_profile("\"format\" must be \"mvmocap-body-profile\"");
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<long long>() != 1)
    bad_profile("unsupported \"version\" (this build reads version 1)");
  if (!doc.contains("model") || !doc["model"].is_string()) bad_profile("\"model\" must name the skeleton model");
  const std::string model_name = doc["model"].get<std::string>();
  BodyProfile profile = model ? BodyProfile(*model) : BodyProfile(SkeletonModel::builtin(model_name));
  if (profile.model().name() != model_name)
    bad_profile("the file is for skeleton model '" + model_name + "', not '" + profile.model().name() + "'");
  const SkeletonModel& m = profile.model();
  if (doc.contains("bones")) {
    if (!doc["bones"].is_object()) bad_profile("\"bones\" must be an object keyed by joint name");
    for (auto it = doc["bones"].begin(); it != doc["bones"].end(); ++it) {
      const int j = m.index(it.key());
      const json& b = it.value();
      if (!b.is_object()) bad_profile("bone \"" + it.key() + "\" must be an object");
      if (b.contains("length_m") && !b["length_m"].is_null()) {
        if (!b["length_m"].is_number()) bad_profile("bone \"" + it.key() + "\": length_m must be a number or null");
        profile.set_bone_length(j, b["length_m"].get<double>());
      }
      if (b.contains("spread_m") && b["spread_m"].is_number()) profile.bone_spread_[j] = b["spread_m"].get<double>();
      if (b.contains("frames") && b["frames"].is_number_integer()) profile.bone_frames_[j] = b["frames"].get<int>();
    }
  }
  if (doc.contains("range_of_motion")) {
    if (!doc["range_of_motion"].is_object()) bad_profile("\"range_of_motion\" must be an object keyed by angle name");
    for (auto it = doc["range_of_motion"].begin(); it != doc["range_of_motion"].end(); ++it) {
      const int a = m.angle_index(it.key());
      const json& r = it.value();
      if (!r.is_object() || !r.contains("min_deg") || !r.contains("max_deg") || !r["min_deg"].is_number() ||
          !r["max_deg"].is_number())
        bad_profile("range \"" + it.key() + "\" must have numeric min_deg and max_deg");
      profile.set_angle_range(a, r["min_deg"].get<double>(), r["max_deg"].get<double>());
    }
  }
  return profile;
} catch (const json::exception& e) {
  bad_profile(std::string("a value of the wrong kind: ") + e.what());
}

BodyProfile BodyProfile::load(const std::string& path, const SkeletonModel* model) {
  const std::string text = detail::read_text_file(path, "body profile");
  try {
    return from_json(text, model);
  } catch (const std::invalid_argument& e) {
    throw IoError("'" + path + "': " + e.what());
  }
}

}  // namespace mvmocap
