// Skeleton model files (--model FILE): whatever parses must write out and parse back.
#include <mvmocap/error.hpp>
#include <mvmocap/skeleton.hpp>

#include <stdexcept>
#include <string>

using namespace mvmocap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const SkeletonModel m = SkeletonModel::from_json(std::string(reinterpret_cast<const char*>(data), size));
    const SkeletonModel back = SkeletonModel::from_json(m.to_json());
    if (back.num_joints() != m.num_joints()) __builtin_trap();
  } catch (const IoError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
