// Depth capture with OpenNI2: the only file that includes it.
#include "mvmocap/capture.hpp"

#include <OpenNI.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <mutex>
#include <thread>
#include <stdexcept>

namespace mvmocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// OpenNI2's message on one line: its tabs and line breaks become spaces, trimmed.
std::string last_error() {
  std::string text = openni::OpenNI::getExtendedError(), out;
  for (char c : text) {
    const bool space = c == '\t' || c == '\n' || c == '\r' || c == ' ';
    if (space && (out.empty() || out.back() == ' ')) continue;
    out += space ? ' ' : c;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

void initialise() {
  static std::once_flag once;
  static openni::Status status = openni::STATUS_OK;
  std::call_once(once, [] { status = openni::OpenNI::initialize(); });
  if (status != openni::STATUS_OK)
    throw std::runtime_error(std::string("OpenNI2 could not be initialised: ") + last_error());
}

}  // namespace

Intrinsics Intrinsics::from_fov(int width, int height, double hfov_deg, double vfov_deg) {
  if (width < 1 || height < 1 || !(hfov_deg > 0.0 && hfov_deg < 180.0) || !(vfov_deg > 0.0 && vfov_deg < 180.0))
    throw std::invalid_argument("intrinsics: need a positive image size and fields of view in (0, 180) degrees");
  Intrinsics k;
  k.fx = width / (2.0 * std::tan(hfov_deg * kPi / 360.0));
  k.fy = height / (2.0 * std::tan(vfov_deg * kPi / 360.0));
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  return k;
}

DepthFrame median_depth(const std::vector<DepthFrame>& frames) {
  if (frames.empty()) throw std::invalid_argument("frames: none to combine");
  DepthFrame out = frames.front();
  for (const auto& f : frames)
    if (f.width != out.width || f.height != out.height) throw std::invalid_argument("frames: sizes differ");
  std::vector<std::uint16_t> values;
  values.reserve(frames.size());
  for (std::size_t i = 0; i < out.depth_mm.size(); ++i) {
    values.clear();
    for (const auto& f : frames)
      if (f.depth_mm[i]) values.push_back(f.depth_mm[i]);
    if (values.empty()) {
      out.depth_mm[i] = 0;
      continue;
    }
    auto mid = values.begin() + values.size() / 2;
    std::nth_element(values.begin(), mid, values.end());
    out.depth_mm[i] = *mid;
  }
  return out;
}

Points3 depth_to_points(const std::uint16_t* depth, int width, int height, const Intrinsics& k, double min_m,
                        double max_m, CameraConvention convention) {
  if (!k.valid())
    throw std::invalid_argument("intrinsics: none (fx, fy must be > 0): the device reports no field of view; "
                                "give them (fx, fy, cx, cy)");
  if (width < 1 || height < 1) throw std::invalid_argument("depth: empty image");
  const double sx = convention == CameraConvention::Kinect ? -1.0 : 1.0, sy = sx;
  Points3 p(static_cast<Eigen::Index>(width) * height, 3);
  Eigen::Index n = 0;
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const double z = depth[static_cast<std::size_t>(v) * width + u] * 0.001;
      if (z <= 0.0 || z < min_m || z > max_m) continue;
      p.row(n++) << sx * (u - k.cx) * z / k.fx, sy * (v - k.cy) * z / k.fy, z;
    }
  p.conservativeResize(n, 3);
  return p;
}

struct DepthCamera::Impl {
  std::string uri;
  openni::Device device;
  openni::VideoStream stream;
  openni::Recorder recorder;
  bool recording = false;
};

DepthCamera::DepthCamera(const std::string& uri) : impl_(std::make_unique<Impl>()) {
  initialise();
  impl_->uri = uri;
  if (impl_->device.open(uri.c_str()) != openni::STATUS_OK)
    throw std::runtime_error("cannot open depth device '" + uri + "': " + last_error());
  if (impl_->stream.create(impl_->device, openni::SENSOR_DEPTH) != openni::STATUS_OK)
    throw std::runtime_error("device '" + uri + "' has no depth stream: " + last_error());
  openni::VideoMode mode = impl_->stream.getVideoMode();
  if (mode.getPixelFormat() != openni::PIXEL_FORMAT_DEPTH_1_MM && !impl_->device.isFile()) {
    mode.setPixelFormat(openni::PIXEL_FORMAT_DEPTH_1_MM);
    impl_->stream.setVideoMode(mode);  // best effort: some devices only offer 100 um
  }
  if (impl_->stream.start() != openni::STATUS_OK)
    throw std::runtime_error("cannot start the depth stream of '" + uri + "': " + last_error());
  // A live stream is only handed out once it delivers: this also lets a driver's thread settle
  // before anything could close it again (OpenNI2's Dummy driver crashes when closed at once).
  if (!impl_->device.isFile()) {
    openni::VideoStream* streams[] = {&impl_->stream};
    int ready = -1;
    if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, 3000) != openni::STATUS_OK)
      throw std::runtime_error("depth device '" + uri + "' opened but sends no frames: " + last_error());
  }
}

DepthCamera::~DepthCamera() {
  if (impl_->recording) impl_->recorder.stop();
  impl_->recorder.destroy();
  impl_->stream.stop();
  // OpenNI2's Dummy driver keeps producing a frame for a moment after stop(); closing the device
  // under it crashes that thread later. One frame period lets it finish.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  impl_->stream.destroy();
  impl_->device.close();
}

DepthFrame DepthCamera::read(int timeout_ms) {
  openni::VideoStream* streams[] = {&impl_->stream};
  int ready = -1;
  if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, timeout_ms) != openni::STATUS_OK)
    throw std::runtime_error("no depth frame from '" + impl_->uri + "' within " + std::to_string(timeout_ms) +
                             " ms: " + last_error());
  openni::VideoFrameRef ref;
  if (impl_->stream.readFrame(&ref) != openni::STATUS_OK || !ref.isValid())
    throw std::runtime_error("reading a depth frame from '" + impl_->uri + "' failed: " + last_error());
  DepthFrame f;
  f.width = ref.getWidth();
  f.height = ref.getHeight();
  f.timestamp_us = static_cast<std::int64_t>(ref.getTimestamp());
  const auto* data = static_cast<const openni::DepthPixel*>(ref.getData());
  const int stride = ref.getStrideInBytes() / static_cast<int>(sizeof(openni::DepthPixel));
  const bool tenths = ref.getVideoMode().getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM;
  f.depth_mm.resize(static_cast<std::size_t>(f.width) * f.height);
  for (int v = 0; v < f.height; ++v)
    for (int u = 0; u < f.width; ++u) {
      const openni::DepthPixel d = data[static_cast<std::size_t>(v) * stride + u];
      f.depth_mm[static_cast<std::size_t>(v) * f.width + u] = tenths ? static_cast<std::uint16_t>(d / 10) : d;
    }
  return f;
}

Intrinsics DepthCamera::intrinsics() const {
  const double h = impl_->stream.getHorizontalFieldOfView(), v = impl_->stream.getVerticalFieldOfView();
  if (!(h > 0.0 && v > 0.0)) return {};
  return Intrinsics::from_fov(width(), height(), h * 180.0 / kPi, v * 180.0 / kPi);
}

int DepthCamera::width() const { return impl_->stream.getVideoMode().getResolutionX(); }
int DepthCamera::height() const { return impl_->stream.getVideoMode().getResolutionY(); }
const std::string& DepthCamera::uri() const { return impl_->uri; }

int DepthCamera::recorded_frames() const {
  openni::PlaybackControl* playback = impl_->device.getPlaybackControl();
  return impl_->device.isFile() && playback ? playback->getNumberOfFrames(impl_->stream) : -1;
}

void DepthCamera::start_recording(const std::string& path) {
  if (impl_->recording) throw std::invalid_argument("already recording");
  if (impl_->recorder.create(path.c_str()) != openni::STATUS_OK ||
      impl_->recorder.attach(impl_->stream, false) != openni::STATUS_OK || impl_->recorder.start() != openni::STATUS_OK)
    throw std::runtime_error("cannot record '" + impl_->uri + "' to '" + path + "': " + last_error());
  impl_->recording = true;
}

void DepthCamera::stop_recording() {
  if (!impl_->recording) return;
  impl_->recorder.stop();
  impl_->recorder.destroy();
  impl_->recording = false;
}

std::vector<DeviceInfo> list_devices() {
  initialise();
  openni::Array<openni::DeviceInfo> devices;
  openni::OpenNI::enumerateDevices(&devices);
  std::vector<DeviceInfo> out;
  for (int i = 0; i < devices.getSize(); ++i)
    out.push_back({devices[i].getUri(), devices[i].getName(), devices[i].getVendor()});
  return out;
}

}  // namespace mvmocap
