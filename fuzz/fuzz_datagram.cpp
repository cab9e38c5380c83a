// The datagram decoder and tag check, on raw bytes and on bytes with a valid checksum and tag;
// whatever decodes must survive encode -> decode unchanged.
#include <cmath>
#include <cstring>
#include <string>

#include "fuzz_common.hpp"

using namespace mvmocap;

namespace {

bool same(const Frame& a, const Frame& b) {
  if (a.sensor_id != b.sensor_id || a.sequence != b.sequence || a.timestamp_us != b.timestamp_us ||
      a.joints != b.joints || a.body_ids != b.body_ids || a.states != b.states || a.confidence != b.confidence ||
      a.tagged != b.tagged || a.positions.size() != b.positions.size())
    return false;
  for (std::size_t i = 0; i < a.positions.size(); ++i)
    if (!(a.positions[i] == b.positions[i] || (std::isnan(a.positions[i]) && std::isnan(b.positions[i])))) return false;
  return true;
}

void check(const std::vector<std::uint8_t>& d) {
  Frame f;
  std::string reason;
  if (!decode_frame(d.data(), d.size(), f, reason)) {
    if (reason.empty()) __builtin_trap();  // a rejection always says why
    return;
  }
  if (!f.tagged && verify_datagram(d.data(), d.size(), fuzz::key())) __builtin_trap();  // unsigned never verifies
  const std::vector<std::uint8_t> again = encode_frame(f, f.tagged ? &fuzz::key() : nullptr);
  Frame g;
  if (!decode_frame(again.data(), again.size(), g, reason) || !same(f, g)) __builtin_trap();
  if (f.tagged && !verify_datagram(again.data(), again.size(), fuzz::key())) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 2 * protocol::kMaxDatagram) return 0;
  std::vector<std::uint8_t> d(data, data + size);
  check(d);
  fuzz::seal(d);
  check(d);
  return 0;
}
