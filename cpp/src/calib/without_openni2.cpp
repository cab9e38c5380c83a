// Built with MVMOCAP_WITH_OPENNI2=OFF: opening a depth device says so (depth images and point
// clouds from files work as usual).
#include <stdexcept>
#include <string>

#include "mvmocap/capture.hpp"

namespace mvmocap {
namespace {
[[noreturn]] void no_openni2(const char* what) {
  throw std::runtime_error(std::string(what) + " needs OpenNI2: this mvmocap was built with MVMOCAP_WITH_OPENNI2=OFF");
}
}  // namespace

struct DepthCamera::Impl {};
DepthCamera::DepthCamera(const std::string&) { no_openni2("DepthCamera"); }
DepthCamera::~DepthCamera() = default;
DepthFrame DepthCamera::read(int) { no_openni2("DepthCamera::read"); }
Intrinsics DepthCamera::intrinsics() const { no_openni2("DepthCamera::intrinsics"); }
int DepthCamera::width() const { no_openni2("DepthCamera::width"); }
int DepthCamera::height() const { no_openni2("DepthCamera::height"); }
void DepthCamera::start_recording(const std::string&) { no_openni2("DepthCamera::start_recording"); }
void DepthCamera::stop_recording() { no_openni2("DepthCamera::stop_recording"); }
const std::string& DepthCamera::uri() const { no_openni2("DepthCamera::uri"); }
int DepthCamera::recorded_frames() const { no_openni2("DepthCamera::recorded_frames"); }
std::vector<DeviceInfo> list_devices() { return {}; }

}  // namespace mvmocap
