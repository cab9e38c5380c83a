// Body profiles: whatever parses (for the model it names) must write out and parse back.
#include <mvmocap/error.hpp>
#include <mvmocap/profile.hpp>

#include <stdexcept>
#include <string>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const BodyProfile p = BodyProfile::from_json(std::string(reinterpret_cast<const char*>(data), size));
    const BodyProfile back = BodyProfile::from_json(p.to_json(), &p.model());
    if (back.model().name() != p.model().name()) __builtin_trap();
  } catch (const IoError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
