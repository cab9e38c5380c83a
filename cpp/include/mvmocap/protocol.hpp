#pragma once
// The wire format of skeleton frames (docs/protocol.md): one UDP datagram per sensor frame,
// little-endian, version 2 (version 1 still read). Encoding checks its input; decoding checks everything and never
// allocates more than the datagram's own size implies.
#include <cstdint>
#include <string>
#include <vector>

#include "mvmocap/auth.hpp"

namespace mvmocap {

namespace protocol {
constexpr std::uint8_t kVersion = 2;             ///< what encoders write by default
constexpr std::uint8_t kVersionV1 = 1;           ///< still read (and written on request)
constexpr std::size_t kHeaderSize = 28;          ///< version 2: version 1's and the uint32 age at send
constexpr std::size_t kHeaderSizeV1 = 24;
constexpr std::size_t kMinDatagram = 28;         ///< bytes: a version-1 header and the checksum
constexpr std::size_t kChecksumSize = 4;
constexpr std::size_t kMaxDatagram = 8192;       ///< bytes; larger frames are refused
constexpr int kMaxBodies = 16;
constexpr int kMaxJoints = 64;
/// |timestamp| limit (microseconds, about 36,000 years): keeps the server's clock arithmetic exact.
constexpr std::int64_t kMaxTimestamp = std::int64_t{1} << 60;
constexpr std::uint16_t kFusedSensorId = 0xFFFF;  ///< the sensor id of a server's fused frames
constexpr std::uint8_t kFlagConfidence = 0x01;   ///< per-joint confidence follows each body's states
constexpr std::uint8_t kFlagAuthTag = 0x02;      ///< an HMAC-SHA256 tag precedes the checksum
constexpr std::size_t kTagSize = 32;
/// Header size of a version (1 or 2).
constexpr std::size_t header_size(int version) { return version == 1 ? kHeaderSizeV1 : kHeaderSize; }
/// Size of a datagram with this content.
std::size_t datagram_size(int bodies, int joints, bool confidence, bool tagged = false, int version = kVersion);
}  // namespace protocol

/// One sensor frame: B bodies of N joints in the sensor's camera space (metres).
struct Frame {
  std::uint16_t sensor_id = 0;
  std::uint32_t sequence = 0;
  std::int64_t timestamp_us = 0;          ///< capture time on the sender's own clock
  /// Version 2: microseconds from capture to sending, on the sender's clock (its pipeline
  /// latency). Decoded from version 1: 0 (unknown).
  std::uint32_t age_us = 0;
  std::uint8_t version = protocol::kVersion;  ///< encoded as (1 or 2); decoded: what it was
  int joints = 0;                         ///< N
  std::vector<std::uint64_t> body_ids;    ///< B
  std::vector<double> positions;          ///< B x N x 3 (float32 on the wire)
  std::vector<std::uint8_t> states;       ///< B x N
  std::vector<double> confidence;         ///< empty, or B x N
  bool tagged = false;                    ///< decoded: it carried an authentication tag (checked by verify_datagram)
  int bodies() const { return static_cast<int>(body_ids.size()); }
};

/// Encodes a frame. Throws std::invalid_argument naming what is wrong: sizes that disagree,
/// counts past the limits, a state outside 0..2, NaN/inf or a coordinate beyond float range
/// where a joint is tracked, or a datagram that would exceed protocol::kMaxDatagram.
/// With a key the datagram is signed (an HMAC-SHA256 tag, docs/protocol.md).
std::vector<std::uint8_t> encode_frame(const Frame& frame, const AuthKey* key = nullptr);
/// Appends the encoding to `out` (no allocation when it has the capacity).
void encode_frame(const Frame& frame, std::vector<std::uint8_t>& out, const AuthKey* key = nullptr);

/// Decodes a datagram into `frame`; returns false and sets `reason` for a bad one (bad magic,
/// version, flags, counts, length, checksum, state or coordinates). Never throws for bad data.
bool decode_frame(const std::uint8_t* data, std::size_t size, Frame& frame, std::string& reason);
/// Throws std::invalid_argument with the reason.
Frame decode_frame(const std::uint8_t* data, std::size_t size);

/// Whether a datagram (already accepted by decode_frame) carries a tag made with `key`.
/// False for an unsigned datagram. Constant time in the tag comparison.
bool verify_datagram(const std::uint8_t* data, std::size_t size, const AuthKey& key);

/// CRC-32 (IEEE 802.3, the one zlib.crc32 computes).
std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace mvmocap
