#include <gtest/gtest.h>
#include <mvmocap/error.hpp>
#include <mvmocap/protocol.hpp>

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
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
  EXPECT_EQ(d.size(), 28u + 2u * (8u + 25u * 13u) + 4u);
  const Frame g = decode_frame(d.data(), d.size());
  EXPECT_EQ(g.version, 2);
  EXPECT_EQ(g.age_us, f.age_us);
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
  d[4] = 3;
  EXPECT_TRUE(rejects(d, "version"));
  d = good;
  d[5] = 0x04;
  EXPECT_TRUE(rejects(d, "unknown flags"));
  d = good;
  d[5] = protocol::kFlagAuthTag;  // says it is signed, but has no room for a tag
  EXPECT_TRUE(rejects(d, "length"));
  d = good;
  d[100] ^= 0x40;
  EXPECT_TRUE(rejects(d, "checksum"));
  d = good;
  d[20] = 200;  // 200 bodies
  reseal(d);
  EXPECT_TRUE(rejects(d, "counts"));
  d = good;
  d[28 + 8 + 25 * 12] = 9;  // first body's first state
  reseal(d);
  EXPECT_TRUE(rejects(d, "not a tracking state"));
  d = good;
  const std::uint32_t nan_bits = 0x7FC00000u;
  for (int i = 0; i < 4; ++i) d[28 + 8 + i] = static_cast<std::uint8_t>(nan_bits >> (8 * i));
  reseal(d);
  EXPECT_TRUE(rejects(d, "NaN"));
}

TEST(Protocol, Version2CarriesTheAgeAtSendAndVersion1StillDecodes) {
  Frame f = two_bodies();
  f.age_us = 250123;
  const std::vector<std::uint8_t> v2 = encode_frame(f);
  ASSERT_EQ(v2[4], 2);
  EXPECT_EQ(v2[24] | v2[25] << 8 | v2[26] << 16 | static_cast<std::uint32_t>(v2[27]) << 24, 250123u);  // offset 24
  const Frame g = decode_frame(v2.data(), v2.size());
  EXPECT_EQ(g.age_us, 250123u);
  EXPECT_EQ(g.version, 2);
  f.version = 1;
  f.age_us = 0;
  const std::vector<std::uint8_t> v1 = encode_frame(f);
  EXPECT_EQ(v1[4], 1);
  EXPECT_EQ(v1.size(), v2.size() - 4);
  EXPECT_EQ(v1.size(), protocol::datagram_size(2, 25, false, false, 1));
  // Version 1 is version 2 without bytes 24..27: the bodies are the same bytes.
  EXPECT_TRUE(std::equal(v1.begin() + 24, v1.end() - 4, v2.begin() + 28));
  const Frame h = decode_frame(v1.data(), v1.size());
  EXPECT_EQ(h.version, 1);
  EXPECT_EQ(h.age_us, 0u);
  EXPECT_EQ(h.timestamp_us, g.timestamp_us);
  EXPECT_EQ(h.states, g.states);
  // The minimum is version 1's 28 bytes; a version-2 header needs 32.
  Frame empty;
  empty.joints = 25;
  empty.version = 1;
  EXPECT_EQ(encode_frame(empty).size(), protocol::kMinDatagram);
  empty.version = 2;
  std::vector<std::uint8_t> e2 = encode_frame(empty);
  EXPECT_EQ(e2.size(), protocol::kMinDatagram + 4);
  EXPECT_TRUE(rejects({e2.begin(), e2.begin() + 30}, "truncated"));
  empty.version = 3;
  EXPECT_THROW(encode_frame(empty), std::invalid_argument);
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

// RFC 4231 test case 2 is a 4-byte key (below our minimum); cases 6 and 7 use 131-byte keys. Test
// case 1's key is 20 bytes of 0x0b: HMAC-SHA256("Hi There").
TEST(Auth, HmacSha256MatchesRfc4231) {
  const AuthKey key(std::vector<std::uint8_t>(20, 0x0b));
  const std::string msg = "Hi There";
  std::uint8_t tag[32];
  key.tag(reinterpret_cast<const std::uint8_t*>(msg.data()), msg.size(), tag);
  std::string hex;
  for (std::uint8_t b : tag) {
    char two[3];
    std::snprintf(two, sizeof two, "%02x", b);
    hex += two;
  }
  EXPECT_EQ(hex, "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  EXPECT_TRUE(key.verify(reinterpret_cast<const std::uint8_t*>(msg.data()), msg.size(), tag));
  tag[31] ^= 1;
  EXPECT_FALSE(key.verify(reinterpret_cast<const std::uint8_t*>(msg.data()), msg.size(), tag));
}

TEST(Auth, SignedDatagramsVerifyOnlyWithTheirKey) {
  const AuthKey key = AuthKey::generate(), other = AuthKey::generate();
  const Frame f = two_bodies();
  const std::vector<std::uint8_t> d = encode_frame(f, &key);
  EXPECT_EQ(d.size(), protocol::datagram_size(2, 25, false, true));
  EXPECT_EQ(d.size(), encode_frame(f).size() + 32);
  const Frame g = decode_frame(d.data(), d.size());
  EXPECT_TRUE(g.tagged);
  EXPECT_EQ(g.body_ids, f.body_ids);
  EXPECT_TRUE(verify_datagram(d.data(), d.size(), key));
  EXPECT_FALSE(verify_datagram(d.data(), d.size(), other));
  const std::vector<std::uint8_t> plain = encode_frame(f);
  EXPECT_FALSE(decode_frame(plain.data(), plain.size()).tagged);
  EXPECT_FALSE(verify_datagram(plain.data(), plain.size(), key));
  // A changed sequence number with a fresh checksum (what a forger can do without the key).
  auto forged = d;
  forged[8] ^= 1;
  reseal(forged);
  EXPECT_NO_THROW(decode_frame(forged.data(), forged.size()));
  EXPECT_FALSE(verify_datagram(forged.data(), forged.size(), key));
}

TEST(Auth, KeyFilesAreParsedStrictly) {
  const std::string k = std::string(64, 'a');
  const auto keys = parse_key_file("# sensors\n\n0 " + k + "\n  12\t" + std::string(32, '0') + "  # comment\n");
  ASSERT_EQ(keys.size(), 2u);
  EXPECT_EQ(keys.at(0).size(), 32u);
  EXPECT_EQ(keys.at(12).hex(), std::string(32, '0'));
  auto fails = [](const std::string& text, const std::string& fragment) {
    try {
      parse_key_file(text, "keys.txt");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("keys.txt line"), std::string::npos) << e.what();
    }
  };
  fails("0\n", "expected");
  fails("x " + k + "\n", "sensor id 'x'");
  fails("65535 " + k + "\n", "0..65534");
  fails("1 " + k + "\n1 " + k + "\n", "has a key already");
  fails("1 abc\n", "odd number");
  fails("1 " + std::string(30, 'a') + "\n", "15 bytes");
  fails("1 " + std::string(31, 'a') + "g\n", "not a hex digit");
  fails("1 " + k + " extra\n", "unexpected 'extra'");
  EXPECT_THROW(AuthKey::generate(8), std::invalid_argument);
}

TEST(Auth, KeyFilesAreWrittenOwnerOnlyAndReadBack) {
  const std::string path = ::testing::TempDir() + "/mvmocap_keys.txt";
  std::map<int, AuthKey> keys{{3, AuthKey::generate()}, {4, AuthKey::generate(64)}};
  save_key_file(path, keys);
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  const auto back = load_key_file(path);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back.at(3).hex(), keys.at(3).hex());
  EXPECT_EQ(back.at(4).hex(), keys.at(4).hex());
  std::remove(path.c_str());
}

TEST(Protocol, Crc32EqualsTheBitwiseDefinitionAtEveryLengthAndChaining) {
  std::mt19937 rng(3);
  std::vector<std::uint8_t> d(300);
  for (auto& b : d) b = static_cast<std::uint8_t>(rng());
  for (std::size_t n = 0; n <= d.size(); ++n) {
    std::uint32_t c = 0xFFFFFFFFu;
    for (std::size_t i = 0; i < n; ++i) {
      c ^= d[i];
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    }
    ASSERT_EQ(crc32(d.data(), n), ~c) << n;
    ASSERT_EQ(crc32(d.data() + n / 3, n - n / 3, crc32(d.data(), n / 3)), ~c) << n;  // in two pieces
  }
}
