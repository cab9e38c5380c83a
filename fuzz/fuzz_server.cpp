// The server engine's whole ingestion path (validation, allowlist, tags, replay window, clock offsets,
// grouping, association, fusion) on a stream of fuzzed datagrams. The input is split
// into datagrams: 2 bytes length, 2 bytes arrival delay (us x 16), then the datagram, sealed.
#include <mvmocap/engine.hpp>

#include <algorithm>

#include "fuzz_common.hpp"

using namespace mvmocap;

namespace {

Engine& engine(bool keyed) {
  static Engine* engines[2] = {nullptr, nullptr};
  Engine*& s = engines[keyed];
  if (!s) {
    ServerOptions o;
    o.method = keyed ? FusionMethod::Motion : FusionMethod::Average;
    o.max_sensors = 8;
    if (keyed)
      for (int id = 0; id < 4; ++id) o.keys.emplace(id, fuzz::key());
    s = new Engine(o);  // lives for the whole run: its state must stay bounded across inputs
  }
  return *s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static std::int64_t now = 1000000;
  const bool keyed = size > 0 && (data[0] & 1);
  Engine& s = engine(keyed);
  static const SourceAddress from = SourceAddress::parse("127.0.0.1:5000");
  std::size_t pos = size > 0 ? 1 : 0;
  while (pos + 4 <= size) {
    const std::size_t len = (data[pos] | (data[pos + 1] << 8)) % (protocol::kMaxDatagram + 1);
    now += (data[pos + 2] | (data[pos + 3] << 8)) * 16;
    pos += 4;
    const std::size_t take = std::min(len, size - pos);
    std::vector<std::uint8_t> d(data + pos, data + pos + take);
    pos += take;
    fuzz::seal(d);
    s.receive(d.data(), d.size(), now, from);
    s.tick(now);
  }
  static unsigned inputs = 0;
  if (++inputs % 64 == 0) s.stats();
  return 0;
}
