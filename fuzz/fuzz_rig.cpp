// Rig files: whatever parses must write out and parse back to the same rig.
#include <mvmocap/error.hpp>
#include <mvmocap/rig.hpp>

#include <string>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Rig rig;
  try {
    rig = Rig::from_json(std::string(reinterpret_cast<const char*>(data), size));
  } catch (const IoError&) {
    return 0;
  }
  const Rig back = Rig::from_json(rig.to_json());  // throws (and the fuzzer reports it) if not
  if (back.sensors.size() != rig.sensors.size() || back.sources != rig.sources || back.world != rig.world ||
      back.reference != rig.reference)
    __builtin_trap();
  return 0;
}
