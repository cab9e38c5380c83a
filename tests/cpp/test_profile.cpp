#include <gtest/gtest.h>
#include <mvmocap/error.hpp>
#include <mvmocap/profile.hpp>

#include <cmath>
#include <cstdio>
#include <random>

#include "test_helpers.hpp"

using namespace mvmocap;

namespace {

struct Frames {
  std::vector<double> positions;
  std::vector<std::uint8_t> states;
};

Frames noisy_frames(const SkeletonModel& m, int count, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  const std::vector<double> base = test::standing(m);
  Frames f;
  for (int i = 0; i < count; ++i)
    for (double v : base) f.positions.push_back(v + g(rng));
  f.states.assign(static_cast<std::size_t>(count) * m.num_joints(), 2);
  return f;
}

}  // namespace

TEST(Profile, MeasureUsesTheMedianOfTrackedFrames) {
  const SkeletonModel m = kinect_v2();
  Frames f = noisy_frames(m, 60, 0.0, 0);
  const int knee = m.index("KneeRight"), ankle = m.index("AnkleRight");
  // Ten frames with a wildly wrong ankle, all of them Inferred: they must not count.
  for (int i = 0; i < 10; ++i) {
    f.positions[(static_cast<std::size_t>(i) * 25 + ankle) * 3 + 1] -= 0.5;
    f.states[static_cast<std::size_t>(i) * 25 + ankle] = 1;
  }
  const BodyProfile p = BodyProfile::measure(m, f.positions.data(), f.states.data(), 60);
  EXPECT_NEAR(p.bone_lengths()[ankle], 0.40, 1e-12);
  EXPECT_NEAR(p.bone_lengths()[knee], 0.43, 1e-12);
  EXPECT_EQ(p.bone_frames()[ankle], 50);
  EXPECT_EQ(p.bone_frames()[knee], 60);
  EXPECT_TRUE(std::isnan(p.bone_lengths()[m.root()]));
}

TEST(Profile, MeasureIsRobustToOutlierFramesAndReportsSpread) {
  const SkeletonModel m = kinect_v2();
  Frames f = noisy_frames(m, 200, 0.005, 1);
  const int ankle = m.index("AnkleRight");
  for (int i = 0; i < 30; ++i) f.positions[(static_cast<std::size_t>(i) * 25 + ankle) * 3 + 1] -= 0.3;  // Tracked but wrong
  const BodyProfile p = BodyProfile::measure(m, f.positions.data(), f.states.data(), 200);
  EXPECT_NEAR(p.bone_lengths()[ankle], 0.40, 0.01);
  EXPECT_GT(p.bone_spread()[ankle], 0.0);
  EXPECT_LT(p.bone_spread()[ankle], 0.03);
}

TEST(Profile, TooFewTrackedFramesIsAnErrorNamingTheBone) {
  const SkeletonModel m = kinect_v2();
  Frames f = noisy_frames(m, 20, 0.0, 0);
  const int thumb = m.index("ThumbLeft");
  for (int i = 0; i < 15; ++i) f.states[static_cast<std::size_t>(i) * 25 + thumb] = 1;
  try {
    BodyProfile::measure(m, f.positions.data(), f.states.data(), 20);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("HandLeft-ThumbLeft (5)"), std::string::npos) << e.what();
  }
  MeasureOptions partial;
  partial.allow_partial = true;
  const BodyProfile p = BodyProfile::measure(m, f.positions.data(), f.states.data(), 20, partial);
  EXPECT_TRUE(std::isnan(p.bone_lengths()[thumb]));
  EXPECT_FALSE(std::isnan(p.bone_lengths()[m.index("HandLeft")]));
}

TEST(Profile, SaveAndLoadRoundTrip) {
  const SkeletonModel m = kinect_v2();
  Frames f = noisy_frames(m, 30, 0.01, 2);
  BodyProfile p = BodyProfile::measure(m, f.positions.data(), f.states.data(), 30);
  p.set_angle_range(m.angle_index("knee_right_flexion"), -5.0, 140.0);
  const std::string path = ::testing::TempDir() + "/profile.json";
  p.save(path);
  const BodyProfile q = BodyProfile::load(path);
  for (int j = 1; j < 25; ++j) EXPECT_DOUBLE_EQ(q.bone_lengths()[j], p.bone_lengths()[j]);
  EXPECT_EQ(q.bone_frames(), p.bone_frames());
  EXPECT_EQ(q.angle_min_deg(), p.angle_min_deg());
  EXPECT_EQ(q.angle_max_deg(), p.angle_max_deg());
  std::remove(path.c_str());
}

TEST(Profile, BadFilesAreClearErrors) {
  EXPECT_THROW(BodyProfile::load("/nonexistent/profile.json"), IoError);
  EXPECT_THROW(BodyProfile::from_json("{\"format\": \"mvmocap-body-profile\", \"version\": 1, \"model\": \"nope\"}"),
               std::invalid_argument);
  EXPECT_THROW(BodyProfile::from_json(R"({"format": "mvmocap-body-profile", "version": 1, "model": "kinect_v2",
                                          "bones": {"KneeRight": {"length_m": -1}}})"),
               std::invalid_argument);
  EXPECT_THROW(BodyProfile::from_json(R"({"format": "mvmocap-body-profile", "version": 1, "model": "kinect_v2",
                                          "range_of_motion": {"knee_right_flexion": {"min_deg": 10, "max_deg": 0}}})"),
               std::invalid_argument);
}

TEST(Profile, FromViewsPoolsTheSensorsStillFramesAndFallsBackToTheMirrorBone) {
  const SkeletonModel m = kinect_v2();
  const BodyProfile exact = test::exact_profile(m);
  const int n = m.num_joints(), frames = 40, sensors = 2;
  const int ankle = m.index("AnkleRight"), knee = m.index("KneeRight");
  // Two sensors, each in its own frame (sensor 1 shifted 2 m): the person stands still for the
  // first 20 frames, then moves 10 cm a frame with the right shin stretched 10 cm.
  std::vector<double> p;
  std::vector<std::uint8_t> s(static_cast<std::size_t>(frames) * sensors * n, 2);
  const std::vector<double> base = test::standing(m);
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < sensors; ++k)
      for (int j = 0; j < n; ++j)
        for (int c = 0; c < 3; ++c) {
          double v = base[3 * j + c] + (c == 0 ? 2.0 * k : 0.0);
          if (f >= 20 && c == 2) v += 0.1 * (f - 19);
          if (f >= 20 && c == 1 && (j == ankle || j == m.index("FootRight"))) v -= 0.1;
          p.push_back(v);
        }
  const BodyProfile still = BodyProfile::from_views(m, p.data(), s.data(), frames, sensors);
  EXPECT_NEAR(still.bone_lengths()[ankle], exact.bone_lengths()[ankle], 1e-9);  // the moving frames left out
  EXPECT_EQ(still.bone_frames()[ankle], 19 * sensors);                          // frames 1..19 of both sensors
  // The right knee never Tracked: its bones take the left knee's lengths.
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < sensors; ++k) s[(static_cast<std::size_t>(f) * sensors + k) * n + knee] = 1;
  const BodyProfile mirrored = BodyProfile::from_views(m, p.data(), s.data(), frames, sensors);
  EXPECT_NEAR(mirrored.bone_lengths()[knee], exact.bone_lengths()[m.index("KneeLeft")], 1e-9);
  EXPECT_EQ(mirrored.bone_frames()[knee], 0);
  // The spine's bones have no counterpart: too few frames is an error naming the option.
  for (std::size_t i = 0; i < s.size(); i += n) s[i + m.index("SpineMid")] = 1;
  try {
    BodyProfile::from_views(m, p.data(), s.data(), frames, sensors);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("SpineBase-SpineMid"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("allow_partial"), std::string::npos) << e.what();
  }
  MeasureOptions partial;
  partial.allow_partial = true;
  EXPECT_TRUE(std::isnan(BodyProfile::from_views(m, p.data(), s.data(), frames, sensors, partial).bone_lengths()[m.index("SpineMid")]));
}
