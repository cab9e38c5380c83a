#pragma once
// A standing Kinect v2 skeleton (metres, +Y up, facing -Z, right side at +X) for the unit tests.
#include <mvmocap/profile.hpp>
#include <mvmocap/skeleton.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace mvmocap::test {

inline std::vector<double> standing(const SkeletonModel& m, double knee_flexion_deg = 0.0) {
  std::vector<double> p(static_cast<std::size_t>(m.num_joints()) * 3, 0.0);
  auto set = [&](const char* name, double x, double y, double z) {
    const int j = m.index(name);
    p[3 * j] = x;
    p[3 * j + 1] = y;
    p[3 * j + 2] = z;
  };
  set("SpineBase", 0, 0.95, 2.5);
  set("SpineMid", 0, 1.25, 2.5);
  set("SpineShoulder", 0, 1.50, 2.5);
  set("Neck", 0, 1.57, 2.5);
  set("Head", 0, 1.73, 2.5);
  for (double side : {-1.0, 1.0}) {
    const bool right = side > 0;
    set(right ? "ShoulderRight" : "ShoulderLeft", 0.18 * side, 1.45, 2.5);
    set(right ? "ElbowRight" : "ElbowLeft", 0.20 * side, 1.17, 2.5);
    set(right ? "WristRight" : "WristLeft", 0.21 * side, 0.92, 2.5);
    set(right ? "HandRight" : "HandLeft", 0.21 * side, 0.85, 2.5);
    set(right ? "HandTipRight" : "HandTipLeft", 0.21 * side, 0.77, 2.5);
    set(right ? "ThumbRight" : "ThumbLeft", 0.19 * side, 0.85, 2.46);
    set(right ? "HipRight" : "HipLeft", 0.09 * side, 0.90, 2.5);
    set(right ? "KneeRight" : "KneeLeft", 0.09 * side, 0.47, 2.5);
    // The shank turns about the body's lateral axis; positive flexion puts the ankle behind (+Z).
    // The foot turns with it (the ankle keeps its angle), pointing forwards (-Z).
    const double a = knee_flexion_deg * 3.14159265358979323846 / 180.0;
    const double ay = 0.47 - 0.40 * std::cos(a), az = 2.5 + 0.40 * std::sin(a);
    set(right ? "AnkleRight" : "AnkleLeft", 0.09 * side, ay, az);
    set(right ? "FootRight" : "FootLeft", 0.09 * side, ay - 0.05 * std::cos(a) - 0.10 * std::sin(a),
        az + 0.05 * std::sin(a) - 0.10 * std::cos(a));
  }
  return p;
}

/// What a Kinect seeing the back of the person in `p` reports: left and right swapped.
inline std::vector<double> mirrored(const SkeletonModel& m, const std::vector<double>& p) {
  std::vector<double> out(p.size());
  for (int j = 0; j < m.num_joints(); ++j) {
    std::string name = m.joint_names()[j];
    if (name.find("Left") != std::string::npos) name.replace(name.find("Left"), 4, "Right");
    else if (name.find("Right") != std::string::npos) name.replace(name.find("Right"), 5, "Left");
    const int k = m.index(name);
    for (int c = 0; c < 3; ++c) out[3 * j + c] = p[3 * k + c];
  }
  return out;
}

/// The exact profile of standing(): every bone at its length in that pose.
inline BodyProfile exact_profile(const SkeletonModel& m) {
  const std::vector<double> p = standing(m);
  std::vector<double> lengths(m.num_joints(), std::nan(""));
  for (const auto& [parent, child] : m.bones())
    lengths[child] = std::sqrt(std::pow(p[3 * child] - p[3 * parent], 2) + std::pow(p[3 * child + 1] - p[3 * parent + 1], 2) +
                               std::pow(p[3 * child + 2] - p[3 * parent + 2], 2));
  return BodyProfile(m, lengths);
}

/// F frames x K sensors of messy views of standing() (F x K x N x 3, F x K x N): knees bent
/// either way (past the range of motion too), 4 cm noise, bones stretched, joints Inferred or
/// NotTracked (their positions NaN), and skeletons without their torso frames.
struct MessyViews {
  std::vector<double> positions;
  std::vector<std::uint8_t> states;
};
inline MessyViews messy_views(const SkeletonModel& m, int frames, int sensors, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> knee(-60.0, 170.0), unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.04);
  MessyViews v;
  const int n = m.num_joints();
  for (int i = 0; i < frames * sensors; ++i) {
    std::vector<double> p = standing(m, knee(rng));
    for (double& x : p) x += noise(rng);
    const bool headless = unit(rng) < 0.1;  // no spine: the torso frames are invalid
    for (int j = 0; j < n; ++j) {
      const double r = unit(rng);
      std::uint8_t s = r < 0.1 ? 0 : r < 0.3 ? 1 : 2;
      if (headless && (m.joint_names()[j] == "SpineShoulder" || m.joint_names()[j] == "SpineMid")) s = 0;
      if (s == 0) p[3 * j] = p[3 * j + 1] = p[3 * j + 2] = std::numeric_limits<double>::quiet_NaN();
      v.states.push_back(s);
    }
    v.positions.insert(v.positions.end(), p.begin(), p.end());
  }
  return v;
}

/// Equal, or both NaN.
inline bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

}  // namespace mvmocap::test
