#include <gtest/gtest.h>
#include <mvmocap/error.hpp>
#include <mvmocap/skeleton.hpp>

#include <algorithm>
#include <fstream>
#include <set>

using namespace mvmocap;

TEST(Skeleton, KinectV2JointOrderAndTree) {
  const SkeletonModel m = kinect_v2();
  ASSERT_EQ(m.num_joints(), 25);
  EXPECT_EQ(m.joint_names()[0], "SpineBase");
  EXPECT_EQ(m.joint_names()[20], "SpineShoulder");
  EXPECT_EQ(m.joint_names()[24], "ThumbRight");
  EXPECT_EQ(m.root(), 0);
  EXPECT_EQ(m.parents()[0], -1);
  EXPECT_EQ(m.parents()[m.index("KneeRight")], m.index("HipRight"));
  EXPECT_EQ(m.parents()[m.index("Neck")], m.index("SpineShoulder"));
  EXPECT_EQ(m.bones().size(), 24u);
  // Topological order: every parent before its children.
  std::vector<int> seen(25, 0);
  for (int j : m.topological_order()) {
    if (m.parents()[j] >= 0) EXPECT_TRUE(seen[m.parents()[j]]) << m.joint_names()[j];
    seen[j] = 1;
  }
}

TEST(Skeleton, AzureKinectIsASecondBuiltIn) {
  const SkeletonModel m = azure_kinect();
  EXPECT_EQ(m.num_joints(), 32);
  EXPECT_EQ(m.joint_names()[m.root()], "PELVIS");
  EXPECT_EQ(m.parents()[m.index("EAR_RIGHT")], m.index("HEAD"));
  std::set<std::string> angle_names;
  for (const auto& a : m.angles()) angle_names.insert(a.name);
  EXPECT_TRUE(angle_names.count("knee_left_flexion"));
}

TEST(Skeleton, IndexIgnoresCaseAndUnderscores) {
  const SkeletonModel m = kinect_v2();
  EXPECT_EQ(m.index("HIP_RIGHT"), 16);
  EXPECT_EQ(m.index("hipright"), 16);
  EXPECT_THROW(m.index("Tail"), std::invalid_argument);
}

TEST(Skeleton, JsonRoundTripKeepsEverything) {
  const SkeletonModel m = kinect_v2();
  const SkeletonModel again = SkeletonModel::from_json(m.to_json());
  EXPECT_EQ(again.joint_names(), m.joint_names());
  EXPECT_EQ(again.parents(), m.parents());
  ASSERT_EQ(again.angles().size(), m.angles().size());
  for (std::size_t i = 0; i < m.angles().size(); ++i) {
    EXPECT_EQ(again.angles()[i].name, m.angles()[i].name);
    EXPECT_EQ(again.angles()[i].default_max_deg, m.angles()[i].default_max_deg);
  }
}

TEST(Skeleton, ModelFileFromDisk) {
  const SkeletonModel m = SkeletonModel::load(std::string(MVMOCAP_SOURCE_DIR) + "/cpp/models/kinect_v2.json");
  EXPECT_EQ(m.name(), "kinect_v2");
  EXPECT_THROW(SkeletonModel::load("/nonexistent/model.json"), IoError);
}

TEST(Skeleton, BadModelsAreRejectedWithReasons) {
  auto message = [](const std::string& text) {
    try {
      SkeletonModel::from_json(text);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string head = R"({"format": "mvmocap-skeleton", "version": 1, "name": "x", "joints": )";
  EXPECT_NE(message("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(message(head + R"([{"name": "a", "parent": null}, {"name": "b", "parent": null}]})").find("more than one root"),
            std::string::npos);
  EXPECT_NE(message(head + R"([{"name": "a", "parent": "b"}, {"name": "b", "parent": "a"}]})").find("root"),
            std::string::npos);
  EXPECT_NE(message(head + R"([{"name": "a", "parent": null}, {"name": "b", "parent": "zz"}]})").find("unknown joint"),
            std::string::npos);
  EXPECT_NE(message(head + R"([{"name": "a", "parent": null}, {"name": "A", "parent": "a"}]})").find("not unique"),
            std::string::npos);
  EXPECT_NE(message(R"({"format": "other", "version": 1})").find("format"), std::string::npos);
  EXPECT_EQ(message(head + R"([{"name": "a", "parent": null}, {"name": "b", "parent": "a"}]})"), "accepted");
}

TEST(Skeleton, MirrorJointsPairLeftAndRightByName) {
  const SkeletonModel m = kinect_v2();
  const std::vector<int> mirror = m.mirror_joints();
  EXPECT_EQ(mirror[m.index("HipLeft")], m.index("HipRight"));
  EXPECT_EQ(mirror[m.index("HandTipRight")], m.index("HandTipLeft"));
  EXPECT_EQ(mirror[m.index("SpineBase")], m.index("SpineBase"));
  for (int j = 0; j < m.num_joints(); ++j) EXPECT_EQ(mirror[mirror[j]], j);
  const std::vector<int> az = azure_kinect().mirror_joints();
  EXPECT_EQ(az[azure_kinect().index("KNEE_LEFT")], azure_kinect().index("KNEE_RIGHT"));
}

TEST(Skeleton, JointMappingPairsKinectV2AndAzureKinectByName) {
  const SkeletonModel kv2 = kinect_v2(), az = azure_kinect();
  const std::vector<int> to_az = joint_mapping(kv2, az);  // per Azure joint, its Kinect v2 joint
  ASSERT_EQ(to_az.size(), 32u);
  EXPECT_EQ(to_az[az.index("KNEE_LEFT")], kv2.index("KneeLeft"));
  EXPECT_EQ(to_az[az.index("HANDTIP_RIGHT")], kv2.index("HandTipRight"));
  EXPECT_EQ(to_az[az.index("PELVIS")], kv2.index("SpineBase"));
  EXPECT_EQ(to_az[az.index("SPINE_NAVEL")], kv2.index("SpineMid"));
  EXPECT_EQ(to_az[az.index("SPINE_CHEST")], kv2.index("SpineShoulder"));
  for (const char* only : {"NOSE", "EYE_LEFT", "EAR_RIGHT", "CLAVICLE_LEFT", "CLAVICLE_RIGHT"})
    EXPECT_EQ(to_az[az.index(only)], -1) << only;
  EXPECT_EQ(std::count(to_az.begin(), to_az.end(), -1), 7);
  const std::vector<int> to_kv2 = joint_mapping(az, kv2);  // every Kinect v2 joint has one, each once
  ASSERT_EQ(to_kv2.size(), 25u);
  for (int j = 0; j < 25; ++j) {
    ASSERT_GE(to_kv2[j], 0) << kv2.joint_names()[j];
    EXPECT_EQ(to_az[to_kv2[j]], j);
  }
  const std::vector<int> same = joint_mapping(az, az);
  for (int j = 0; j < 32; ++j) EXPECT_EQ(same[j], j);
}
