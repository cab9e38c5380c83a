// The server's engine (admission, clock offsets, grouping, association, fusion, counters), driven
// without any socket or clock: datagrams are handed to it with the arrival times a test chooses.
// Then the server's settings (the option table, config files) and the transport's address checks,
// which fail before any socket is opened.
#include <gtest/gtest.h>
#include <mvmocap/engine.hpp>
#include <mvmocap/error.hpp>
#include <mvmocap/server.hpp>
#include <mvmocap/server_config.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <tuple>

#include "server/clock.hpp"
#include "test_helpers.hpp"

using namespace mvmocap;

namespace {

constexpr std::int64_t kPeriod = 33333;  // 30 Hz

std::vector<std::uint8_t> datagram(int sensor, std::uint32_t seq, std::int64_t timestamp, double dx,
                                   int bodies = 1, const AuthKey* key = nullptr, std::uint32_t age_us = 0,
                                   int version = protocol::kVersion) {
  const SkeletonModel m = kinect_v2();
  Frame f;
  f.sensor_id = static_cast<std::uint16_t>(sensor);
  f.sequence = seq;
  f.timestamp_us = timestamp;
  f.age_us = age_us;
  f.version = static_cast<std::uint8_t>(version);
  f.joints = 25;
  for (int b = 0; b < bodies; ++b) {
    std::vector<double> p = test::standing(m);
    for (int j = 0; j < 25; ++j) p[3 * j] += dx + 2.0 * b;  // a second person 2 m to the side
    f.positions.insert(f.positions.end(), p.begin(), p.end());
    f.body_ids.push_back(100 * sensor + (bodies - 1 - b));  // each sensor numbers them its own way
  }
  f.states.assign(25 * bodies, 2);
  return encode_frame(f, key);
}

struct Harness {
  Engine server;
  std::vector<Frame> fused;
  std::vector<std::string> log;
  std::size_t accepted = 0;
  explicit Harness(ServerOptions o = make_options()) : server(std::move(o)) {}
  // Grouping by capture time (lockstep sensors): the tests of admission, clock offsets, late frames
  // and tracking count its groups; fusion at instants has its own tests (EngineInstants).
  static ServerOptions make_options() {
    ServerOptions o;
    o.fuse_at = ServerOptions::FuseAt::Groups;
    return o;
  }
  void take(const EngineOutput& out) {
    accepted += out.accepted;
    log.insert(log.end(), out.log.begin(), out.log.end());
    for (const auto& f : out.fused) {
      EXPECT_EQ(decode_frame(f.datagram.data(), f.datagram.size()).bodies(), f.frame.bodies());
      fused.push_back(f.frame);
    }
  }
  void deliver(const std::vector<std::uint8_t>& d, std::int64_t now, const std::string& from = "") {
    take(server.receive(d.data(), d.size(), now, from.empty() ? SourceAddress() : SourceAddress::parse(from)));
    take(server.tick(now));
  }
  void tick(std::int64_t now) { take(server.tick(now)); }
  void flush(std::int64_t now) { take(server.flush(now)); }
  const SensorStats& sensor(int id) {
    static ServerStats last;
    last = server.stats();
    for (const auto& s : last.sensors)
      if (s.sensor_id == id) return s;
    throw std::runtime_error("no such sensor");
  }
};

// A rig of sensors 0 and 1, sensor 1 one metre along x from sensor 0.
Rig sensor_1_a_metre_along_x() {
  Rig rig;
  rig.sensors[0] = Transform();
  rig.sensors[1] = Transform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1.0, 0.0, 0.0));
  return rig;
}

// Sensor clocks: sensor k reads server time + k x 2.7 s (seconds apart, as unsynchronised PCs are).
std::int64_t clock_of(int sensor, std::int64_t server_time) { return server_time + sensor * 2700000; }

}  // namespace

TEST(Engine, GroupsFramesOfSensorsWithClockOffsetsOfSeconds) {
  Harness h;
  const std::int64_t t0 = 10000000;
  for (int frame = 0; frame < 40; ++frame)
    for (int s = 0; s < 3; ++s) {
      const std::int64_t capture = t0 + frame * kPeriod;
      const std::int64_t arrival = capture + 2000 + 300 * s + (frame * 37 % 5) * 100;  // delay and jitter
      h.deliver(datagram(s, frame, clock_of(s, capture), 0.01 * s), arrival);
    }
  // The first frame is fused as soon as sensor 0 alone is live; from then on all three join in.
  ASSERT_GE(h.fused.size(), 39u);
  int full = 0;
  for (const Frame& f : h.fused) {
    ASSERT_EQ(f.bodies(), 1);
    full += std::abs(f.positions[0] - 0.01) < 1e-6;  // the mean of dx = 0, 0.01, 0.02
  }
  EXPECT_GE(full, 38);
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ(h.sensor(s).received, 40u);
    EXPECT_NEAR(static_cast<double>(h.sensor(s).clock_offset_us), -s * 2700000.0 + 2000 + 300 * s, 500.0);
  }
}

TEST(Engine, FusesWithoutASilentSensorAndTakesItBack) {
  Harness h;
  std::int64_t now = 0;
  std::uint32_t seq[3] = {0, 0, 0};
  auto frame = [&](std::initializer_list<int> sensors) {
    now += kPeriod;
    for (int s : sensors) h.deliver(datagram(s, seq[s]++, clock_of(s, now), 0.03 * s), now + 1000);
    h.tick(now + 1000);
  };
  for (int i = 0; i < 10; ++i) frame({0, 1, 2});
  const std::size_t before = h.fused.size();
  for (int i = 0; i < 60; ++i) frame({0, 1});  // 2 s without sensor 2
  EXPECT_EQ(h.sensor(2).dropouts, 1u);
  EXPECT_FALSE(h.sensor(2).live);
  // Every frame still fused; after the timeout without waiting for sensor 2 (mean of 0 and 0.03).
  EXPECT_GE(h.fused.size(), before + 59);
  EXPECT_NEAR(h.fused.back().positions[0], 0.015, 1e-6);
  for (int i = 0; i < 10; ++i) frame({0, 1, 2});
  EXPECT_TRUE(h.sensor(2).live);
  EXPECT_NEAR(h.fused.back().positions[0], 0.03, 1e-6);
}

TEST(Engine, CountsDuplicatesReorderingAndLateFrames) {
  Harness h;
  std::int64_t now = 1000000;
  for (int i = 0; i < 5; ++i, now += kPeriod)
    for (int s = 0; s < 2; ++s) h.deliver(datagram(s, i, now, 0.0), now + 500);
  const auto dup = datagram(1, 4, now - kPeriod, 0.0);
  h.deliver(dup, now);  // the same datagram again
  EXPECT_EQ(h.sensor(1).duplicate, 1u);
  // Sensor 0 sends frames 6 and 5 in swapped order, sensor 1 both in order.
  const std::int64_t c5 = now, c6 = now + kPeriod;
  h.deliver(datagram(0, 6, c6, 0.0), c6 + 400);
  h.deliver(datagram(0, 5, c5, 0.0), c6 + 500);
  h.deliver(datagram(1, 5, c5, 0.0), c6 + 600);
  h.deliver(datagram(1, 6, c6, 0.0), c6 + 700);
  EXPECT_EQ(h.sensor(0).out_of_order, 1u);
  EXPECT_EQ(h.sensor(0).late, 0u);
  // A frame of an instant that was fused long ago is late, and is not fused again.
  const std::size_t fused = h.fused.size();
  const std::uint64_t late_before = h.sensor(1).late;  // 1: its first frame came after sensor 0's was fused
  h.deliver(datagram(1, 7, 1000000 + 3 * kPeriod, 0.0), c6 + 1000);
  EXPECT_EQ(h.sensor(1).late, late_before + 1);
  EXPECT_EQ(h.sensor(1).duplicate, 1u);
  EXPECT_EQ(h.fused.size(), fused);
  EXPECT_EQ(fused, 7u);
}

TEST(Engine, MalformedDatagramsAreCountedAndChangeNothing) {
  Harness h;
  std::int64_t now = 0;
  const std::vector<std::uint8_t> junk = {'M', 'V', 'M', 'C', 1, 0, 1, 0, 9, 9, 9};
  for (int i = 0; i < 20; ++i, now += kPeriod) {
    for (int s = 0; s < 2; ++s) h.deliver(datagram(s, i, now, 0.0), now + 100);
    auto bad = datagram(1, 1000 + i, now, 0.0);
    bad[50] ^= 0xFF;  // checksum fails; the header still names sensor 1
    h.deliver(bad, now + 200);
    h.deliver(junk, now + 300);
  }
  EXPECT_EQ(h.sensor(1).malformed, 20u);
  EXPECT_EQ(h.server.stats().malformed_unattributed, 20u);
  EXPECT_EQ(h.sensor(1).received, 20u);
  EXPECT_GE(h.fused.size(), 19u);
}

TEST(Engine, TwoPeopleSeenByThreeSensorsKeepTheirIds) {
  Harness h;
  std::int64_t now = 0;
  for (int i = 0; i < 30; ++i, now += kPeriod)
    for (int s = 0; s < 3; ++s) h.deliver(datagram(s, i, clock_of(s, now), 0.01 * s, 2), now + 800);
  ASSERT_GE(h.fused.size(), 29u);
  const Frame& last = h.fused.back();
  ASSERT_EQ(last.bodies(), 2);
  // Which id belongs to the person at x ~ 0 and which to the one at x ~ 2 never changes.
  auto id_near = [](const Frame& f, double x) {
    for (int b = 0; b < f.bodies(); ++b)
      if (std::abs(f.positions[75 * b] - x) < 0.5) return f.body_ids[b];
    return std::uint64_t{0};
  };
  const std::uint64_t a = id_near(last, 0.0), b = id_near(last, 2.0);
  EXPECT_NE(a, b);
  for (std::size_t i = 3; i < h.fused.size(); ++i) {
    EXPECT_EQ(id_near(h.fused[i], 0.0), a);
    EXPECT_EQ(id_near(h.fused[i], 2.0), b);
  }
}

TEST(Engine, RigMovesSensorsIntoTheWorldAndRejectsUnknownSensors) {
  ServerOptions o = Harness::make_options();
  o.rig = sensor_1_a_metre_along_x();
  Harness h(o);
  for (int i = 0; i < 5; ++i) {
    h.deliver(datagram(0, i, i * kPeriod, 0.0), i * kPeriod + 100);
    h.deliver(datagram(1, i, i * kPeriod, -1.0), i * kPeriod + 200);  // 1 m left in its own frame
    h.deliver(datagram(5, i, i * kPeriod, 0.0), i * kPeriod + 300);   // not in the rig
  }
  EXPECT_EQ(h.server.stats().unknown_sensor, 5u);
  EXPECT_EQ(h.server.stats().sensors.size(), 2u);  // no state is kept for sensor 5
  EXPECT_NEAR(h.fused.back().positions[0], 0.0, 1e-6);
  EXPECT_EQ(h.fused.back().bodies(), 1);
}

TEST(Engine, SaysSoWhenOnePersonsViewsStayApart) {
  // The rig puts sensor 1 a metre off where it is: each sensor sees one body, 1 m apart in the world.
  ServerOptions o = Harness::make_options();
  o.rig = sensor_1_a_metre_along_x();
  Harness h(o);
  for (int i = 0; i < 5; ++i) {
    h.deliver(datagram(0, i, i * kPeriod, 0.0), i * kPeriod + 100);
    h.deliver(datagram(1, i, i * kPeriod, 0.0), i * kPeriod + 200);
  }
  EXPECT_EQ(h.fused.back().bodies(), 2);
  int said = 0;
  for (const auto& line : h.log)
    if (line.find("sensors 0, 1 each see one body, but 1.00 m apart") != std::string::npos) ++said;
  EXPECT_EQ(said, 1) << "said once, not every frame";
  // Two people, one of them seen by both sensors: nothing to say.
  Harness two;
  for (int i = 0; i < 5; ++i) {
    two.deliver(datagram(0, i, i * kPeriod, 0.0, 2), i * kPeriod + 100);
    two.deliver(datagram(1, i, i * kPeriod, 0.0, 1), i * kPeriod + 200);
  }
  EXPECT_EQ(two.fused.back().bodies(), 2);
  for (const auto& line : two.log) EXPECT_EQ(line.find("each see one body"), std::string::npos) << line;
}

TEST(Engine, OptionsAreChecked) {
  ServerOptions o = Harness::make_options();
  o.max_wait_ms = -1;
  EXPECT_THROW(Engine e(o), std::invalid_argument);
  o = Harness::make_options();
  o.profile = test::exact_profile(kinect_v2());
  o.save_profile = "learned.json";  // only a learned profile is saved
  EXPECT_THROW(Engine e(o), std::invalid_argument);
}

TEST(Engine, WithoutAProfileItLearnsOneAndThenFusesWithTheMethodAskedFor) {
  ServerOptions o = Harness::make_options();
  o.method = FusionMethod::Physical;
  o.fuser.rigid = true;
  const std::string path = ::testing::TempDir() + "learned_profile.json";
  std::remove(path.c_str());
  o.save_profile = path;
  Harness h(o);
  EXPECT_EQ(h.server.stats().profile, "learning");
  for (int i = 0; i < 120 && h.server.stats().profile == "learning"; ++i) {
    h.deliver(datagram(0, i, clock_of(0, i * kPeriod), 0.0), i * kPeriod + 100);
    h.deliver(datagram(1, i, clock_of(1, i * kPeriod), 0.0), i * kPeriod + 200);
  }
  const ServerStats st = h.server.stats();
  ASSERT_EQ(st.profile, "learned");
  EXPECT_EQ(st.profile_bones_steady, static_cast<int>(kinect_v2().bones().size()));
  bool said = false;
  for (const auto& line : h.log) said |= line.find("profile learned from") != std::string::npos;
  EXPECT_TRUE(said);
  // The profile written is the standing body's bones.
  const BodyProfile learned = BodyProfile::load(path);
  const BodyProfile exact = test::exact_profile(kinect_v2());
  for (const auto& [parent, child] : kinect_v2().bones())
    EXPECT_NEAR(learned.bone_lengths()[child], exact.bone_lengths()[child], 1e-5) << child;  // the wire's float32
  std::remove(path.c_str());
  EXPECT_EQ(ServerStats::from_json(st.to_json()).profile, "learned");
  // From now on physical, rigid: views with a stretched shin come out with the learned bones.
  const std::size_t before = h.fused.size();
  const SkeletonModel model = kinect_v2();
  for (int i = 200; i < 203; ++i)
    for (int sensor = 0; sensor < 2; ++sensor) {
      Frame f;
      f.sensor_id = static_cast<std::uint16_t>(sensor);
      f.sequence = static_cast<std::uint32_t>(i);
      f.timestamp_us = clock_of(sensor, i * kPeriod);
      f.joints = 25;
      f.positions = test::standing(model);
      for (const char* name : {"AnkleRight", "FootRight"}) f.positions[3 * model.index(name) + 1] -= 0.08;
      f.body_ids = {static_cast<std::uint64_t>(100 * sensor)};
      f.states.assign(25, 2);
      h.deliver(encode_frame(f), i * kPeriod + 100 + 100 * sensor);
    }
  ASSERT_GT(h.fused.size(), before);
  const Frame& last = h.fused.back();
  const SkeletonModel m = kinect_v2();
  for (const auto& [parent, child] : m.bones()) {
    const double* p = last.positions.data();
    const double l = std::hypot(p[3 * child] - p[3 * parent], p[3 * child + 1] - p[3 * parent + 1],
                                p[3 * child + 2] - p[3 * parent + 2]);
    EXPECT_NEAR(l, learned.bone_lengths()[child], 1e-5) << child;
  }
}

// The transport's own options, checked before any socket is opened.
TEST(Server, AddressesAreChecked) {
  ServerOptions o;
  o.listen = "127.0.0.1";
  EXPECT_THROW(Server s(o), std::invalid_argument);
  o = ServerOptions();
  o.outputs = {"tcp://127.0.0.1:5"};
  EXPECT_THROW(Server s(o), std::invalid_argument);
  o = ServerOptions();
  o.raw_outputs = {"127.0.0.1:0"};
  EXPECT_THROW(Server s(o), std::invalid_argument);
}

TEST(Engine, MadeUpSensorIdsCannotGrowItWithoutBound) {
  ServerOptions o = Harness::make_options();
  o.max_sensors = 4;
  Harness h(o);
  for (int id = 0; id < 200; ++id) h.deliver(datagram(id, 0, 0, 0.0), 100 + id);
  const ServerStats st = h.server.stats();
  EXPECT_EQ(st.sensors.size(), 4u);
  EXPECT_EQ(st.over_sensor_limit, 196u);
}

namespace {
// Fused frames whose person at x ~ 0 is the mean of sensors 0 (dx 0) and 1 (dx 0.02): both fused.
int fused_from_both(const std::vector<Frame>& fused) {
  int both = 0;
  for (const Frame& f : fused)
    for (int b = 0; b < f.bodies(); ++b) both += std::abs(f.positions[75 * b] - 0.01) < 1e-6;
  return both;
}
}  // namespace

TEST(Engine, WithKeysOnlySignedFreshDatagramsOfKeyedSensorsAreFused) {
  ServerOptions o = Harness::make_options();
  o.method = FusionMethod::Average;
  const AuthKey k0 = AuthKey::generate(), k1 = AuthKey::generate(), stranger = AuthKey::generate();
  o.keys = {{0, k0}, {1, k1}};
  Harness h(o);
  std::vector<std::vector<std::uint8_t>> captured;
  const int frames = 30;
  for (int i = 0; i < frames; ++i) {
    const std::int64_t t = 1000000 + i * kPeriod;
    const auto a = datagram(0, i, t, 0.0, 1, &k0), b = datagram(1, i, t, 0.02, 1, &k1);
    h.deliver(a, t + 100);
    h.deliver(b, t + 200);
    captured.push_back(a);
    const std::int64_t later = t + 300;
    h.deliver(datagram(0, i + 5000, t, 5.0), later);               // unsigned
    h.deliver(datagram(1, i + 5000, t, 5.0, 1, &k0), later);       // signed with sensor 0's key
    h.deliver(datagram(0, i + 5000, t, 5.0, 1, &stranger), later);  // forged
    h.deliver(datagram(7, i, t, 5.0, 1, &k0), later);              // a sensor without a key
    if (i > 0) h.deliver(captured[i - 1], later);                   // replayed, one frame old
  }
  h.flush(10000000);
  const ServerStats st = h.server.stats();
  EXPECT_EQ(st.unknown_sensor, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(0).received, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(1).received, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(0).unauthenticated, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(0).forged, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(1).forged, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(h.sensor(0).replayed, static_cast<std::uint64_t>(frames - 1));
  for (const Frame& f : h.fused)
    for (int b = 0; b < f.bodies(); ++b) EXPECT_LT(std::abs(f.positions[75 * b]), 0.1) << "a hostile frame was fused";
  EXPECT_GE(fused_from_both(h.fused), frames - 1);
}

TEST(Engine, ReplayWindowSurvivesADropoutButLetsARestartedSensorIn) {
  ServerOptions o = Harness::make_options();
  const AuthKey k = AuthKey::generate();
  o.keys = {{0, k}};
  Harness h(o);
  std::vector<std::vector<std::uint8_t>> old;
  for (int i = 0; i < 100; ++i) {
    old.push_back(datagram(0, i, i * kPeriod, 0.0, 1, &k));
    h.deliver(old.back(), i * kPeriod + 100);
  }
  // Silent for 5 s (past the timeout), then an attacker replays the whole old stream.
  std::int64_t now = 100 * kPeriod + 5000000;
  h.tick(now);
  for (const auto& d : old) h.deliver(d, now += 1000);
  EXPECT_EQ(h.sensor(0).replayed, 100u);
  EXPECT_EQ(h.sensor(0).received, 100u);
  // The sensor restarts: sequence from 0 again, but its clock went on. Accepted.
  for (int i = 0; i < 10; ++i) h.deliver(datagram(0, i, 200 * kPeriod + i * kPeriod, 0.0, 1, &k), now += kPeriod);
  EXPECT_EQ(h.sensor(0).received, 110u);
  EXPECT_EQ(h.sensor(0).replayed, 100u);
}

TEST(Engine, SensorsBoundToASourceAddressAreOnlyTakenFromIt) {
  ServerOptions o = Harness::make_options();
  Rig rig;
  rig.sensors[0] = Transform();
  rig.sensors[1] = Transform();
  rig.sources[0] = "10.0.0.5";
  rig.sources[1] = "[fd00::7]:9000";
  o.rig = rig;
  Harness h(o);
  for (int i = 0; i < 4; ++i) {
    const std::int64_t t = i * kPeriod;
    h.deliver(datagram(0, i, t, 0.0), t + 100, "10.0.0.5:40000");
    h.deliver(datagram(0, i + 100, t, 0.0), t + 100, "10.0.0.6:40000");
    h.deliver(datagram(1, i, t, 0.0), t + 100, "[fd00::7]:9000");
    h.deliver(datagram(1, i + 100, t, 0.0), t + 100, "[fd00::7]:9001");
  }
  EXPECT_EQ(h.sensor(0).received, 4u);
  EXPECT_EQ(h.sensor(0).wrong_source, 4u);
  EXPECT_EQ(h.sensor(1).received, 4u);
  EXPECT_EQ(h.sensor(1).wrong_source, 4u);
  rig.sources[1] = "sensor-pc-1";  // a host name: the rig names machines by address
  o.rig = rig;
  EXPECT_THROW(Engine e(o), std::invalid_argument);
}

// A third sensor at 10x the rate, or one whose timestamps jump by an hour either way, must not
// change what the two good sensors' frames become: each pair is fused together, none is late.
TEST(Engine, AFastOrJumpingSensorDoesNotDisturbTheOthers) {
  for (int mode = 0; mode < 3; ++mode) {
    ServerOptions o = Harness::make_options();
    o.method = FusionMethod::Average;
    Harness h(o);
    const int frames = 90;
    std::uint32_t seq2 = 0;
    std::vector<std::pair<std::int64_t, std::vector<std::uint8_t>>> arrivals;
    for (int i = 0; i < frames; ++i) {
      const std::int64_t t = 1000000 + i * kPeriod;
      if (mode == 0)
        for (int k = 0; k < 10; ++k)  // 300 Hz, a person 3 m away
          arrivals.emplace_back(t + k * kPeriod / 10 + 50, datagram(2, seq2++, clock_of(2, t + k * kPeriod / 10), 3.0));
      else {
        const std::int64_t jump = (i / 10) % 2 ? (mode == 1 ? 3600000000LL : -3600000000LL) : 0;
        arrivals.emplace_back(t + 50, datagram(2, seq2++, clock_of(2, t) + jump, 3.0));
      }
      arrivals.emplace_back(t + 1000, datagram(0, i, clock_of(0, t), 0.0));
      arrivals.emplace_back(t + 1500, datagram(1, i, clock_of(1, t), 0.02));
    }
    std::stable_sort(arrivals.begin(), arrivals.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [when, d] : arrivals) h.deliver(d, when);
    h.flush(1000000 + frames * kPeriod + 100000);
    EXPECT_EQ(h.sensor(0).late, 0u) << "mode " << mode;
    EXPECT_EQ(h.sensor(1).late, 0u) << "mode " << mode;
    EXPECT_EQ(fused_from_both(h.fused), frames) << "mode " << mode;
  }
}

TEST(ServerSettings, TheOptionTableDrivesHelpConfigAndApply) {
  const std::string help = server_options_help();
  for (const ServerOption& o : server_options()) {
    EXPECT_NE(help.find("--" + o.name + (o.metavar.empty() ? "" : " " + o.metavar)), std::string::npos) << o.name;
    if (o.default_value.empty()) continue;
    ServerSettings a;  // a default reads back as a valid value, on the command line and in a config file
    EXPECT_NO_THROW(a.apply(o.name, o.default_value)) << o.name;
    std::string key = o.name;
    std::replace(key.begin(), key.end(), '-', '_');
    ServerSettings b;
    EXPECT_NO_THROW(b.apply_config("{\"" + key + "\": \"" + o.default_value + "\"}", "test")) << o.name;
  }
  EXPECT_NE(help.find("--sync-window MS          groups: frames captured within this of each other are one frame\n"
                      "                            (default 12)"),
            std::string::npos);
  ServerSettings s;
  s.apply("sync-window", "7.5");
  s.apply_config(R"({"max_wait": 250, "output": ["udp://127.0.0.1:1", "udp://127.0.0.1:2"], "spin": true})", "test");
  EXPECT_EQ(s.options.sync_window_ms, 7.5);
  EXPECT_EQ(s.options.max_wait_ms, 250.0);
  EXPECT_EQ(s.options.outputs.size(), 2u);
  EXPECT_TRUE(s.options.spin);
  EXPECT_THROW(s.apply("frobnicate", "1"), std::invalid_argument);
  EXPECT_THROW(s.apply("max-wait", "soon"), std::invalid_argument);
  EXPECT_THROW(s.apply_config(R"({"max_wait": [1, 2]})", "test"), std::invalid_argument);
  EXPECT_THROW(s.apply_config(R"({"help": true})", "test"), std::invalid_argument);
}

TEST(ServerStats, JsonRoundTrip) {
  Harness h;
  for (int i = 0; i < 5; ++i) h.deliver(datagram(3, i, i * kPeriod, 0.0), i * kPeriod + 100);
  h.deliver(std::vector<std::uint8_t>(30, 7), 10 * kPeriod);
  ServerStats st = h.server.stats();
  st.recording_error = "disk \"full\"";
  st.latency_p99_us = 123.5;
  const ServerStats back = ServerStats::from_json(st.to_json());
  EXPECT_EQ(back.to_json(), st.to_json());
  ASSERT_EQ(back.sensors.size(), 1u);
  EXPECT_EQ(back.sensors[0].sensor_id, 3);
  EXPECT_EQ(back.sensors[0].received, 5u);
  EXPECT_EQ(back.malformed_unattributed, 1u);
  EXPECT_THROW(ServerStats::from_json("{\"fused_frames\": \"many\"}"), std::invalid_argument);
}

TEST(ServerSettings, ArgumentsReadAConfigFileAndTheirListsReplaceItsLists) {
  const std::string path = ::testing::TempDir() + "mvmocap_server_config.json";
  std::ofstream(path) << R"({"output": ["udp://127.0.0.1:1", "udp://127.0.0.1:2"], "raw_output": "udp://127.0.0.1:3",
                            "max_wait": 99})";
  ServerSettings a;
  a.apply_arguments({{"config", path}});
  EXPECT_EQ(a.options.outputs.size(), 2u);
  EXPECT_EQ(a.options.max_wait_ms, 99.0);
  ServerSettings b;
  b.apply_arguments({{"config", path}, {"output", "udp://127.0.0.1:4"}, {"output", "udp://127.0.0.1:5"},
                     {"max-wait", "10"}, {"spin", "true"}});
  EXPECT_EQ(b.options.outputs, (std::vector<std::string>{"udp://127.0.0.1:4", "udp://127.0.0.1:5"}));
  EXPECT_EQ(b.options.raw_outputs, std::vector<std::string>{"udp://127.0.0.1:3"});  // not given: the file's
  EXPECT_EQ(b.options.max_wait_ms, 10.0);
  EXPECT_TRUE(b.options.spin);
  EXPECT_THROW(ServerSettings().apply_arguments({{"config", path + ".missing"}}), IoError);
  std::remove(path.c_str());
}

TEST(Engine, SensorsOfTwoModelsFuseIntoTheServersModelByJointNames) {
  // Output Azure Kinect's 32 joints; sensor 0 sends them, sensor 1 (the rig says) Kinect v2's 25.
  const SkeletonModel az = azure_kinect(), kv2 = kinect_v2();
  ServerOptions o = Harness::make_options();
  o.model = "azure_kinect";
  o.rig = sensor_1_a_metre_along_x();
  o.rig->models[1] = "kinect_v2";
  Harness h(o);
  const std::vector<int> of_kv2 = joint_mapping(az, kv2);  // per Kinect v2 joint, the Azure one
  auto frame = [&](int sensor, std::uint32_t seq, int joints, double dx) {
    Frame f;
    f.sensor_id = static_cast<std::uint16_t>(sensor);
    f.sequence = seq;
    f.timestamp_us = seq * kPeriod;
    f.joints = joints;
    f.body_ids = {7};
    for (int j = 0; j < joints; ++j) {
      const int n = joints == 32 ? j : of_kv2[j];  // the same place of the body in both
      f.positions.insert(f.positions.end(), {0.05 * n + dx, 1.0, 2.0});
    }
    f.states.assign(joints, 2);
    return encode_frame(f);
  };
  for (std::uint32_t i = 0; i < 5; ++i) {
    h.deliver(frame(0, i, 32, 0.0), i * kPeriod + 100);
    h.deliver(frame(1, i, 25, -1.0 + 0.02), i * kPeriod + 200);  // 2 cm off, in its own frame
  }
  ASSERT_FALSE(h.fused.empty());
  const Frame& f = h.fused.back();
  ASSERT_EQ(f.joints, 32);
  ASSERT_EQ(f.bodies(), 1);
  for (int n = 0; n < 32; ++n) {
    const bool shared = std::find(of_kv2.begin(), of_kv2.end(), n) != of_kv2.end();
    // A joint both models have: the mean of the two; NOSE, eyes, ears, clavicles: sensor 0's alone.
    EXPECT_NEAR(f.positions[3 * n], 0.05 * n + (shared ? 0.01 : 0.0), 1e-6) << az.joint_names()[n];
    EXPECT_EQ(f.states[n], 2);
  }
  EXPECT_EQ(h.sensor(1).rejected, 0u);
  // Sensor 1 sending 32 joints: not its model's; rejected, and said so naming it.
  h.deliver(frame(1, 5, 32, -1.0), 5 * kPeriod + 200);
  EXPECT_EQ(h.sensor(1).rejected, 1u);
  EXPECT_TRUE(std::any_of(h.log.begin(), h.log.end(), [](const std::string& l) {
    return l == "sensor 1: frames rejected (32 joints, its model 'kinect_v2' in the rig has 25)";
  }));
  // A rig model that does not load is named with its sensor.
  ServerOptions bad = o;
  bad.rig->models[1] = "no_such_model.json";
  try {
    Engine e(bad);
    FAIL() << "a bad rig model was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rig: sensor 1's model: "), std::string::npos) << e.what();
  }
}

// The clock estimator on its own: arrivals = send instant on the sensor clock + offset + delay.
namespace {
struct ClockRun {
  detail::SensorClock clock;
  std::int64_t window = 30000000;
  std::vector<detail::SensorClock::Sample> samples;
  std::uint64_t rng = 1;
  std::int64_t jitter() {  // 0..3 ms of network delay above the 1 ms minimum, most of it small
    rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
    const double u = static_cast<double>(rng >> 11) / 9007199254740992.0;
    return 1000 + static_cast<std::int64_t>(3000.0 * u * u * u);
  }
};
}  // namespace

TEST(SensorClock, LatencyIsNotTakenForOffset) {
  // 250 ms from capture to send: the offset is the clock difference and the network delay only.
  ClockRun r;
  const std::int64_t offset = 7000000;  // server - sensor
  for (int i = 0; i < 300; ++i) {
    const std::int64_t server_capture = 1000000 + i * kPeriod;
    const std::int64_t sent = server_capture + 250000 - offset;  // on the sensor's clock
    r.clock.add(server_capture + 250000 + r.jitter(), sent, r.window);
  }
  EXPECT_NEAR(static_cast<double>(r.clock.offset(1000000 + 300 * kPeriod)), offset + 1000.0, 300.0);
  // A capture timestamp moves to its true instant, not 250 ms late.
  const std::int64_t capture_sensor = 1000000 + 299 * kPeriod - offset;
  EXPECT_NEAR(static_cast<double>(r.clock.to_server(capture_sensor, 1000000 + 300 * kPeriod)),
              1000000.0 + 299 * kPeriod, 1500.0);
}

TEST(SensorClock, FollowsADriftOf50Ppm) {
  ClockRun r;
  const double ppm = 50.0;  // the sensor's clock slow by 50 ppm: 3 ms a minute
  double worst = 0.0;
  for (int i = 0; i < 30 * 120; ++i) {  // two minutes at 30 Hz
    const std::int64_t t = i * kPeriod;
    const std::int64_t sent = t - static_cast<std::int64_t>(std::llround(t * ppm * 1e-6)) - 5000000;
    const std::int64_t now = t + r.jitter();
    ASSERT_NE(r.clock.add(now, sent, r.window), detail::SensorClock::Sample::Stepped) << i;
    const double truth = static_cast<double>(t - sent) + 1000.0;
    if (t > 20000000) worst = std::max(worst, std::abs(static_cast<double>(r.clock.offset(now)) - truth));
  }
  EXPECT_TRUE(r.clock.drift_known());
  EXPECT_NEAR(r.clock.drift_ppm(), ppm, 5.0);
  EXPECT_LT(worst, 500.0);  // microseconds, after the fit has 20 s of data
}

TEST(SensorClock, AStepIsFoundAndRecoveredWithinASecond) {
  for (const std::int64_t step : {std::int64_t{-200000}, std::int64_t{200000}, std::int64_t{-3600000000LL},
                                  std::int64_t{3600000000LL}}) {
    ClockRun r;
    std::int64_t offset = 1000000, stepped_at = -1;
    for (int i = 0; i < 30 * 20; ++i) {
      const std::int64_t t = i * kPeriod;
      if (i == 30 * 10) offset += step;  // the sensor's clock set back (step > 0) or ahead
      const std::int64_t now = t + r.jitter();
      const auto sample = r.clock.add(now, t - offset, r.window);
      if (sample == detail::SensorClock::Sample::Stepped) {
        EXPECT_EQ(stepped_at, -1) << "one step, found once";
        stepped_at = t;
        EXPECT_NEAR(static_cast<double>(r.clock.step_us()), static_cast<double>(step), 5000.0);
      }
      // After the first frame of a step back (which could be one delayed datagram), held out until found.
      if (i > 30 * 10 && stepped_at < 0) EXPECT_NE(sample, detail::SensorClock::Sample::Fine) << i;
      if (i >= 30 * 11) EXPECT_NEAR(static_cast<double>(r.clock.offset(now)), offset + 1000.0, 3000.0) << step;
    }
    ASSERT_GE(stepped_at, 0) << step;
    EXPECT_LT(stepped_at - 10 * 30 * kPeriod, 1000000) << step;
  }
}

TEST(SensorClock, AClockOnePercentFastIsFollowedAndMemoryStaysBounded) {
  ClockRun r;
  for (int i = 0; i < 30 * 60; ++i) {
    const std::int64_t t = i * kPeriod;
    const std::int64_t sent = t + t / 100;  // 1 % fast
    const std::int64_t now = t + r.jitter();
    ASSERT_NE(r.clock.add(now, sent, r.window), detail::SensorClock::Sample::Stepped) << i;
  }
  EXPECT_NEAR(r.clock.drift_ppm(), -10000.0, 200.0);
  const std::int64_t t = 30 * 60 * kPeriod;
  EXPECT_NEAR(static_cast<double>(r.clock.offset(t)), static_cast<double>(-t / 100) + 1000.0, 2000.0);
  // A flood: 100 kHz for 60 s keeps at most one bucket per 100 ms of the window.
  detail::SensorClock flood;
  for (std::int64_t a = 0; a < 60000000; a += 10) flood.add(a, a - 5, 30000000);
  EXPECT_LE(flood.buckets(), 301u);
}

TEST(Engine, TwoLatenciesAreFusedAtTheirCaptureInstants) {
  // Sensor 0: a Kinect v2 at 60 ms, sensor 1: an Azure Kinect at 250 ms, clocks 3 s apart, both
  // seeing one person walk at 1 m/s. Version 2 datagrams: fused frames pair equal captures. (The
  // groups wait long enough for the slower tracker: grouping is not what this tests.)
  ServerOptions o;
  o.max_wait_ms = 300.0;
  Harness h(o);
  const std::int64_t latency[2] = {60000, 250000}, clock_minus_server[2] = {0, 3000000};
  std::vector<std::pair<std::int64_t, int>> events;  // (arrival, sensor*10000 + frame)
  for (int frame = 0; frame < 90; ++frame)
    for (int s = 0; s < 2; ++s) events.push_back({frame * kPeriod + latency[s] + 1000 + 100 * s, s * 10000 + frame});
  std::sort(events.begin(), events.end());
  for (const auto& [arrival, code] : events) {
    const int s = code / 10000, frame = code % 10000;
    const std::int64_t capture = frame * kPeriod;
    const double x = 1.0 * static_cast<double>(capture) * 1e-6;  // where the person was at its capture
    h.deliver(datagram(s, frame, capture + clock_minus_server[s], x, 1, nullptr,
                       static_cast<std::uint32_t>(latency[s])), arrival);
  }
  h.flush(100 * kPeriod + 400000);
  for (int s = 0; s < 2; ++s) {
    EXPECT_NEAR(static_cast<double>(h.sensor(s).clock_offset_us), -clock_minus_server[s] + 1000.0 + 100 * s, 200.0);
    EXPECT_NEAR(h.sensor(s).latency_p50_us, static_cast<double>(latency[s]), 1.0);
    EXPECT_EQ(h.sensor(s).protocol_version, 2);
  }
  int both = 0;
  for (const Frame& f : h.fused) {
    ASSERT_EQ(f.bodies(), 1);
    // The fused position is the mean of both sensors' views, where the person was at the fused
    // frame's instant (its timestamp is the capture + the 1 ms least network delay): frames paired
    // one period apart would be 17 mm off, paired by arrival (190 ms apart) 95 mm.
    const double expected = static_cast<double>(f.timestamp_us - 1000) * 1e-6;
    if (std::abs(f.positions[0] - test::standing(kinect_v2())[0] - expected) < 2e-4) ++both;
  }
  EXPECT_GE(both, 80);
}

TEST(Engine, AVersion1SensorIsSaidOnceToHaveItsLatencyInItsOffset) {
  Harness h;
  for (int i = 0; i < 10; ++i) h.deliver(datagram(0, i, i * kPeriod, 0.0, 1, nullptr, 0, 1), i * kPeriod + 80000);
  EXPECT_EQ(std::count_if(h.log.begin(), h.log.end(),
                          [](const std::string& l) { return l.find("sensor 0 sends protocol version 1") != std::string::npos; }),
            1);
  EXPECT_EQ(h.sensor(0).protocol_version, 1);
  EXPECT_EQ(h.sensor(0).latency_p50_us, -1.0);
  EXPECT_NEAR(static_cast<double>(h.sensor(0).clock_offset_us), 80000.0, 1.0);  // latency and delay together
}

TEST(Engine, AClockStepIsLoggedNamingTheSensor) {
  Harness h;
  std::int64_t offset = 0;
  for (int i = 0; i < 90; ++i) {
    if (i == 45) offset = -3600000000LL;  // the sensor's clock jumps an hour ahead
    for (int s = 0; s < 2; ++s)
      h.deliver(datagram(s, i, i * kPeriod - (s == 1 ? offset : 0), 0.0, 1, nullptr, 20000), i * kPeriod + 21000 + 100 * s);
  }
  const auto said = std::find_if(h.log.begin(), h.log.end(), [](const std::string& l) {
    return l.find("sensor 1: its clock stepped ahead by 3600000.0 ms") != std::string::npos;
  });
  EXPECT_NE(said, h.log.end());
  EXPECT_EQ(h.sensor(1).clock_steps, 1u);
  EXPECT_EQ(h.sensor(0).clock_steps, 0u);
  EXPECT_GE(h.fused.size(), 85u);
  for (std::size_t i = 60; i < h.fused.size(); ++i) EXPECT_NEAR(h.fused[i].positions[0], test::standing(kinect_v2())[0], 1e-6);
}

// Fusion at output instants (--fuse-at instants): sensors at their own rates and phases, one
// person walking along x at 1 m/s. Each sensor's datagram arrives 1 ms after its capture (the
// clock offset takes that 1 ms for the sensor's clock: a fused frame at t shows the body at t - 1 ms).
namespace {
constexpr double kSpeed = 1e-6;  // metres per microsecond along x

struct Walker {
  struct Sensor {
    double rate;
    std::int64_t phase;
    std::uint32_t seq = 0;
    std::int64_t latency = 0;  // its tracker's, capture to send (given as the datagram's age)
  };
  std::vector<Sensor> sensors;
  std::int64_t start = 1'000'000;
  std::vector<std::uint8_t> frame(int k, std::int64_t capture) {
    return datagram(k, sensors[k].seq++, clock_of(k, capture), kSpeed * static_cast<double>(capture - start), 1,
                    nullptr, static_cast<std::uint32_t>(sensors[k].latency));
  }
  // Called with each engine output and the time it came (before the harness takes it).
  std::function<void(const EngineOutput&, std::int64_t)> seen = [](const EngineOutput&, std::int64_t) {};
  // Every capture in [from, to) of the sensors `on` says are on, delivered in arrival order, ticked every ms.
  template <class On>
  void run(Harness& h, std::int64_t from, std::int64_t to, On on) {
    auto take = [&](const EngineOutput& out, std::int64_t t) {
      seen(out, t);
      h.take(out);
    };
    std::vector<std::tuple<std::int64_t, int, std::int64_t>> events;  // arrival, sensor, capture
    for (int k = 0; k < static_cast<int>(sensors.size()); ++k) {
      const double period = 1e6 / sensors[k].rate;
      for (int i = 0;; ++i) {
        const auto c = start + sensors[k].phase + static_cast<std::int64_t>(std::llround(i * period));
        if (c >= to) break;
        if (c >= from && on(k, c)) events.emplace_back(c + sensors[k].latency + 1000, k, c);
      }
    }
    std::sort(events.begin(), events.end());
    std::int64_t now = from;
    for (const auto& [arrival, k, c] : events) {
      for (; now + 1000 < arrival; now += 1000) take(h.server.tick(now), now);
      now = arrival;
      const auto d = frame(k, c);
      take(h.server.receive(d.data(), d.size(), now), now);
    }
    for (; now < to + 200000; now += 1000) take(h.server.tick(now), now);
  }
};

ServerOptions at_instants(double latency_ms = 50.0) {
  ServerOptions o;
  o.method = FusionMethod::Average;
  o.fuse_at = ServerOptions::FuseAt::Instants;
  o.latency_ms = latency_ms;
  return o;
}

// The fused person's x against the truth at the fused frame's own instant (standing pose at x 0).
double worst_error(const std::vector<Frame>& fused, std::int64_t start) {
  const std::vector<double> standing = test::standing(kinect_v2());
  double worst = 0.0;
  for (const Frame& f : fused) {
    EXPECT_EQ(f.bodies(), 1);
    const double x = kSpeed * static_cast<double>(f.timestamp_us - 1000 - start);
    for (int j = 0; j < 25; ++j) {
      worst = std::max(worst, std::abs(f.positions[3 * j] - standing[3 * j] - x));
      worst = std::max(worst, std::abs(f.positions[3 * j + 1] - standing[3 * j + 1]));
    }
  }
  return worst;
}

void expect_one_per_instant(const std::vector<Frame>& fused, std::int64_t period) {
  for (std::size_t i = 1; i < fused.size(); ++i) EXPECT_NEAR(fused[i].timestamp_us - fused[i - 1].timestamp_us, period, 1) << i;
}
}  // namespace

TEST(EngineInstants, FreeRunningSensorsGiveOneExactFusedFramePerInstant) {
  Harness h(at_instants());
  Walker w{{{30.0, 0}, {30.0, 11000}, {30.0, 22000}}};
  w.run(h, w.start, w.start + 3'000'000, [](int, std::int64_t) { return true; });
  // 90 captures each: one fused frame per instant of sensor 0's grid (the first one's grid), not 270.
  EXPECT_GE(h.fused.size(), 88u);
  EXPECT_LE(h.fused.size(), 91u);
  expect_one_per_instant(h.fused, 33333);
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);  // linear motion: interpolation is exact
}

TEST(EngineInstants, MixedRatesFuseAtTheFastestSensorsRate) {
  Harness h(at_instants());
  Walker w{{{30.0, 0}, {30.0, 11000}, {15.0, 22000}}};
  w.run(h, w.start, w.start + 3'000'000, [](int, std::int64_t) { return true; });
  EXPECT_GE(h.fused.size(), 88u);
  EXPECT_LE(h.fused.size(), 91u);
  expect_one_per_instant(h.fused, 33333);
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);
  // A 5 fps sensor beside a 30 fps one: bridged between its frames 200 ms apart, at 30 Hz.
  Harness h5(at_instants());
  Walker w5{{{30.0, 0}, {5.0, 22000}}};
  w5.run(h5, w5.start, w5.start + 3'000'000, [](int, std::int64_t) { return true; });
  EXPECT_GE(h5.fused.size(), 88u);
  expect_one_per_instant(h5.fused, 33333);
  EXPECT_LT(worst_error(h5.fused, w5.start), 1e-5);
  // An explicit rate: 60 Hz out of 30 fps sensors.
  ServerOptions o = at_instants();
  o.rate_hz = 60.0;
  Harness h60(o);
  Walker w60{{{30.0, 0}, {30.0, 11000}, {15.0, 22000}}};
  w60.run(h60, w60.start, w60.start + 3'000'000, [](int, std::int64_t) { return true; });
  EXPECT_GE(h60.fused.size(), 176u);
  EXPECT_LE(h60.fused.size(), 182u);
  expect_one_per_instant(h60.fused, 16667);
  EXPECT_LT(worst_error(h60.fused, w60.start), 1e-5);
}

TEST(EngineInstants, ASensorSilentForHalfASecondIsLeftOutAndTakenBack) {
  Harness h(at_instants());
  Walker w{{{30.0, 0}, {30.0, 11000}, {30.0, 22000}}};
  const std::int64_t gap_from = w.start + 1'000'000, gap_to = w.start + 1'500'000;
  w.run(h, w.start, w.start + 3'000'000, [&](int k, std::int64_t c) { return k != 1 || c < gap_from || c >= gap_to; });
  EXPECT_GE(h.fused.size(), 88u);
  EXPECT_LE(h.fused.size(), 91u);
  expect_one_per_instant(h.fused, 33333);
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);
  EXPECT_EQ(h.sensor(1).dropouts, 0u);  // under the 1 s timeout
}

TEST(EngineInstants, PredictionStopsOneFrameIntervalAfterTheLastFrame) {
  Harness h(at_instants(0.0));  // latency 0: every instant predicted to the present
  Walker w{{{30.0, 0}}};
  w.run(h, w.start, w.start + 1'000'000, [](int, std::int64_t) { return true; });
  ASSERT_FALSE(h.fused.empty());
  const std::int64_t last_capture = w.start + std::llround(29e6 / 30) + 1000;  // its last frame, server clock
  EXPECT_LE(h.fused.back().timestamp_us, last_capture + 33333 + 1);
  EXPECT_GT(h.fused.back().timestamp_us, last_capture);  // predicted past it
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);        // linear motion: prediction exact too
  // Predicted frames carry lowered confidence.
  bool lowered = false;
  for (const Frame& f : h.fused)
    if (!f.confidence.empty() && f.confidence[0] < 0.99) lowered = true;
  EXPECT_TRUE(lowered);
}

TEST(EngineInstants, AFloodingSensorHoldsABoundedBuffer) {
  Harness h(at_instants(0.0));
  for (int i = 0; i < 20000; ++i) {  // 20 kHz of valid frames for one second
    const auto d = datagram(3, i, 1'000'000 + i * 50, 0.0);
    h.take(h.server.receive(d.data(), d.size(), 1'001'000 + i * 50));
    EXPECT_LE(h.server.stats().sensors[0].buffered, 64u);
  }
  h.tick(2'500'000);
  EXPECT_LE(h.fused.size(), 62u);  // at most 60 Hz out however fast a sensor sends
  EXPECT_GE(h.fused.size(), 58u);
  EXPECT_TRUE(std::any_of(h.log.begin(), h.log.end(), [](const std::string& l) {
    return l.find("sensor 3 sends 20000 frames/s") != std::string::npos;
  }));
}

TEST(EngineInstants, PeopleArrivingAndLeavingAreFused) {
  Harness h(at_instants());
  for (int i = 0; i < 60; ++i) {
    const std::int64_t t = 1'000'000 + i * kPeriod;
    const int bodies = (i >= 20 && i < 40) ? 2 : 1;  // a second person for 20 frames
    for (int k = 0; k < 2; ++k) {
      const auto d = datagram(k, i, clock_of(k, t + k * 11000), 0.0, bodies);
      for (std::int64_t now = t + k * 11000; now < t + k * 11000 + 1000; now += 500) h.tick(now);
      h.take(h.server.receive(d.data(), d.size(), t + k * 11000 + 1000));
    }
  }
  h.flush(4'000'000);
  int two = 0;
  for (const Frame& f : h.fused) two += f.bodies() == 2;
  EXPECT_GE(two, 18);
  EXPECT_LE(two, 21);
  EXPECT_GE(h.fused.size(), 58u);
  EXPECT_LE(h.fused.size(), 61u);
}

TEST(EngineInstants, APauseIsNotTakenForTheFrameIntervalAndFlushLeavesNothingWaiting) {
  Harness h(at_instants());
  Walker w{{{60.0, 0}, {60.0, 5000}}};
  const auto first = w.frame(0, w.start);  // one frame, then 0.7 s of nothing, then 60 fps
  h.take(h.server.receive(first.data(), first.size(), w.start + 1000));
  w.sensors[0].seq = 1;
  w.run(h, w.start + 700'000, w.start + 1'700'000, [](int, std::int64_t) { return true; });
  ASSERT_GE(h.fused.size(), 58u);
  std::vector<Frame> stream(h.fused.end() - 58, h.fused.end());
  expect_one_per_instant(stream, 16667);
  EXPECT_LT(worst_error(stream, w.start), 1e-5);
  h.flush(w.start + 2'000'000);
  EXPECT_EQ(h.server.next_deadline(), std::numeric_limits<std::int64_t>::max());
}

TEST(EngineInstants, AutoLatencyWaitsForEachSensorsFrameAfterTheInstantAndNoLonger) {
  // Trackers of 60 / 60 / 250 ms (Kinect v2s and an Azure Kinect): at the default (auto) latency
  // every instant waits for the slow sensor's frame after it, so all three are interpolated
  // (exact on linear motion) and each goes out within one interval + 5 ms of that frame.
  ServerOptions o = at_instants();
  o.latency_ms = ServerOptions::kLatencyAuto;
  Harness h(o);
  Walker w{{{30.0, 0, 0, 60000}, {30.0, 11000, 0, 60000}, {30.0, 22000, 0, 250000}}};
  std::vector<std::int64_t> behind;  // out - instant
  w.seen = [&](const EngineOutput& out, std::int64_t t) {
    for (const EngineOutput::Fused& f : out.fused) behind.push_back(t - f.frame.timestamp_us);
  };
  w.run(h, w.start, w.start + 3'000'000, [](int, std::int64_t) { return true; });
  ASSERT_GE(h.fused.size(), 85u);
  expect_one_per_instant(h.fused, 33333);
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);
  for (const Frame& f : h.fused) EXPECT_EQ(f.bodies(), 1);
  const std::int64_t bound = 250000 + 1000 + 33334 + 5000;  // the slow sensor's delay + one interval + slack
  for (std::size_t i = 0; i < behind.size(); ++i) EXPECT_LE(behind[i], bound) << i;
  std::sort(behind.begin(), behind.end());
  EXPECT_GE(behind[behind.size() / 2], 250000);  // it did wait for the slow sensor
}

TEST(EngineInstants, AutoLatencyStopsWaitingForASilentSensorAfterOneInterval) {
  ServerOptions o = at_instants();
  o.latency_ms = ServerOptions::kLatencyAuto;
  Harness h(o);
  Walker w{{{30.0, 0}, {30.0, 11000}, {30.0, 22000}}};
  const std::int64_t gap_from = w.start + 1'000'000, gap_to = w.start + 1'900'000;
  // Sensor 2 silent for 0.9 s (under the 1 s timeout): the others' instants go out at their own
  // pace, not held until the timeout.
  std::int64_t worst = 0;
  w.seen = [&](const EngineOutput& out, std::int64_t t) {
    for (const EngineOutput::Fused& f : out.fused)
      if (f.frame.timestamp_us > gap_from + 100'000 && f.frame.timestamp_us < gap_to - 100'000)
        worst = std::max(worst, t - f.frame.timestamp_us);
  };
  w.run(h, w.start, w.start + 3'000'000, [&](int k, std::int64_t c) { return k != 2 || c < gap_from || c >= gap_to; });
  EXPECT_GT(worst, 0);
  EXPECT_LE(worst, 33334 + 1000 + 1000);  // the slower of the two left: its next frame, one tick
  EXPECT_GE(h.fused.size(), 85u);
  expect_one_per_instant(h.fused, 33333);
  EXPECT_LT(worst_error(h.fused, w.start), 1e-5);
}

TEST(BodiesAtInstants, TheEnginesRuleOnArrays) {
  // Frames at 30 fps from 10 ms, x = frame index; instants every 10 ms from 0.
  std::vector<std::int64_t> capture;
  std::vector<double> positions;
  std::vector<std::uint8_t> states;
  for (int f = 0; f < 10; ++f) {
    capture.push_back(10000 + std::llround(f * 1e6 / 30));
    positions.insert(positions.end(), {static_cast<double>(f), 1.0, 2.0, static_cast<double>(f), 0.0, 0.0});
    states.insert(states.end(), {2, static_cast<std::uint8_t>(f == 5 ? 1 : 2)});
  }
  std::vector<std::int64_t> instants;
  for (int k = 0; k < 45; ++k) instants.push_back(k * 10000);
  const BodiesAtInstants r = bodies_at_instants(capture, positions, states, 2, instants);
  ASSERT_EQ(r.kind.size(), 45u);
  EXPECT_EQ(r.kind[0], BodiesAtInstants::None);  // before the first frame
  EXPECT_EQ(r.kind[1], BodiesAtInstants::Measured);
  EXPECT_DOUBLE_EQ(r.positions[3 * 2], 0.0);  // at the first frame, as it is
  EXPECT_NEAR(r.positions[3 * 2 * 3], 20000.0 / 33333.33, 1e-4);  // 30 ms: interpolated
  EXPECT_EQ(r.states[2 * 17 + 1], 1);  // between frames 4 and 5: the lower state
  // predicted for at most one interval past the last frame (x = 9 at 310 ms), then none
  EXPECT_EQ(r.kind[32], BodiesAtInstants::Predicted);
  EXPECT_NEAR(r.positions[3 * 2 * 32], 9.0 + 10000.0 / 33333.33, 1e-3);
  EXPECT_EQ(r.kind[35], BodiesAtInstants::None);
  EXPECT_THROW(bodies_at_instants({2, 1}, std::vector<double>(12), std::vector<std::uint8_t>(4), 2, {0}),
               std::invalid_argument);
}
