// Key files: whatever parses must write out (hex) and parse back to the same keys.
#include <mvmocap/auth.hpp>
#include <mvmocap/error.hpp>

#include <map>
#include <string>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::map<int, AuthKey> keys;
  try {
    keys = parse_key_file(std::string(reinterpret_cast<const char*>(data), size));
  } catch (const IoError&) {
    return 0;
  }
  std::string text;
  for (const auto& [id, k] : keys) text += std::to_string(id) + " " + k.hex() + "\n";
  const auto back = parse_key_file(text);
  if (back.size() != keys.size()) __builtin_trap();
  for (const auto& [id, k] : keys)
    if (back.at(id).hex() != k.hex()) __builtin_trap();
  return 0;
}
