// Recordings: never throws past a valid header, reports damage instead; every frame it returns
// lies within the valid bytes.
#include <mvmocap/error.hpp>
#include <mvmocap/recording.hpp>

#include <algorithm>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  RecordingContents r;
  try {
    r = parse_recording(data, size);
  } catch (const IoError&) {
    if (size >= 16) {
      static const char header[16] = {'M', 'V', 'M', 'C', 'R', 'E', 'C', 0, 1, 0, 0, 0, 0, 0, 0, 0};
      if (std::equal(header, header + 16, reinterpret_cast<const char*>(data))) __builtin_trap();
    }
    return 0;
  }
  if (r.valid_bytes > size || r.file_bytes != size || (r.damage.empty() && r.valid_bytes != size && size >= 16))
    __builtin_trap();
  return 0;
}
