#include <gtest/gtest.h>
#include <mvmocap/protocol.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "test_helpers.hpp"

using namespace mvmocap;

namespace {

Frame two_bodies() {
  const SkeletonModel m = kinect_v2();
  Frame f;
  f.sensor_id = 7;
  f.sequence = 0xFFFFFFF0u;
  f.timestamp_us = -1234567890123LL;  // any sender clock, even a negative one
  f.joints = 25;
  f.body_ids = {72057594037927936ULL, 5};
  for (int b = 0; b < 2; ++b) {
    std::vector<double> p = test::standing(m, 10.0 * b);
    f.positions.insert(f.positions.end(), p.begin(), p.end());
  }
  f.states.assign(50, 2);
  f.states[3] = 1;
  f.states[30] = 0;
  return f;
}

bool rejects(const std::vector<std::uint8_t>& d, const std::string& fragment) {
  Frame f;
  std::string reason;
  const bool ok = decode_frame(d.data(), d.size(), f, reason);
  EXPECT_FALSE(ok);
  EXPECT_NE(reason.find(fragment), std::string::npos) << reason;
  return !ok;
}

// Rewrites the checksum after a deliberate edit, so that the decoder's other checks are reached.
void reseal(std::vector<std::uint8_t>& d) {
  const std::uint32_t c = crc32(d.data(), d.size() - 4);
  for (int i = 0; i < 4; ++i) d[d.size() - 4 + i] = static_cast<std::uint8_t>(c >> (8 * i));
}

}  // namespace

TEST(Protocol, RoundTripKeepsEverythingToFloatPrecision) {
  const Frame f = two_bodies();
  const std::vector<std::uint8_t> d = encode_frame(f);
  EXPECT_EQ(d.size(), protocol::datagram_size(2, 25, false));
  EXPECT_EQ(d.size(), 24u + 2u * (8u + 25u * 13u) + 4u);
  const Frame g = decode_frame(d.data(), d.size());
  EXPECT_EQ(g.sensor_id, 7);
  EXPECT_EQ(g.sequence, 0xFFFFFFF0u);
  EXPECT_EQ(g.timestamp_us, -1234567890123LL);
  EXPECT_EQ(g.body_ids, f.body_ids);
  EXPECT_EQ(g.states, f.states);
  for (std::size_t i = 0; i < 50; ++i)
    for (int c = 0; c < 3; ++c) {
      if (f.states[i] == 0) EXPECT_TRUE(std::isnan(g.positions[3 * i + c]));
      else EXPECT_NEAR(g.positions[3 * i + c], f.positions[3 * i + c], 1e-6);
    }
}

TEST(Protocol, SixBodiesOf25JointsFitAndTheLimitIsEnforced) {
  EXPECT_LE(protocol::datagram_size(6, 25, true), protocol::kMaxDatagram);
  Frame f;
  f.joints = 64;
  f.body_ids.assign(16, 0);
  f.positions.assign(16 * 64 * 3, 0.0);
  f.states.assign(16 * 64, 2);
  f.confidence.assign(16 * 64, 1.0);
  try {
    encode_frame(f);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at most 8192"), std::string::npos) << e.what();
  }
}

TEST(Protocol, EncoderRejectsBadFrames) {
  Frame f = two_bodies();
  f.positions[3 * 4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(encode_frame(f), std::invalid_argument);
  f = two_bodies();
  f.positions[3 * 30] = std::numeric_limits<double>::infinity();  // NotTracked: fine, sent as 0
  EXPECT_NO_THROW(encode_frame(f));
  f.states[0] = 3;
  EXPECT_THROW(encode_frame(f), std::invalid_argument);
  f = two_bodies();
  f.states.pop_back();
  EXPECT_THROW(encode_frame(f), std::invalid_argument);
}

TEST(Protocol, DecoderNamesWhatIsWrong) {
  const std::vector<std::uint8_t> good = encode_frame(two_bodies());
  EXPECT_TRUE(rejects({good.begin(), good.begin() + 10}, "truncated"));
  EXPECT_TRUE(rejects({good.begin(), good.end() - 1}, "length"));
  auto d = good;
  d[0] = 'X';
  EXPECT_TRUE(rejects(d, "magic"));
  d = good;
  d[4] = 2;
  EXPECT_TRUE(rejects(d, "version"));
  d = good;
  d[5] = protocol::kFlagAuthTag;
  EXPECT_TRUE(rejects(d, "authenticated"));
  d = good;
  d[100] ^= 0x40;
  EXPECT_TRUE(rejects(d, "checksum"));
  d = good;
  d[20] = 200;  // 200 bodies
  reseal(d);
  EXPECT_TRUE(rejects(d, "counts"));
  d = good;
  d[24 + 8 + 25 * 12] = 9;  // first body's first state
  reseal(d);
  EXPECT_TRUE(rejects(d, "not a tracking state"));
  d = good;
  const std::uint32_t nan_bits = 0x7FC00000u;
  for (int i = 0; i < 4; ++i) d[24 + 8 + i] = static_cast<std::uint8_t>(nan_bits >> (8 * i));
  reseal(d);
  EXPECT_TRUE(rejects(d, "NaN"));
}

TEST(Protocol, RandomBytesAndMutationsNeverCrash) {
  std::mt19937 rng(1);
  const std::vector<std::uint8_t> good = encode_frame(two_bodies());
  Frame f;
  std::string reason;
  int accepted = 0;
  for (int round = 0; round < 20000; ++round) {
    std::vector<std::uint8_t> d;
    if (round % 2) {
      d.resize(rng() % 1200);
      for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    } else {
      d = good;
      d.resize(rng() % (good.size() + 8), 0);
      for (int k = 0; k < 3; ++k)
        if (!d.empty()) d[rng() % d.size()] = static_cast<std::uint8_t>(rng());
    }
    accepted += decode_frame(d.data(), d.size(), f, reason);
  }
  // Only the few mutations that left the datagram untouched can pass (the checksum sees the rest).
  EXPECT_LT(accepted, 200);
}

TEST(Protocol, Crc32MatchesTheStandardCheckValue) {
  const std::string s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0xCBF43926u);
}
