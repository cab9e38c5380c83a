#include <gtest/gtest.h>
#include <mvmocap/fusion.hpp>

#include <cmath>

#include "test_helpers.hpp"

using namespace mvmocap;

namespace {

struct Views {
  std::vector<double> positions;
  std::vector<std::uint8_t> states;
  int sensors = 0;
  void add(const std::vector<double>& p, std::uint8_t state = 2) {
    positions.insert(positions.end(), p.begin(), p.end());
    states.insert(states.end(), p.size() / 3, state);
    ++sensors;
  }
  SensorSkeletons input() const { return {positions.data(), states.data(), nullptr, sensors}; }
};

}  // namespace

TEST(Fusion, Equation2ByHand) {
  const SkeletonModel m = kinect_v2();
  Views v;
  std::vector<double> a(75, 0.0), b(75, 0.0);
  for (int i = 0; i < 75; ++i) {
    a[i] = 1.0;
    b[i] = 2.0;
  }
  v.add(a);
  v.add(b);
  v.states[25 + 3] = 1;  // sensor 1 infers joint 3
  v.states[4] = 0;       // sensor 0 lost joint 4
  v.states[25 + 5] = 0;  // both lost joint 5
  v.states[5] = 0;
  v.positions[3 * 5] = std::nan("");  // a NotTracked joint's position is never read
  Fuser f(m, std::nullopt, FusionMethod::State);
  const FusedSkeleton out = f.fuse(v.input());
  EXPECT_DOUBLE_EQ(out.positions[0], 1.5);                          // 0.7 and 0.7
  EXPECT_DOUBLE_EQ(out.positions[3 * 3], (0.7 * 1.0 + 0.3 * 2.0) / 1.0);  // Tracked 0.7, Inferred 0.3
  EXPECT_DOUBLE_EQ(out.weights[3], 0.7);
  EXPECT_DOUBLE_EQ(out.weights[25 + 3], 0.3);
  EXPECT_DOUBLE_EQ(out.positions[3 * 4], 2.0);
  EXPECT_EQ(out.states[4], 2);
  EXPECT_TRUE(std::isnan(out.positions[3 * 5]));  // nobody sees it: NotTracked, not invented
  EXPECT_EQ(out.states[5], 0);
  EXPECT_EQ(out.weights[5], 0.0);
  EXPECT_EQ(out.weights[25 + 5], 0.0);
  // The fused joint's confidence: sum_k w_kn c_kn.
  EXPECT_DOUBLE_EQ(out.confidence[0], 0.7);
  EXPECT_DOUBLE_EQ(out.confidence[3], 0.7 * 0.7 + 0.3 * 0.3);
  EXPECT_DOUBLE_EQ(out.confidence[4], 0.7);
  EXPECT_EQ(out.confidence[5], 0.0);
  // 'average' ignores the states' weights but not NotTracked.
  Fuser avg(m, std::nullopt, FusionMethod::Average);
  EXPECT_DOUBLE_EQ(avg.fuse(v.input()).positions[3 * 3], 1.5);
}

TEST(Fusion, OutputStateIsTheBestContributingState) {
  const SkeletonModel m = kinect_v2();
  Views v;
  v.add(test::standing(m), 1);
  v.add(test::standing(m), 1);
  v.states[25] = 2;
  Fuser f(m, std::nullopt, FusionMethod::State);
  const FusedSkeleton out = f.fuse(v.input());
  EXPECT_EQ(out.states[0], 2);
  EXPECT_EQ(out.states[1], 1);
}

TEST(Fusion, StretchedShinLosesWeightUnderBoneLength) {
  const SkeletonModel m = kinect_v2();
  Views v;
  v.add(test::standing(m));
  std::vector<double> bad = test::standing(m);
  for (const char* name : {"AnkleRight", "FootRight"}) bad[3 * m.index(name) + 1] -= 0.10;
  v.add(bad);
  Fuser state(m, std::nullopt, FusionMethod::State);
  Fuser bone(m, test::exact_profile(m), FusionMethod::BoneLength);
  const FusedSkeleton s = state.fuse(v.input()), b = bone.fuse(v.input());
  for (const char* name : {"AnkleRight", "FootRight"}) {
    const int j = m.index(name);
    EXPECT_DOUBLE_EQ(s.weights[25 + j], 0.5);
    EXPECT_LT(b.weights[25 + j], 0.15) << name;
  }
  const int knee = m.index("KneeRight");
  EXPECT_DOUBLE_EQ(b.weights[25 + knee], 0.5);
}

TEST(Fusion, KneeBentTheImpossibleWayLosesWeightUnderPhysical) {
  const SkeletonModel m = kinect_v2();
  Views v;
  v.add(test::standing(m, 20.0));
  v.add(test::standing(m, -40.0));  // same bone lengths, knee bent forwards
  Fuser bone(m, test::exact_profile(m), FusionMethod::BoneLength);
  Fuser phys(m, test::exact_profile(m), FusionMethod::Physical);
  const FusedSkeleton b = bone.fuse(v.input()), p = phys.fuse(v.input());
  const int ankle = m.index("AnkleRight"), knee = m.index("KneeRight");
  EXPECT_NEAR(b.weights[25 + ankle], 0.5, 1e-12);
  EXPECT_LT(p.weights[25 + ankle], 0.2);
  EXPECT_LT(p.weights[25 + knee], 0.2);
  EXPECT_LT(p.weights[25 + m.index("HipRight")], 0.2);  // the knee's angle begins at the hip
  EXPECT_NEAR(p.weights[25 + m.index("SpineBase")], 0.5, 1e-12);
}

TEST(Fusion, BestViewTakesEachJointFromTheFacedSensor) {
  const SkeletonModel m = kinect_v2();
  Views v;
  std::vector<double> front = test::standing(m), side = test::standing(m);
  for (double& x : side) x += 0.01;
  v.add(side);
  v.add(front);
  v.states[3] = 1;  // the side sensor is the only one tracking joint 3 after we drop the front's
  v.states[25 + 3] = 0;
  FuserOptions o;
  o.sensor_positions = {Eigen::Vector3d(3.0, 1.0, 2.5), Eigen::Vector3d(0.0, 1.0, 0.0)};  // the body faces -Z
  Fuser f(m, std::nullopt, FusionMethod::BestView, o);
  const FusedSkeleton out = f.fuse(v.input());
  EXPECT_DOUBLE_EQ(out.weights[25 + 0], 1.0);
  EXPECT_DOUBLE_EQ(out.positions[0], front[0]);
  EXPECT_DOUBLE_EQ(out.weights[3], 1.0);  // fallback to the only sensor that has it
  EXPECT_THROW(Fuser(m, std::nullopt, FusionMethod::BestView), std::invalid_argument);
}

TEST(Fusion, MotionDownweightsAJump) {
  const SkeletonModel m = kinect_v2();
  Fuser f(m, std::nullopt, FusionMethod::Motion);
  Views first;
  first.add(test::standing(m));
  first.add(test::standing(m));
  FusedSkeleton out = f.fuse(first.input());
  EXPECT_DOUBLE_EQ(out.weights[0], 0.5);
  Views second = first;
  second.positions[75 + 0] += 0.30;  // sensor 1's SpineBase jumps 30 cm
  out = f.fuse(second.input());
  EXPECT_LT(out.weights[25 + 0], 0.05);
  Views three;
  for (int i = 0; i < 3; ++i) three.add(test::standing(m));
  EXPECT_THROW(f.fuse(three.input()), std::invalid_argument);
  f.reset();
  EXPECT_NO_THROW(f.fuse(three.input()));
}

TEST(Fusion, BatchEqualsFrameByFrame) {
  const SkeletonModel m = kinect_v2();
  std::vector<double> positions;
  std::vector<std::uint8_t> states;
  for (int frame = 0; frame < 4; ++frame)
    for (int s = 0; s < 3; ++s) {
      const std::vector<double> p = test::standing(m, 10.0 * frame - 15.0 * s);
      positions.insert(positions.end(), p.begin(), p.end());
      states.insert(states.end(), 25, static_cast<std::uint8_t>(s == 2 ? 1 : 2));
    }
  for (FusionMethod method : {FusionMethod::Physical, FusionMethod::Motion}) {
    Fuser batch(m, test::exact_profile(m), method), single(m, test::exact_profile(m), method);
    std::vector<double> bp(4 * 75), bw(4 * 75), bc(4 * 25);
    std::vector<std::uint8_t> bs(4 * 25);
    batch.fuse_batch({positions.data(), states.data(), nullptr, 3}, 4, {bp.data(), bs.data(), bw.data(), bc.data()});
    for (int frame = 0; frame < 4; ++frame) {
      const FusedSkeleton one = single.fuse({positions.data() + frame * 225, states.data() + frame * 75, nullptr, 3});
      for (int i = 0; i < 75; ++i) EXPECT_DOUBLE_EQ(bp[frame * 75 + i], one.positions[i]);
      for (int i = 0; i < 75; ++i) EXPECT_DOUBLE_EQ(bw[frame * 75 + i], one.weights[i]);
      for (int i = 0; i < 25; ++i) EXPECT_DOUBLE_EQ(bc[frame * 25 + i], one.confidence[i]);
    }
  }
}

TEST(Fusion, BatchEqualsFrameByFrameOnMessyViews) {
  // Bone length and physical fuse a batch with terms computed across frames at once.
  const SkeletonModel m = kinect_v2();
  const int frames = 70, sensors = 3;  // 70: more than one validation block, not a multiple of a vector
  const test::MessyViews v = test::messy_views(m, frames, sensors, 11);
  for (FusionMethod method : {FusionMethod::BoneLength, FusionMethod::Physical}) {
    Fuser batch(m, test::exact_profile(m), method), single(m, test::exact_profile(m), method);
    std::vector<double> bp(frames * 75), bw(frames * 75), bc(frames * 25);
    std::vector<std::uint8_t> bs(frames * 25);
    batch.fuse_batch({v.positions.data(), v.states.data(), nullptr, sensors}, frames, {bp.data(), bs.data(), bw.data(), bc.data()});
    for (int f = 0; f < frames; ++f) {
      const FusedSkeleton one = single.fuse({v.positions.data() + f * 225, v.states.data() + f * 75, nullptr, sensors});
      for (int i = 0; i < 75; ++i) ASSERT_TRUE(test::same(bp[f * 75 + i], one.positions[i])) << "frame " << f;
      for (int i = 0; i < 75; ++i) ASSERT_EQ(bw[f * 75 + i], one.weights[i]) << "frame " << f;
      for (int i = 0; i < 25; ++i) ASSERT_EQ(bs[f * 25 + i], one.states[i]) << "frame " << f;
      for (int i = 0; i < 25; ++i) ASSERT_EQ(bc[f * 25 + i], one.confidence[i]) << "frame " << f;
    }
  }
}

TEST(Fusion, InvalidInputIsRejectedWithContext) {
  const SkeletonModel m = kinect_v2();
  Views v;
  v.add(test::standing(m));
  v.add(test::standing(m));
  Fuser f(m, std::nullopt, FusionMethod::State);
  Views bad_state = v;
  bad_state.states[30] = 3;
  EXPECT_THROW(f.fuse(bad_state.input()), std::invalid_argument);
  Views bad_pos = v;
  bad_pos.positions[3 * 30 + 1] = std::numeric_limits<double>::infinity();
  try {
    f.fuse(bad_pos.input());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[1, 5]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ElbowLeft"), std::string::npos) << e.what();
  }
  bad_pos.states[30] = 0;  // the same inf on a NotTracked joint is fine
  EXPECT_NO_THROW(f.fuse(bad_pos.input()));
  EXPECT_THROW(Fuser(m, std::nullopt, FusionMethod::Physical), std::invalid_argument);
  EXPECT_THROW(method_from_name("median"), std::invalid_argument);
}

// State and average check a block's positions while they fuse it: the first bad one is still named,
// and NaN where a joint is NotTracked is still allowed.
TEST(Fusion, StateAndAverageNameTheFirstBadPositionOfABatch) {
  const SkeletonModel m = kinect_v2();
  const int frames = 150;
  std::vector<double> positions;
  std::vector<std::uint8_t> states(static_cast<std::size_t>(frames) * 3 * 25, 2);
  for (int f = 0; f < frames * 3; ++f) {
    const std::vector<double> p = test::standing(m, f % 40);
    positions.insert(positions.end(), p.begin(), p.end());
  }
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const std::size_t not_tracked = static_cast<std::size_t>(20) * 75 + 25 + 3;  // frame 20, sensor 1, joint 3
  states[not_tracked] = 0;
  positions[not_tracked * 3 + 1] = nan;
  std::vector<double> op(frames * 75);
  for (FusionMethod method : {FusionMethod::State, FusionMethod::Average}) {
    Fuser fuser(m, std::nullopt, method);
    EXPECT_NO_THROW(fuser.fuse_batch({positions.data(), states.data(), nullptr, 3}, frames, {op.data(), nullptr}));
    EXPECT_TRUE(std::isfinite(op[20 * 75 + 3 * 3 + 1]));  // from the two sensors that track it
    for (double bad : {nan, inf}) {
      std::vector<double> p = positions;
      p[(static_cast<std::size_t>(97) * 75 + 2 * 25 + 11) * 3 + 2] = bad;  // frame 97, sensor 2, joint 11
      p[(static_cast<std::size_t>(140) * 75 + 5) * 3] = bad;                 // and a later one
      try {
        fuser.fuse_batch({p.data(), states.data(), nullptr, 3}, frames, {op.data(), nullptr});
        ADD_FAILURE() << method_name(method) << " took a bad position";
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("positions[97, 2, 11] (joint HandRight) is NaN or inf but its state is Tracked"),
                  std::string::npos)
            << e.what();
      }
    }
  }
}

TEST(Fusion, ABadFrameInABatchNamesItAndLeavesTheFuserAsItWas) {
  const SkeletonModel m = kinect_v2();
  const int frames = 150;  // more than one validation block
  std::vector<double> positions;
  std::vector<std::uint8_t> states(static_cast<std::size_t>(frames) * 2 * 25, 2);
  for (int f = 0; f < frames * 2; ++f) {
    const std::vector<double> p = test::standing(m, f % 40);
    positions.insert(positions.end(), p.begin(), p.end());
  }
  positions[(static_cast<std::size_t>(130) * 50 + 25 + 7) * 3] = std::numeric_limits<double>::quiet_NaN();
  Fuser motion(m, std::nullopt, FusionMethod::Motion), fresh(m, std::nullopt, FusionMethod::Motion);
  std::vector<double> op(frames * 75), ow(frames * 50);
  std::vector<std::uint8_t> os(frames * 25);
  try {
    motion.fuse_batch({positions.data(), states.data(), nullptr, 2}, frames, {op.data(), os.data(), ow.data()});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[130, 1, 7]"), std::string::npos) << e.what();
  }
  // The blocks fused before the bad one did not become Motion's previous frame: frame 127 again,
  // with sensor 1 moved by 30 cm, fuses as on a fresh fuser (equal weights), not as a jump.
  std::vector<double> next(positions.begin() + 127 * 150, positions.begin() + 128 * 150);
  for (int i = 75; i < 150; i += 3) next[i] += 0.30;
  const FusedSkeleton a = motion.fuse({next.data(), states.data(), nullptr, 2});
  const FusedSkeleton b = fresh.fuse({next.data(), states.data(), nullptr, 2});
  for (int i = 0; i < 50; ++i) EXPECT_DOUBLE_EQ(a.weights[i], b.weights[i]);
  EXPECT_DOUBLE_EQ(a.weights[25], 0.5);
}

TEST(Fusion, RobustSwapsAMirroredSensorBackAndRejectsOutliers) {
  const SkeletonModel m = kinect_v2();
  const std::vector<double> truth = test::standing(m);
  const std::vector<double> mirrored = test::mirrored(m, truth);  // sensor 2 sees the back
  Views v;
  v.add(truth);
  v.add(truth);
  v.add(mirrored);
  v.positions[3 * (25 + m.index("Head"))] += 0.4;  // sensor 1's head 40 cm off
  FuserOptions o;
  o.sensor_positions = {Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(1.5, 1, 1), Eigen::Vector3d(0, 1, 5)};
  Fuser physical(m, test::exact_profile(m), FusionMethod::Physical, o), robust(m, test::exact_profile(m), FusionMethod::Robust, o);
  const FusedSkeleton p = physical.fuse(v.input()), r = robust.fuse(v.input());
  const int hand = m.index("HandLeft"), head = m.index("Head");
  auto off = [&](const FusedSkeleton& f, int j) {
    return std::hypot(f.positions[3 * j] - truth[3 * j], f.positions[3 * j + 1] - truth[3 * j + 1],
                      f.positions[3 * j + 2] - truth[3 * j + 2]);
  };
  EXPECT_GT(off(p, hand), 0.1);   // the mirrored sensor drags the left hand towards the right one
  EXPECT_LT(off(r, hand), 1e-9);  // swapped back, it agrees
  EXPECT_LT(off(r, head), 1e-9);  // the 40 cm head is outvoted
  EXPECT_EQ(r.weights[25 + head], 0.0);
  Fuser without_positions(m, test::exact_profile(m), FusionMethod::Robust);  // it does not need them
  const FusedSkeleton r2 = without_positions.fuse(v.input());
  for (int j = 0; j < 25; ++j) EXPECT_EQ(r2.positions[3 * j], r.positions[3 * j]) << m.joint_names()[j];
  EXPECT_THROW(Fuser(m, test::exact_profile(m), FusionMethod::BestView), std::invalid_argument);  // it does
}

TEST(Fusion, RobustTellsWhichOfTwoSensorsSeesTheBackByTheRangeOfMotion) {
  // Two sensors disagree by a mirror; only the angles say which one is mirrored: seen from
  // behind, bent knees bend forwards and the feet point backwards. Sensor 0 is the mirrored one,
  // so the tie-breaks of the agreement (sensor 0 fixed, fewer swaps) alone would keep it.
  const SkeletonModel m = kinect_v2();
  const std::vector<double> truth = test::standing(m, 40.0);
  Views v;
  v.add(test::mirrored(m, truth));
  v.add(truth);
  FuserOptions o;
  o.sensor_positions = {Eigen::Vector3d(0, 1, 5), Eigen::Vector3d(0, 1, 0)};
  Fuser robust(m, test::exact_profile(m), FusionMethod::Robust, o);
  for (int frame = 0; frame < 3; ++frame) {
    const FusedSkeleton r = robust.fuse(v.input());
    for (int j = 0; j < 25; ++j)
      EXPECT_LT(std::hypot(r.positions[3 * j] - truth[3 * j], r.positions[3 * j + 1] - truth[3 * j + 1],
                           r.positions[3 * j + 2] - truth[3 * j + 2]), 1e-9)
          << m.joint_names()[j] << " in frame " << frame;
  }
}

namespace {
double bone_length(const std::vector<double>& p, int a, int b) {
  return std::sqrt(std::pow(p[3 * b] - p[3 * a], 2) + std::pow(p[3 * b + 1] - p[3 * a + 1], 2) +
                   std::pow(p[3 * b + 2] - p[3 * a + 2], 2));
}
}  // namespace

TEST(Fusion, RigidGivesEveryBoneTheProfilesLengthAndMovesTheLessConfidentJointMore) {
  const SkeletonModel m = kinect_v2();
  const BodyProfile profile = test::exact_profile(m);
  FuserOptions o;
  o.rigid = true;
  // Consistent views: rigid changes nothing.
  Views same;
  same.add(test::standing(m));
  same.add(test::standing(m));
  const FusedSkeleton plain = Fuser(m, profile, FusionMethod::State).fuse(same.input());
  const FusedSkeleton kept = Fuser(m, profile, FusionMethod::State, o).fuse(same.input());
  for (int i = 0; i < 75; ++i) EXPECT_NEAR(kept.positions[i], plain.positions[i], 1e-12);
  // Both sensors see the right shin 8 cm too long, one of them only Inferred at the ankle: every
  // bone comes out at the profile's length, and the knee (Tracked) moves less than the ankle.
  Views v;
  for (int k = 0; k < 2; ++k) {
    std::vector<double> p = test::standing(m);
    for (const char* name : {"AnkleRight", "FootRight"}) p[3 * m.index(name) + 1] -= 0.08;
    v.add(p);
  }
  const int knee = m.index("KneeRight"), ankle = m.index("AnkleRight");
  v.states[ankle] = 1;
  v.states[25 + ankle] = 1;
  const FusedSkeleton loose = Fuser(m, profile, FusionMethod::State).fuse(v.input());
  const FusedSkeleton fitted = Fuser(m, profile, FusionMethod::State, o).fuse(v.input());
  for (int j = 0; j < m.num_joints(); ++j)
    if (m.parents()[j] >= 0)
      EXPECT_NEAR(bone_length(fitted.positions, m.parents()[j], j), profile.bone_lengths()[j], 1e-9) << m.joint_names()[j];
  auto moved = [&](int j) { return std::sqrt(std::pow(fitted.positions[3 * j] - loose.positions[3 * j], 2) +
                                             std::pow(fitted.positions[3 * j + 1] - loose.positions[3 * j + 1], 2) +
                                             std::pow(fitted.positions[3 * j + 2] - loose.positions[3 * j + 2], 2)); };
  EXPECT_GT(moved(ankle), 0.05);
  EXPECT_LT(moved(knee), 0.5 * moved(ankle));
  EXPECT_EQ(fitted.states, loose.states);
  // A joint nobody sees stays NotTracked and unplaced; its bones are left free.
  v.states[ankle] = 0;
  v.states[25 + ankle] = 0;
  const FusedSkeleton gap = Fuser(m, profile, FusionMethod::State, o).fuse(v.input());
  EXPECT_TRUE(std::isnan(gap.positions[3 * ankle]));
  EXPECT_EQ(gap.states[ankle], 0);
  // Without a profile there are no lengths to keep.
  EXPECT_THROW(Fuser(m, std::nullopt, FusionMethod::State, o), std::invalid_argument);
}
