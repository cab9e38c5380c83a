// Depth capture with OpenNI2: the only file that includes it.
#include "mvmocap/capture.hpp"

#include <OpenNI.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "file_io.hpp"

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

// ---- .oni recordings ---------------------------------------------------------------------
// OpenNI2 2.2's file player drops every frame of a stream whose recording has no cropping
// property (PlayerStream asks for it per frame), but its recorder writes that property only for
// streams that support cropping: recordings of the Dummy device, and of drivers without
// cropping, play back no frames. complete_oni_file() adds "Cropping" and "xnCropping" (cropping
// off, as the recorder writes it for a device that has it) after each such stream's NODE_ADDED
// record and moves every absolute file position behind it (undo positions, the seek table and
// its position). The layout is OpenNI2's (Source/Core/OniDataRecords.cpp): a 24-byte file
// header, then records of a 28-byte header {magic "NIR\0", type, node id, fields size
// (header included), payload size, undo position (u64)}, fields and payload.
constexpr std::uint32_t kOniRecordMagic = 0x0052494E;
constexpr std::size_t kOniFileHeader = 24, kOniRecordHeader = 28, kOniSeekEntry = 20;
enum : std::uint32_t { kOniIntProperty = 0x03, kOniGeneralProperty = 0x06, kOniEnd = 0x0B, kOniNodeAdded = 0x0D,
                       kOniSeekTable = 0x0E };

template <class T>
void oni_append(std::string& b, T v) {
  b.append(reinterpret_cast<const char*>(&v), sizeof v);
}

std::string oni_property_record(std::uint32_t type, std::uint32_t node, const std::string& name, const void* data,
                                std::uint32_t size) {
  std::string r;
  oni_append(r, kOniRecordMagic);
  oni_append(r, type);
  oni_append(r, node);
  oni_append(r, static_cast<std::uint32_t>(kOniRecordHeader + 4 + name.size() + 1 + 4 + size));
  oni_append(r, std::uint32_t{0});  // payload
  oni_append(r, std::uint64_t{0});  // undo position: the first record of this property
  oni_append(r, static_cast<std::uint32_t>(name.size() + 1));
  r.append(name.c_str(), name.size() + 1);
  oni_append(r, size);
  r.append(static_cast<const char*>(data), size);
  return r;
}

void complete_oni_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  auto fail = [&](const std::string& why) { throw std::runtime_error("recording '" + path + "': " + why); };
  auto read_at = [&](std::uint64_t at, void* into, std::size_t size) {
    in.clear();
    in.seekg(static_cast<std::streamoff>(at));
    if (!in.read(static_cast<char*>(into), static_cast<std::streamsize>(size))) fail("cut short at byte " + std::to_string(at));
  };
  char magic[4];
  read_at(0, magic, 4);
  if (std::memcmp(magic, "NI10", 4) != 0) fail("not an .oni file");
  // Pass 1, the records' headers: which streams lack the cropping property, and where the file
  // holds absolute positions (every undo position, each stream's seek-table position, the seek
  // tables' entries).
  std::vector<std::uint64_t> position_fields, node_added_ends;
  std::vector<std::uint32_t> nodes, cropped;
  std::uint64_t at = kOniFileHeader;
  for (bool end = false; !end;) {
    std::uint32_t h[5];
    read_at(at, h, sizeof h);
    const std::uint32_t type = h[1], node = h[2], fields = h[3], payload = h[4];
    if (h[0] != kOniRecordMagic || fields < kOniRecordHeader + (type == kOniNodeAdded ? 8 : 0))
      fail("unexpected record layout at byte " + std::to_string(at));
    position_fields.push_back(at + 20);
    if (type == kOniNodeAdded) {
      position_fields.push_back(at + fields - 8);
      nodes.push_back(node);
      node_added_ends.push_back(at + fields + payload);
    } else if (type == kOniIntProperty || type == kOniGeneralProperty) {
      char name[16] = {};
      std::uint32_t length = 0;
      read_at(at + kOniRecordHeader, &length, 4);
      if (length == sizeof "xnCropping" && kOniRecordHeader + 4 + length <= fields) {
        read_at(at + kOniRecordHeader + 4, name, length);
        if (std::strcmp(name, "xnCropping") == 0) cropped.push_back(node);
      }
    } else if (type == kOniSeekTable) {
      for (std::uint64_t e = at + fields; e + kOniSeekEntry <= at + fields + payload; e += kOniSeekEntry)
        position_fields.push_back(e + 12);
    }
    end = type == kOniEnd;
    at += static_cast<std::uint64_t>(fields) + payload;
  }
  // Where the two records go: after each such stream's NODE_ADDED record.
  std::vector<std::pair<std::uint64_t, std::string>> inserts;
  const std::uint64_t supported = 1;
  const struct {
    std::uint32_t enabled;
    std::uint16_t x, y, width, height;
  } off = {0, 0, 0, 0, 0};
  static_assert(sizeof off == 12, "OpenNI's XnCropping is 12 bytes");
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (std::find(cropped.begin(), cropped.end(), nodes[i]) == cropped.end())
      inserts.emplace_back(node_added_ends[i],
                           oni_property_record(kOniIntProperty, nodes[i], "Cropping", &supported, 8) +
                               oni_property_record(kOniGeneralProperty, nodes[i], "xnCropping", &off, sizeof off));
  if (inserts.empty()) return;
  // A position in the file as it is -> the same place once the records are in.
  auto moved = [&](std::uint64_t v) {
    for (const auto& [where, records] : inserts)
      if (v >= where) v += records.size();
    return v;
  };
  // Pass 2: a copy with the records inserted and the positions moved, streamed, written whole or
  // not at all.
  std::vector<std::pair<std::uint64_t, int>> events;  // (offset, -1: a position field; i: insert i)
  for (std::uint64_t f : position_fields) events.emplace_back(f, -1);
  for (std::size_t i = 0; i < inserts.size(); ++i) events.emplace_back(inserts[i].first, static_cast<int>(i));
  std::sort(events.begin(), events.end());
  detail::write_file_atomic_with(path, "recording", 0644, [&](auto& write) {
    std::vector<char> buffer(1 << 20);
    std::uint64_t done = 0;
    auto copy_to = [&](std::uint64_t until) {
      while (done < until) {
        const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(buffer.size(), until - done));
        read_at(done, buffer.data(), n);
        write(buffer.data(), n);
        done += n;
      }
    };
    for (const auto& [offset, what] : events) {
      copy_to(offset);
      if (what >= 0) {
        write(inserts[what].second.data(), inserts[what].second.size());
      } else {
        std::uint64_t v;
        read_at(offset, &v, 8);
        v = moved(v);  // 0 (no position) stays 0: every insert lies past the file header
        write(&v, 8);
        done += 8;
      }
    }
    copy_to(at);  // up to the end record's end
  });
}

void initialise() {
  static std::once_flag once;
  static openni::Status status = openni::STATUS_OK;
  std::call_once(once, [] { status = openni::OpenNI::initialize(); });
  if (status != openni::STATUS_OK)
    throw std::runtime_error(std::string("OpenNI2 could not be initialised: ") + last_error());
}

}  // namespace

struct DepthCamera::Impl {
  std::string uri;
  openni::Device device;
  openni::VideoStream stream;
  openni::Recorder recorder;
  bool recording = false;
  std::string record_path;
  int frames_read = 0;  // from a recording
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
  // A recording plays frame by frame as it is read, once: every frame in order, none dropped.
  if (openni::PlaybackControl* playback = impl_->device.getPlaybackControl()) {
    playback->setRepeatEnabled(false);
    playback->setSpeed(-1.0f);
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
  if (impl_->recording) {
    try {
      stop_recording();
    } catch (const std::exception&) {  // the file stays as OpenNI2 wrote it
    }
  }
  impl_->recorder.destroy();
  impl_->stream.stop();
  // OpenNI2's Dummy driver keeps producing a frame for a moment after stop(); closing the device
  // under it crashes that thread later. One frame period lets it finish.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  impl_->stream.destroy();
  impl_->device.close();
}

DepthFrame DepthCamera::read(int timeout_ms) {
  if (impl_->device.isFile() && impl_->frames_read >= recorded_frames())
    throw std::runtime_error("end of recording '" + impl_->uri + "': it holds " + std::to_string(recorded_frames()) +
                             " depth frames");
  openni::VideoStream* streams[] = {&impl_->stream};
  int ready = -1;
  if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, timeout_ms) != openni::STATUS_OK)
    throw std::runtime_error("no depth frame from '" + impl_->uri + "' within " + std::to_string(timeout_ms) +
                             " ms: " + last_error());
  openni::VideoFrameRef ref;
  if (impl_->stream.readFrame(&ref) != openni::STATUS_OK || !ref.isValid())
    throw std::runtime_error("reading a depth frame from '" + impl_->uri + "' failed: " + last_error());
  ++impl_->frames_read;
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
  impl_->record_path = path;
}

void DepthCamera::stop_recording() {
  if (!impl_->recording) return;
  impl_->recorder.stop();
  impl_->recorder.destroy();  // the file is complete once the recorder is gone
  impl_->recording = false;
  complete_oni_file(impl_->record_path);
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
