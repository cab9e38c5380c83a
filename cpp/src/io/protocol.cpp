#include "mvmocap/protocol.hpp"

#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace mvmocap {
namespace {

constexpr std::uint8_t kMagic[4] = {'M', 'V', 'M', 'C'};
constexpr double kMaxCoordinate = 1000.0;  // metres: anything beyond is not a skeleton

// Slice-by-8 tables: table[0] is the bytewise CRC-32 table, table[k] advances it k more bytes.
using CrcTables = std::array<std::array<std::uint32_t, 256>, 8>;
CrcTables make_crc_tables() {
  CrcTables t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[0][i] = c;
  }
  for (int k = 1; k < 8; ++k)
    for (std::uint32_t i = 0; i < 256; ++i) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xFF];
  return t;
}

// Little-endian stores and loads (the host may be either; memcpy keeps them alignment-safe).
template <typename T>
void put(std::uint8_t*& p, T value) {
  for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(value) >> (8 * i));
  p += sizeof(T);
}
void put_f32(std::uint8_t*& p, float value) {
  std::uint32_t bits;
  std::memcpy(&bits, &value, 4);
  put<std::uint32_t>(p, bits);
}
template <typename T>
T get(const std::uint8_t*& p) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  p += sizeof(T);
  return static_cast<T>(v);
}
float get_f32(const std::uint8_t*& p) {
  const std::uint32_t bits = get<std::uint32_t>(p);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

std::string where(int b, int j) { return "[" + std::to_string(b) + ", " + std::to_string(j) + "]"; }

}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc) {
  static const CrcTables t = make_crc_tables();
  crc = ~crc;
  for (; size >= 8; data += 8, size -= 8) {  // eight bytes per step (the checksum is on every datagram)
    const std::uint32_t lo = crc ^ (data[0] | data[1] << 8 | data[2] << 16 | static_cast<std::uint32_t>(data[3]) << 24);
    const std::uint32_t hi = data[4] | data[5] << 8 | data[6] << 16 | static_cast<std::uint32_t>(data[7]) << 24;
    crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^ t[3][hi & 0xFF] ^
          t[2][(hi >> 8) & 0xFF] ^ t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
  }
  for (; size > 0; ++data, --size) crc = t[0][(crc ^ *data) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

std::size_t protocol::datagram_size(int bodies, int joints, bool confidence, bool tagged, int version) {
  const std::size_t per_body = 8 + static_cast<std::size_t>(joints) * (12 + 1 + (confidence ? 4 : 0));
  return header_size(version) + static_cast<std::size_t>(bodies) * per_body + (tagged ? kTagSize : 0) + kChecksumSize;
}

void encode_frame(const Frame& f, std::vector<std::uint8_t>& out, const AuthKey* key) {
  using namespace protocol;
  const int b = f.bodies(), n = f.joints;
  if (b > kMaxBodies)
    throw std::invalid_argument("body_ids: " + std::to_string(b) + " bodies, at most " + std::to_string(kMaxBodies));
  if (n < 1 || n > kMaxJoints)
    throw std::invalid_argument("joints: " + std::to_string(n) + " per body, must be 1.." + std::to_string(kMaxJoints));
  const std::size_t bn = static_cast<std::size_t>(b) * n;
  if (f.positions.size() != 3 * bn)
    throw std::invalid_argument("positions: " + std::to_string(f.positions.size()) + " values for " +
                                std::to_string(b) + " bodies x " + std::to_string(n) + " joints x 3");
  if (f.states.size() != bn)
    throw std::invalid_argument("states: " + std::to_string(f.states.size()) + " values for " + std::to_string(b) +
                                " bodies x " + std::to_string(n) + " joints");
  const bool conf = !f.confidence.empty();
  if (conf && f.confidence.size() != bn) throw std::invalid_argument("confidence: wrong number of values");
  if (f.timestamp_us > kMaxTimestamp || f.timestamp_us < -kMaxTimestamp)
    throw std::invalid_argument("timestamp_us: " + std::to_string(f.timestamp_us) + " is beyond +-2**60 microseconds");
  if (f.version != kVersion && f.version != kVersionV1)
    throw std::invalid_argument("version: " + std::to_string(f.version) + ", this build writes 1 or 2");
  const std::size_t size = datagram_size(b, n, conf, key != nullptr, f.version);
  if (size > kMaxDatagram)
    throw std::invalid_argument("frame: " + std::to_string(size) + " bytes encoded, the protocol allows at most " +
                                std::to_string(kMaxDatagram) + " (send fewer bodies or joints)");
  for (std::size_t i = 0; i < bn; ++i) {
    const int bi = static_cast<int>(i / n), ji = static_cast<int>(i % n);
    if (f.states[i] > 2)
      throw std::invalid_argument("states" + where(bi, ji) + " = " + std::to_string(f.states[i]) +
                                  " is not a tracking state (0..2)");
    if (f.states[i] == 0) continue;
    for (int c = 0; c < 3; ++c)
      if (!(std::abs(f.positions[3 * i + c]) <= kMaxCoordinate))
        throw std::invalid_argument("positions" + where(bi, ji) + " is NaN, inf or beyond 1000 m but the joint is tracked");
    if (conf && !(std::isfinite(f.confidence[i]) && f.confidence[i] >= 0.0))
      throw std::invalid_argument("confidence" + where(bi, ji) + " must be finite and >= 0");
  }
  const std::size_t start = out.size();
  out.resize(start + size);
  std::uint8_t* p = out.data() + start;
  std::memcpy(p, kMagic, 4);
  p += 4;
  put<std::uint8_t>(p, f.version);
  put<std::uint8_t>(p, (conf ? kFlagConfidence : 0) | (key ? kFlagAuthTag : 0));
  put<std::uint16_t>(p, f.sensor_id);
  put<std::uint32_t>(p, f.sequence);
  put<std::uint64_t>(p, static_cast<std::uint64_t>(f.timestamp_us));
  put<std::uint8_t>(p, static_cast<std::uint8_t>(b));
  put<std::uint8_t>(p, static_cast<std::uint8_t>(n));
  put<std::uint16_t>(p, 0);
  if (f.version >= 2) put<std::uint32_t>(p, f.age_us);
  for (int bi = 0; bi < b; ++bi) {
    put<std::uint64_t>(p, f.body_ids[bi]);
    const std::size_t base = static_cast<std::size_t>(bi) * n;
    for (int j = 0; j < n; ++j)
      for (int c = 0; c < 3; ++c)
        put_f32(p, f.states[base + j] ? static_cast<float>(f.positions[3 * (base + j) + c]) : 0.0f);
    for (int j = 0; j < n; ++j) put<std::uint8_t>(p, f.states[base + j]);
    if (conf)
      for (int j = 0; j < n; ++j) put_f32(p, static_cast<float>(f.confidence[base + j]));
  }
  if (key) {
    key->tag(out.data() + start, size - kTagSize - kChecksumSize, p);
    p += kTagSize;
  }
  put<std::uint32_t>(p, crc32(out.data() + start, size - kChecksumSize));
}

std::vector<std::uint8_t> encode_frame(const Frame& frame, const AuthKey* key) {
  std::vector<std::uint8_t> out;
  encode_frame(frame, out, key);
  return out;
}

bool verify_datagram(const std::uint8_t* data, std::size_t size, const AuthKey& key) {
  using namespace protocol;
  if (size < kMinDatagram || !(data[5] & kFlagAuthTag) || size < header_size(data[4]) + kTagSize + kChecksumSize)
    return false;
  const std::size_t signed_bytes = size - kTagSize - kChecksumSize;
  return key.verify(data, signed_bytes, data + signed_bytes);
}

bool decode_frame(const std::uint8_t* data, std::size_t size, Frame& f, std::string& reason) {
  using namespace protocol;
  if (size < kMinDatagram) {
    reason = "truncated: " + std::to_string(size) + " bytes, a datagram has at least " + std::to_string(kMinDatagram);
    return false;
  }
  if (std::memcmp(data, kMagic, 4) != 0) {
    reason = "bad magic (not an mvmocap datagram)";
    return false;
  }
  const std::uint8_t* p = data + 4;
  const auto version = get<std::uint8_t>(p);
  if (version != kVersion && version != kVersionV1) {
    reason = "unsupported version " + std::to_string(version) + " (this build reads 1 and 2)";
    return false;
  }
  if (size < header_size(version) + kChecksumSize) {
    reason = "truncated: " + std::to_string(size) + " bytes, a version " + std::to_string(version) +
             " datagram has at least " + std::to_string(header_size(version) + kChecksumSize);
    return false;
  }
  const auto flags = get<std::uint8_t>(p);
  if (flags & ~(kFlagConfidence | kFlagAuthTag)) {
    reason = "unknown flags " + std::to_string(flags);
    return false;
  }
  const bool conf = flags & kFlagConfidence, tagged = flags & kFlagAuthTag;
  const auto sensor = get<std::uint16_t>(p);
  const auto sequence = get<std::uint32_t>(p);
  const auto timestamp = static_cast<std::int64_t>(get<std::uint64_t>(p));
  const int b = get<std::uint8_t>(p), n = get<std::uint8_t>(p);
  const auto reserved = get<std::uint16_t>(p);
  const std::uint32_t age = version >= 2 ? get<std::uint32_t>(p) : 0;
  if (b > kMaxBodies || n < 1 || n > kMaxJoints || reserved != 0) {
    reason = "bad counts: " + std::to_string(b) + " bodies of " + std::to_string(n) + " joints";
    return false;
  }
  const std::size_t expected = datagram_size(b, n, conf, tagged, version);
  if (size != expected) {
    reason = "length " + std::to_string(size) + " bytes, the header implies " + std::to_string(expected);
    return false;
  }
  const std::uint8_t* tail = data + size - kChecksumSize;
  if (get<std::uint32_t>(tail) != crc32(data, size - kChecksumSize)) {
    reason = "checksum mismatch (corrupted datagram)";
    return false;
  }
  if (timestamp > kMaxTimestamp || timestamp < -kMaxTimestamp) {
    reason = "timestamp " + std::to_string(timestamp) + " us is beyond +-2^60";
    return false;
  }
  const std::size_t bn = static_cast<std::size_t>(b) * n;
  f.sensor_id = sensor;
  f.sequence = sequence;
  f.timestamp_us = timestamp;
  f.age_us = age;
  f.version = version;
  f.joints = n;
  f.tagged = tagged;
  f.body_ids.resize(b);
  f.positions.resize(3 * bn);
  f.states.resize(bn);
  f.confidence.resize(conf ? bn : 0);
  for (int bi = 0; bi < b; ++bi) {
    f.body_ids[bi] = get<std::uint64_t>(p);
    const std::size_t base = static_cast<std::size_t>(bi) * n;
    for (std::size_t i = 0; i < 3 * static_cast<std::size_t>(n); ++i) f.positions[3 * base + i] = get_f32(p);
    for (int j = 0; j < n; ++j) f.states[base + j] = get<std::uint8_t>(p);
    if (conf)
      for (int j = 0; j < n; ++j) f.confidence[base + j] = get_f32(p);
  }
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < bn; ++i) {
    const int bi = static_cast<int>(i / n), ji = static_cast<int>(i % n);
    if (f.states[i] > 2) {
      reason = "states" + where(bi, ji) + " = " + std::to_string(f.states[i]) + " is not a tracking state";
      return false;
    }
    double* q = &f.positions[3 * i];
    if (f.states[i] == 0) {
      q[0] = q[1] = q[2] = kNaN;  // no data, whatever was sent
      if (conf) f.confidence[i] = 0.0;
      continue;
    }
    if (!(std::abs(q[0]) <= kMaxCoordinate && std::abs(q[1]) <= kMaxCoordinate && std::abs(q[2]) <= kMaxCoordinate)) {
      reason = "positions" + where(bi, ji) + " is NaN, inf or beyond 1000 m but the joint is tracked";
      return false;
    }
    if (conf && !(std::isfinite(f.confidence[i]) && f.confidence[i] >= 0.0)) {
      reason = "confidence" + where(bi, ji) + " is not finite and >= 0";
      return false;
    }
  }
  return true;
}

Frame decode_frame(const std::uint8_t* data, std::size_t size) {
  Frame f;
  std::string reason;
  if (!decode_frame(data, size, f, reason)) throw std::invalid_argument("datagram: " + reason);
  return f;
}

}  // namespace mvmocap
