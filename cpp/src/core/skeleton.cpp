#include "mvmocap/skeleton.hpp"

#include <algorithm>
#include <cctype>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "file_io.hpp"
#include "mvmocap/error.hpp"

namespace mvmocap {
namespace detail {
// Generated from cpp/models/*.json (cmake/EmbedModels.cmake).
std::vector<std::string> builtin_model_names();
const char* builtin_model_json(std::string_view name);
}

namespace {

using nlohmann::json;

std::string normalised(std::string_view name) {
  std::string out;
  for (char ch : name) {
    if (ch == '_' || ch == '-' || ch == ' ') continue;
    out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
  }
  return out;
}

[[noreturn]] void bad_model(const std::string& what) {
  throw std::invalid_argument("skeleton model: " + what);
}

const json& member(const json& object, const char* key, const std::string& where) {
  if (!object.is_object() || !object.contains(key)) bad_model(where + " has no \"" + key + "\"");
  return object.at(key);
}

std::string string_member(const json& object, const char* key, const std::string& where) {
  const json& value = member(object, key, where);
  if (!value.is_string()) bad_model(where + ": \"" + key + "\" must be a string");
  return value.get<std::string>();
}

int find_exact(const std::vector<std::string>& names, const std::string& name, const std::string& where) {
  auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) bad_model(where + " names unknown joint \"" + name + "\"");
  return static_cast<int>(it - names.begin());
}

std::pair<int, int> joint_pair(const json& value, const std::vector<std::string>& names, const std::string& where) {
  if (!value.is_array() || value.size() != 2 || !value[0].is_string() || !value[1].is_string())
    bad_model(where + " must be a pair of joint names");
  return {find_exact(names, value[0].get<std::string>(), where),
          find_exact(names, value[1].get<std::string>(), where)};
}

const char* kind_name(AngleKind kind) {
  switch (kind) {
    case AngleKind::Hinge: return "hinge";
    case AngleKind::SignedHinge: return "signed_hinge";
    case AngleKind::Elevation: return "elevation";
    case AngleKind::Inclination: return "inclination";
  }
  return "?";
}

const char* axis_name(FrameAxis axis) {
  switch (axis) {
    case FrameAxis::Up: return "up";
    case FrameAxis::Right: return "right";
    case FrameAxis::Forward: return "forward";
  }
  return "?";
}

}  // namespace

SkeletonModel SkeletonModel::from_json(const std::string& text) try {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    bad_model(std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object()) bad_model("the document must be a JSON object");
  if (doc.value("format", std::string()) != "mvmocap-skeleton")
    bad_model("\"format\" must be \"mvmocap-skeleton\"");
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<long long>() != 1)
    bad_model("unsupported \"version\" (this build reads version 1)");

  SkeletonModel m;
  m.name_ = string_member(doc, "name", "the model");
  if (m.name_.empty()) bad_model("\"name\" is empty");
  m.description_ = doc.value("description", std::string());

  const json& joints = member(doc, "joints", "the model");
  if (!joints.is_array() || joints.empty()) bad_model("\"joints\" must be a non-empty array");
  if (joints.size() > 256) bad_model("at most 256 joints are supported");
  std::vector<std::string> parent_names;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const std::string where = "joint " + std::to_string(i);
    std::string name = string_member(joints[i], "name", where);
    if (name.empty()) bad_model(where + " has an empty name");
    for (const auto& existing : m.joint_names_)
      if (normalised(existing) == normalised(name)) bad_model("joint name \"" + name + "\" is not unique");
    m.joint_names_.push_back(name);
    const json& parent = member(joints[i], "parent", where);
    if (parent.is_null()) {
      parent_names.emplace_back();
    } else if (parent.is_string()) {
      parent_names.push_back(parent.get<std::string>());
    } else {
      bad_model(where + ": \"parent\" must be a joint name or null");
    }
  }
  const int n = static_cast<int>(m.joint_names_.size());
  m.parents_.assign(n, -1);
  for (int j = 0; j < n; ++j) {
    if (parent_names[j].empty()) {
      if (m.root_ >= 0) bad_model("more than one root joint (\"" + m.joint_names_[m.root_] + "\", \"" +
                                  m.joint_names_[j] + "\")");
      m.root_ = j;
    } else {
      m.parents_[j] = find_exact(m.joint_names_, parent_names[j], "joint \"" + m.joint_names_[j] + "\"");
    }
  }
  if (m.root_ < 0) bad_model("no root joint (one joint must have \"parent\": null)");
  // Topological order by breadth-first search from the root; a joint not reached is in a cycle.
  m.order_.push_back(m.root_);
  for (std::size_t head = 0; head < m.order_.size(); ++head)
    for (int j = 0; j < n; ++j)
      if (m.parents_[j] == m.order_[head]) m.order_.push_back(j);
  if (static_cast<int>(m.order_.size()) != n) bad_model("the parent links contain a cycle");

  if (doc.contains("frames")) {
    const json& frames = doc["frames"];
    if (!frames.is_object()) bad_model("\"frames\" must be an object");
    for (auto it = frames.begin(); it != frames.end(); ++it) {
      const std::string where = "frame \"" + it.key() + "\"";
      BodyFrameDef f;
      f.name = it.key();
      std::tie(f.up_from, f.up_to) = joint_pair(member(it.value(), "up", where), m.joint_names_, where + " up");
      std::tie(f.right_from, f.right_to) =
          joint_pair(member(it.value(), "right", where), m.joint_names_, where + " right");
      m.frames_.push_back(f);
    }
  }
  if (doc.contains("angles")) {
    const json& angles = doc["angles"];
    if (!angles.is_array()) bad_model("\"angles\" must be an array");
    for (std::size_t i = 0; i < angles.size(); ++i) {
      const json& a = angles[i];
      JointAngleDef d;
      d.name = string_member(a, "name", "angle " + std::to_string(i));
      const std::string where = "angle \"" + d.name + "\"";
      for (const auto& other : m.angles_)
        if (other.name == d.name) bad_model(where + " is defined twice");
      d.joint = find_exact(m.joint_names_, string_member(a, "joint", where), where);
      const std::string kind = string_member(a, "kind", where);
      if (kind == "hinge") d.kind = AngleKind::Hinge;
      else if (kind == "signed_hinge") d.kind = AngleKind::SignedHinge;
      else if (kind == "elevation") d.kind = AngleKind::Elevation;
      else if (kind == "inclination") d.kind = AngleKind::Inclination;
      else bad_model(where + ": unknown kind \"" + kind + "\" (hinge, signed_hinge, elevation, inclination)");
      const json& js = member(a, "joints", where);
      const std::size_t want = d.kind == AngleKind::Elevation || d.kind == AngleKind::Inclination ? 2 : 3;
      if (!js.is_array() || js.size() != want)
        bad_model(where + ": \"joints\" must list " + std::to_string(want) + " joints for kind " + kind);
      std::vector<int> idx;
      for (const auto& j : js) {
        if (!j.is_string()) bad_model(where + ": \"joints\" must be names");
        idx.push_back(find_exact(m.joint_names_, j.get<std::string>(), where));
      }
      d.a = idx[0];
      d.b = idx[1];
      d.c = want == 3 ? idx[2] : -1;
      if (d.kind != AngleKind::Hinge) {
        const std::string frame = string_member(a, "frame", where);
        auto f = std::find_if(m.frames_.begin(), m.frames_.end(), [&](const BodyFrameDef& x) { return x.name == frame; });
        if (f == m.frames_.end()) bad_model(where + " names unknown frame \"" + frame + "\"");
        d.frame = static_cast<int>(f - m.frames_.begin());
        const std::string axis = string_member(a, "axis", where);
        if (axis == "up") d.axis = FrameAxis::Up;
        else if (axis == "right") d.axis = FrameAxis::Right;
        else if (axis == "forward") d.axis = FrameAxis::Forward;
        else bad_model(where + ": unknown axis \"" + axis + "\" (up, right, forward)");
        if (d.kind == AngleKind::Elevation && d.axis == FrameAxis::Up)
          bad_model(where + ": an elevation is measured against up, its axis must be right or forward");
        const json& sign = member(a, "sign", where);
        if (!sign.is_number() || (sign.get<double>() != 1.0 && sign.get<double>() != -1.0))
          bad_model(where + ": \"sign\" must be 1 or -1");
        d.sign = sign.get<double>();
      }
      const json& range = member(a, "range_deg", where);
      if (!range.is_array() || range.size() != 2 || !range[0].is_number() || !range[1].is_number())
        bad_model(where + ": \"range_deg\" must be [min, max]");
      d.default_min_deg = range[0].get<double>();
      d.default_max_deg = range[1].get<double>();
      if (!(d.default_min_deg <= d.default_max_deg) || d.default_min_deg < -360 || d.default_max_deg > 360)
        bad_model(where + ": \"range_deg\" must satisfy -360 <= min <= max <= 360");
      m.angles_.push_back(d);
    }
  }
  return m;
} catch (const json::exception& e) {
  bad_model(std::string("a value of the wrong kind: ") + e.what());
}

SkeletonModel SkeletonModel::load(const std::string& path) {
  const std::string text = detail::read_text_file(path, "skeleton model file");
  try {
    return from_json(text);
  } catch (const std::invalid_argument& e) {
    throw IoError("'" + path + "': " + e.what());
  }
}

SkeletonModel SkeletonModel::builtin(std::string_view name) {
  // Parsed once per process; C++11 guarantees thread-safe initialisation of this static.
  static const std::map<std::string, SkeletonModel, std::less<>> models = [] {
    std::map<std::string, SkeletonModel, std::less<>> m;
    for (const auto& n : detail::builtin_model_names()) m.emplace(n, from_json(detail::builtin_model_json(n)));
    return m;
  }();
  if (const auto it = models.find(name); it != models.end()) return it->second;
  std::string known;
  for (const auto& n : builtin_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown built-in skeleton model '" + std::string(name) + "' (known: " + known + ")");
}

std::vector<std::string> SkeletonModel::builtin_names() { return detail::builtin_model_names(); }

SkeletonModel SkeletonModel::named(const std::string& name_or_path) {
  const auto names = builtin_names();
  if (std::find(names.begin(), names.end(), name_or_path) != names.end()) return builtin(name_or_path);
  return load(name_or_path);
}

std::string SkeletonModel::to_json() const {
  json doc;
  doc["format"] = "mvmocap-skeleton";
  doc["version"] = 1;
  doc["name"] = name_;
  if (!description_.empty()) doc["description"] = description_;
  json joints = json::array();
  for (int j = 0; j < num_joints(); ++j)
    joints.push_back({{"name", joint_names_[j]},
                      {"parent", parents_[j] < 0 ? json(nullptr) : json(joint_names_[parents_[j]])}});
  doc["joints"] = joints;
  json frames = json::object();
  for (const auto& f : frames_)
    frames[f.name] = {{"up", {joint_names_[f.up_from], joint_names_[f.up_to]}},
                      {"right", {joint_names_[f.right_from], joint_names_[f.right_to]}}};
  doc["frames"] = frames;
  json angles = json::array();
  for (const auto& a : angles_) {
    json entry = {{"name", a.name}, {"joint", joint_names_[a.joint]}, {"kind", kind_name(a.kind)}};
    json js = {joint_names_[a.a], joint_names_[a.b]};
    if (a.c >= 0) js.push_back(joint_names_[a.c]);
    entry["joints"] = js;
    if (a.frame >= 0) {
      entry["frame"] = frames_[a.frame].name;
      entry["axis"] = axis_name(a.axis);
      entry["sign"] = static_cast<int>(a.sign);
    }
    entry["range_deg"] = {a.default_min_deg, a.default_max_deg};
    angles.push_back(entry);
  }
  doc["angles"] = angles;
  return doc.dump(2);
}

std::vector<std::pair<int, int>> SkeletonModel::bones() const {
  std::vector<std::pair<int, int>> out;
  for (int j = 0; j < num_joints(); ++j)
    if (parents_[j] >= 0) out.emplace_back(parents_[j], j);
  return out;
}

std::vector<int> SkeletonModel::mirror_joints() const {
  const int n = num_joints();
  std::vector<int> out(n);
  for (int j = 0; j < n; ++j) {
    out[j] = j;
    const std::string& name = joint_names_[j];
    std::string other = name;
    for (auto [a, b] : {std::pair<std::string_view, std::string_view>{"Left", "Right"}, {"Right", "Left"},
                        {"LEFT", "RIGHT"}, {"RIGHT", "LEFT"}}) {
      const auto at = name.find(a);
      if (at == std::string::npos) continue;
      other = name.substr(0, at) + std::string(b) + name.substr(at + a.size());
      break;
    }
    for (int k = 0; k < n; ++k)
      if (joint_names_[k] == other) out[j] = k;
  }
  return out;
}

int SkeletonModel::index(std::string_view joint_name) const {
  const std::string key = normalised(joint_name);
  for (int j = 0; j < num_joints(); ++j)
    if (normalised(joint_names_[j]) == key) return j;
  throw std::invalid_argument("unknown joint '" + std::string(joint_name) + "' in skeleton model '" + name_ + "'");
}

int SkeletonModel::angle_index(std::string_view angle_name) const {
  for (std::size_t i = 0; i < angles_.size(); ++i)
    if (angles_[i].name == angle_name) return static_cast<int>(i);
  throw std::invalid_argument("unknown angle '" + std::string(angle_name) + "' in skeleton model '" + name_ + "'");
}

std::vector<int> joint_mapping(const SkeletonModel& from, const SkeletonModel& to) {
  // One place of the body under two names: Kinect v2's spine joints and Azure Kinect's.
  static const std::pair<const char*, const char*> kAliases[] = {
      {"SpineBase", "PELVIS"}, {"SpineMid", "SPINE_NAVEL"}, {"SpineShoulder", "SPINE_CHEST"}};
  std::map<std::string, int> by_name;
  for (int j = 0; j < from.num_joints(); ++j) by_name.emplace(normalised(from.joint_names()[j]), j);
  std::vector<int> out(static_cast<std::size_t>(to.num_joints()), -1);
  for (int n = 0; n < to.num_joints(); ++n) {
    const std::string name = normalised(to.joint_names()[n]);
    auto it = by_name.find(name);
    for (const auto& [a, b] : kAliases) {
      if (it != by_name.end()) break;
      if (name == normalised(a)) it = by_name.find(normalised(b));
      else if (name == normalised(b)) it = by_name.find(normalised(a));
    }
    if (it != by_name.end()) out[static_cast<std::size_t>(n)] = it->second;
  }
  return out;
}

SkeletonModel kinect_v2() { return SkeletonModel::builtin("kinect_v2"); }
SkeletonModel azure_kinect() { return SkeletonModel::builtin("azure_kinect"); }

}  // namespace mvmocap
