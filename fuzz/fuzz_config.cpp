// Server --config files: every key and value, then the options' own validation.
#include <mvmocap/server_config.hpp>

#include <stdexcept>
#include <string>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ServerSettings s;
  try {
    s.apply_config(std::string(reinterpret_cast<const char*>(data), size), "config");
    s.options.validate();
    method_from_name(s.method);
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
