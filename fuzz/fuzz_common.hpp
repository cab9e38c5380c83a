#pragma once
// Shared by the fuzz targets: a fixed key, and making an input pass the checksum (and tag), so
// that the fuzzer explores what lies behind them instead of stopping there.
#include <mvmocap/auth.hpp>
#include <mvmocap/protocol.hpp>

#include <cstdint>
#include <vector>

namespace fuzz {

inline const mvmocap::AuthKey& key() {
  static const mvmocap::AuthKey k(std::vector<std::uint8_t>(32, 0x42));
  return k;
}

// Writes a valid tag (when the flags ask for one and there is room) and a valid CRC-32.
inline void seal(std::vector<std::uint8_t>& d) {
  using namespace mvmocap::protocol;
  if (d.size() < kHeaderSizeV1 + kChecksumSize) return;
  if ((d[5] & kFlagAuthTag) && d.size() >= kHeaderSizeV1 + kTagSize + kChecksumSize) {
    const std::size_t signed_bytes = d.size() - kTagSize - kChecksumSize;
    key().tag(d.data(), signed_bytes, d.data() + signed_bytes);
  }
  const std::uint32_t c = mvmocap::crc32(d.data(), d.size() - kChecksumSize);
  for (int i = 0; i < 4; ++i) d[d.size() - 4 + i] = static_cast<std::uint8_t>(c >> (8 * i));
}

}  // namespace fuzz
