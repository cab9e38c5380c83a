#include <gtest/gtest.h>
#include <mvmocap/confidence.hpp>

#include <cmath>

#include "test_helpers.hpp"

using namespace mvmocap;

TEST(Confidence, KernelsAreDecreasingAndOneAtZero) {
  for (Kernel k : {Kernel::Inverse, Kernel::Cauchy, Kernel::Gaussian}) {
    EXPECT_DOUBLE_EQ(kernel_value(k, 0.0, 0.03), 1.0);
    EXPECT_GT(kernel_value(k, 0.01, 0.03), kernel_value(k, 0.02, 0.03));
  }
  EXPECT_DOUBLE_EQ(kernel_value(Kernel::Inverse, 0.03, 0.03), 0.5);
  EXPECT_DOUBLE_EQ(kernel_value(Kernel::Cauchy, 0.03, 0.03), 0.5);
  EXPECT_DOUBLE_EQ(kernel_value(Kernel::Gaussian, 0.03, 0.03), std::exp(-1.0));
  EXPECT_THROW(kernel_from_name("linear"), std::invalid_argument);
}

TEST(Confidence, StateTermUsesThePapersWeights) {
  const SkeletonModel m = kinect_v2();
  ConfidenceModel c(m, std::nullopt, {});
  std::vector<std::uint8_t> s(25, 2);
  s[3] = 1;
  s[4] = 0;
  std::vector<double> out(25);
  c.state_term(s.data(), out.data());
  EXPECT_DOUBLE_EQ(out[0], 0.7);
  EXPECT_DOUBLE_EQ(out[3], 0.3);
  EXPECT_DOUBLE_EQ(out[4], 0.0);
}

TEST(Confidence, BoneLengthTermPropagatesDownTheChain) {
  const SkeletonModel m = kinect_v2();
  std::vector<double> p = test::standing(m);
  // Stretch the right shin by exactly bone_scale (3 cm): own term at the ankle 1/(1+1) = 0.5.
  for (const char* name : {"AnkleRight", "FootRight"}) p[3 * m.index(name) + 1] -= 0.03;
  ConfidenceModel c(m, test::exact_profile(m), {});
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> out(25);
  c.bone_length_term(p.data(), s.data(), out.data());
  EXPECT_DOUBLE_EQ(out[m.index("KneeRight")], 1.0);
  EXPECT_NEAR(out[m.index("AnkleRight")], 0.5, 1e-12);
  EXPECT_NEAR(out[m.index("FootRight")], 0.5, 1e-12);  // its own bone is exact: the parent's 0.5 carries on
  // Now stretch the foot too, by 3 cm: 0.5 (parent) x 0.5 (own).
  p[3 * m.index("FootRight") + 1] -= 0.03 * 0.05 / std::hypot(0.05, 0.10) ;
  p[3 * m.index("FootRight") + 2] -= 0.03 * 0.10 / std::hypot(0.05, 0.10);
  c.bone_length_term(p.data(), s.data(), out.data());
  EXPECT_NEAR(out[m.index("FootRight")], 0.25, 1e-9);
  EXPECT_DOUBLE_EQ(out[m.index("AnkleLeft")], 1.0);
  // A NotTracked end gives its bone no evidence: term 1 (times the parent's).
  s[m.index("AnkleRight")] = 0;
  c.bone_length_term(p.data(), s.data(), out.data());
  EXPECT_DOUBLE_EQ(out[m.index("AnkleRight")], 1.0);
}

TEST(Confidence, JointAnglesOfAStandingAndABentKnee) {
  const SkeletonModel m = kinect_v2();
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> angles(m.angles().size());
  const int knee = m.angle_index("knee_right_flexion");
  for (double flex : {0.0, 30.0, 90.0, -40.0}) {
    const std::vector<double> p = test::standing(m, flex);
    joint_angles(m, p.data(), s.data(), angles.data());
    EXPECT_NEAR(angles[knee], flex, 1e-9) << flex;
    EXPECT_NEAR(angles[m.angle_index("knee_left_flexion")], flex, 1e-9) << flex;
    EXPECT_NEAR(angles[m.angle_index("hip_right_flexion")], 0.0, 1e-9);
  }
  s[m.index("AnkleRight")] = 0;
  joint_angles(m, test::standing(m).data(), s.data(), angles.data());
  EXPECT_TRUE(std::isnan(angles[knee]));
}

TEST(Confidence, HipAbductionIsTheThighOutOfTheSagittalPlaneWhateverTheFlexion) {
  const SkeletonModel m = kinect_v2();
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> angles(m.angles().size());
  const double deg = 3.14159265358979323846 / 180.0;
  for (double flex : {0.0, 60.0, 120.0})  // 120: the thigh above the horizontal, as in a crouch
    for (double ab : {0.0, 20.0, -15.0})
      for (const char* side : {"Right", "Left"}) {
        std::vector<double> p = test::standing(m);
        const double out = std::string(side) == "Right" ? 1.0 : -1.0;  // the body's right is +X, it faces -Z
        const int hip = m.index(std::string("Hip") + side), knee = m.index(std::string("Knee") + side);
        const double d[3] = {out * std::sin(ab * deg), -std::cos(ab * deg) * std::cos(flex * deg),
                             -std::cos(ab * deg) * std::sin(flex * deg)};
        for (int c = 0; c < 3; ++c) p[3 * knee + c] = p[3 * hip + c] + 0.43 * d[c];
        joint_angles(m, p.data(), s.data(), angles.data());
        const std::string lower = std::string(side) == "Right" ? "right" : "left";
        EXPECT_NEAR(angles[m.angle_index("hip_" + lower + "_abduction")], ab, 1e-9) << side << " " << flex << " " << ab;
        EXPECT_NEAR(angles[m.angle_index("hip_" + lower + "_flexion")], flex, 1e-9) << side << " " << flex << " " << ab;
      }
}

TEST(Confidence, RangeOfMotionTermInsideAndPastTheBounds) {
  const SkeletonModel m = kinect_v2();
  ConfidenceModel c(m, test::exact_profile(m), {});  // knee range [-10, 135], scales 10 deg, Cauchy
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> out(25);
  const int knee = m.index("KneeRight"), ankle = m.index("AnkleRight"), hip = m.index("HipRight");
  c.range_of_motion_term(test::standing(m, 60.0).data(), s.data(), out.data());
  EXPECT_DOUBLE_EQ(out[knee], 1.0);
  c.range_of_motion_term(test::standing(m, -30.0).data(), s.data(), out.data());
  EXPECT_NEAR(out[knee], 1.0 / (1.0 + 4.0), 1e-9);  // 20 deg past -10: 1/(1+(20/10)^2)
  EXPECT_NEAR(out[ankle], out[knee], 1e-12);          // propagated down the chain
  EXPECT_NEAR(out[hip], out[knee], 1e-12);            // from the hip, where the angle's joints begin (both legs bend)
  EXPECT_DOUBLE_EQ(out[m.index("SpineBase")], 1.0);
  ConfidenceOptions steep;
  steep.rom_scale_below_deg = 5.0;
  ConfidenceModel c2(m, test::exact_profile(m), steep);
  c2.range_of_motion_term(test::standing(m, -30.0).data(), s.data(), out.data());
  EXPECT_NEAR(out[knee], 1.0 / (1.0 + 16.0), 1e-9);  // the lower bound has its own constant
}

TEST(Confidence, AngleTermsAreEachAnglesOwnNotPropagated) {
  const SkeletonModel m = kinect_v2();
  ConfidenceModel c(m, test::exact_profile(m), {});
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> angles(m.angles().size());
  c.angle_terms(test::standing(m, -30.0).data(), s.data(), angles.data());  // both knees bent forwards
  for (std::size_t i = 0; i < angles.size(); ++i) {
    const std::string& name = m.angles()[i].name;
    if (name == "knee_right_flexion" || name == "knee_left_flexion") EXPECT_NEAR(angles[i], 1.0 / (1.0 + 4.0), 1e-9) << name;
    else EXPECT_DOUBLE_EQ(angles[i], 1.0) << name;  // the ankles keep their angle: not the knees' business
  }
  s[m.index("AnkleRight")] = 0;  // undefined: 1
  c.angle_terms(test::standing(m, -30.0).data(), s.data(), angles.data());
  EXPECT_DOUBLE_EQ(angles[m.angle_index("knee_right_flexion")], 1.0);
}

// What a Kinect reports of a person seen from behind: left and right swapped, which reverses the
// body frames, so that limbs bend the other way round: feet point backwards, elbows bend back.
TEST(Confidence, FeetPointingBackAndElbowsBentBackLoseTheirLimbs) {
  const SkeletonModel m = kinect_v2();
  ConfidenceModel c(m, test::exact_profile(m), {});
  std::vector<std::uint8_t> s(25, 2);
  std::vector<double> out(25);
  std::vector<double> p = test::standing(m);
  c.range_of_motion_term(p.data(), s.data(), out.data());
  for (int j = 0; j < 25; ++j) EXPECT_DOUBLE_EQ(out[j], 1.0) << m.joint_names()[j];
  const int knee = m.index("KneeRight"), ankle = m.index("AnkleRight"), foot = m.index("FootRight");
  p[3 * foot + 2] = p[3 * ankle + 2] + 0.10;  // the right foot points backwards (+Z): the ankle bent -63 deg
  c.range_of_motion_term(p.data(), s.data(), out.data());
  const double past = (30.0 + 63.43) / 10.0;  // past the ankle's lower bound of 30 deg
  EXPECT_NEAR(out[foot], 1.0 / (1.0 + past * past), 1e-3);
  EXPECT_NEAR(out[ankle], out[foot], 1e-12);
  EXPECT_NEAR(out[knee], out[foot], 1e-12);  // the angle's joints begin at the knee
  EXPECT_DOUBLE_EQ(out[m.index("HipRight")], 1.0);
  p = test::standing(m);
  const int shoulder = m.index("ShoulderLeft"), wrist = m.index("WristLeft");
  p[3 * wrist + 2] += 0.25;  // the left forearm bent backwards (+Z) at the elbow, by 45 deg
  c.range_of_motion_term(p.data(), s.data(), out.data());
  EXPECT_NEAR(out[shoulder], 1.0 / (1.0 + 3.5 * 3.5), 0.01);  // 35 deg past -10
  EXPECT_NEAR(out[m.index("HandLeft")], out[shoulder], 1e-12);
  EXPECT_DOUBLE_EQ(out[m.index("ShoulderRight")], 1.0);
  p[3 * wrist + 2] -= 0.50;  // now forwards: an ordinary flexion
  c.range_of_motion_term(p.data(), s.data(), out.data());
  EXPECT_DOUBLE_EQ(out[shoulder], 1.0);
}

TEST(Confidence, BadOptionsAreRejected) {
  ConfidenceOptions o;
  o.bone_scale = 0.0;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  o = {};
  o.state_weights[1] = -0.1;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  EXPECT_THROW(ConfidenceModel(kinect_v2(), BodyProfile(azure_kinect()), {}), std::invalid_argument);
}

TEST(Confidence, ManySkeletonsAtOnceEqualOneByOne) {
  // The batch kernels (vectorised across skeletons; run again with MVMOCAP_SIMD=baseline by
  // ctest) against the one-skeleton calls, on messy views of 3 sensors, with every kernel.
  const SkeletonModel m = kinect_v2();
  const int frames = 23, sensors = 3, n = 25;  // 23: not a multiple of any vector width
  const test::MessyViews v = test::messy_views(m, frames, sensors, 7);
  for (Kernel kernel : {Kernel::Inverse, Kernel::Cauchy, Kernel::Gaussian}) {
    ConfidenceOptions o;
    o.bone_kernel = o.rom_kernel = kernel;
    const ConfidenceModel c(m, test::exact_profile(m), o);
    for (bool physical : {false, true}) {
      std::vector<double> batch(v.states.size(), -1.0), one(n);
      int penalised = 0;
      for (int s = 0; s < sensors; ++s) {
        const std::size_t at = static_cast<std::size_t>(s) * n, stride = static_cast<std::size_t>(sensors) * n;
        if (physical) c.physical_terms(frames, stride, v.positions.data() + 3 * at, v.states.data() + at, batch.data() + at);
        else c.bone_length_terms(frames, stride, v.positions.data() + 3 * at, v.states.data() + at, batch.data() + at);
      }
      for (int i = 0; i < frames * sensors; ++i) {
        const double* p = v.positions.data() + 3 * static_cast<std::size_t>(i) * n;
        const std::uint8_t* st = v.states.data() + static_cast<std::size_t>(i) * n;
        if (physical) c.physical_term(p, st, one.data());
        else c.bone_length_term(p, st, one.data());
        for (int j = 0; j < n; ++j) {
          ASSERT_TRUE(test::same(batch[static_cast<std::size_t>(i) * n + j], one[j]))
              << "skeleton " << i << " joint " << m.joint_names()[j] << ": " << batch[static_cast<std::size_t>(i) * n + j]
              << " vs " << one[j];
          penalised += one[j] < 0.5;
        }
      }
      EXPECT_GT(penalised, frames * sensors);  // the views are messy enough to be weighed down
    }
  }
}
