#include "sdk.hpp"

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#include <link.h>
#endif

#include <cstring>

namespace mvmocap::sensor {
namespace {

#ifdef _WIN32
constexpr const char* kK4a = "k4a.dll";
constexpr const char* kK4aRecord = "k4arecord.dll";
constexpr const char* kK4abt = "k4abt.dll";
constexpr const char* kK4abtOld = nullptr;  // one name for every version: told apart by its symbols
constexpr const char* kSearch = "PATH";
#else
constexpr const char* kK4a = "libk4a.so.1.4";
constexpr const char* kK4aRecord = "libk4arecord.so.1.4";
constexpr const char* kK4abt = "libk4abt.so.1.1";
constexpr const char* kK4abtOld = "libk4abt.so.1.0";
constexpr const char* kSearch = "LD_LIBRARY_PATH";
#endif

std::string joined(const std::string& dir, const std::string& name) {
  if (dir.empty()) return name;
  const char last = dir.back();
  return (last == '/' || last == '\\') ? dir + name : dir + "/" + name;
}

Failure not_found(const Library& lib, const char* name, const char* what) {
  return Failure(kNoLibrary, std::string(name) + " not found (" + what + "; install it, or give its folder with " +
                                 "--sdk-dir or " + kSearch + "): " + lib.error());
}

void open_or_fail(Library& lib, const char* name, const std::string& dir, const char* what) {
  if (!lib.open(name, dir)) throw not_found(lib, name, what);
}

// Resolves `name` into `fn`, or fails naming the library and the function.
template <typename F>
void bind(const Library& lib, F& fn, const char* name) {
  void* p = lib.symbol(name);
  if (p == nullptr)
    throw Failure(kNoSymbol, lib.path() + " has no " + name + " (not the SDK version this program needs?)");
  static_assert(sizeof(F) == sizeof(void*), "a function pointer");
  std::memcpy(&fn, &p, sizeof p);
}

}  // namespace

bool Library::open(const std::string& name, const std::string& dir) {
  const std::string target = joined(dir, name);
#ifdef _WIN32
  HMODULE h = dir.empty() ? LoadLibraryA(target.c_str())
                          : LoadLibraryExA(target.c_str(), nullptr, LOAD_WITH_ALTERED_SEARCH_PATH);
  if (h == nullptr && !dir.empty()) h = LoadLibraryA(name.c_str());
  if (h == nullptr) {
    error_ = "Windows error " + std::to_string(GetLastError());
    return false;
  }
  char path[MAX_PATH] = {};
  GetModuleFileNameA(h, path, MAX_PATH);
  path_ = path;
  handle_ = h;
#else
  void* h = dlopen(target.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (h == nullptr && !dir.empty()) h = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (h == nullptr) {
    const char* e = dlerror();
    error_ = e ? e : "not found";
    return false;
  }
  handle_ = h;
  path_ = target;
  // Where the loader found it.
  link_map* map = nullptr;
  if (dlinfo(h, RTLD_DI_LINKMAP, &map) == 0 && map != nullptr && map->l_name != nullptr && *map->l_name)
    path_ = map->l_name;
#endif
  return true;
}

void* Library::symbol(const char* name) const {
#ifdef _WIN32
  return reinterpret_cast<void*>(GetProcAddress(static_cast<HMODULE>(handle_), name));
#else
  return dlsym(handle_, name);
#endif
}

void load(K4a& s, const std::string& dir) {
  open_or_fail(s.lib, kK4a, dir, "the Azure Kinect Sensor SDK 1.4, or Orbbec's K4A wrapper");
  bind(s.lib, s.device_get_installed_count, "k4a_device_get_installed_count");
  bind(s.lib, s.device_open, "k4a_device_open");
  bind(s.lib, s.device_close, "k4a_device_close");
  bind(s.lib, s.device_get_serialnum, "k4a_device_get_serialnum");
  bind(s.lib, s.device_get_calibration, "k4a_device_get_calibration");
  bind(s.lib, s.device_start_cameras, "k4a_device_start_cameras");
  bind(s.lib, s.device_stop_cameras, "k4a_device_stop_cameras");
  if (s.lib.symbol("k4a_device_get_sync_jack") != nullptr)
    bind(s.lib, s.device_get_sync_jack, "k4a_device_get_sync_jack");
  bind(s.lib, s.device_get_capture, "k4a_device_get_capture");
  bind(s.lib, s.capture_get_depth_image, "k4a_capture_get_depth_image");
  bind(s.lib, s.capture_release, "k4a_capture_release");
  bind(s.lib, s.image_get_buffer, "k4a_image_get_buffer");
  bind(s.lib, s.image_get_width_pixels, "k4a_image_get_width_pixels");
  bind(s.lib, s.image_get_height_pixels, "k4a_image_get_height_pixels");
  bind(s.lib, s.image_get_stride_bytes, "k4a_image_get_stride_bytes");
  bind(s.lib, s.image_get_format, "k4a_image_get_format");
  bind(s.lib, s.image_get_device_timestamp_usec, "k4a_image_get_device_timestamp_usec");
  bind(s.lib, s.image_get_system_timestamp_nsec, "k4a_image_get_system_timestamp_nsec");
  bind(s.lib, s.image_release, "k4a_image_release");
  bind(s.lib, s.calibration_2d_to_3d, "k4a_calibration_2d_to_3d");
}

void load(K4aRecord& s, const std::string& dir) {
  open_or_fail(s.lib, kK4aRecord, dir, "the Azure Kinect Sensor SDK 1.4's recording library, for --playback");
  bind(s.lib, s.playback_open, "k4a_playback_open");
  bind(s.lib, s.playback_get_calibration, "k4a_playback_get_calibration");
  bind(s.lib, s.playback_get_next_capture, "k4a_playback_get_next_capture");
  bind(s.lib, s.playback_close, "k4a_playback_close");
}

void load(K4abt& s, const std::string& dir) {
  if (!s.lib.open(kK4abt, dir)) {
    Library old;
    if (kK4abtOld != nullptr && old.open(kK4abtOld, dir))
      throw Failure(kUnsupportedSdk, std::string("Body Tracking SDK 1.0.x (") + old.path() +
                                         ") is not supported: its tracker configuration differs from 1.1's; "
                                         "install Body Tracking 1.1.x (" + kK4abt + ")");
    throw not_found(s.lib, kK4abt, "the Azure Kinect Body Tracking SDK 1.1.x");
  }
  // 1.1 added the system timestamp of a body frame; without it the library is 1.0.x, whose
  // k4abt_tracker_create takes a smaller struct by value: calling it would be undefined.
  if (s.lib.symbol("k4abt_frame_get_system_timestamp_nsec") == nullptr)
    throw Failure(kUnsupportedSdk, "Body Tracking SDK 1.0.x (" + s.lib.path() +
                                       ", no k4abt_frame_get_system_timestamp_nsec) is not supported: its tracker "
                                       "configuration differs from 1.1's; install Body Tracking 1.1.x");
  bind(s.lib, s.tracker_create, "k4abt_tracker_create");
  bind(s.lib, s.tracker_destroy, "k4abt_tracker_destroy");
  bind(s.lib, s.tracker_shutdown, "k4abt_tracker_shutdown");
  bind(s.lib, s.tracker_enqueue_capture, "k4abt_tracker_enqueue_capture");
  bind(s.lib, s.tracker_pop_result, "k4abt_tracker_pop_result");
  bind(s.lib, s.frame_release, "k4abt_frame_release");
  bind(s.lib, s.frame_get_num_bodies, "k4abt_frame_get_num_bodies");
  bind(s.lib, s.frame_get_body_skeleton, "k4abt_frame_get_body_skeleton");
  bind(s.lib, s.frame_get_body_id, "k4abt_frame_get_body_id");
  bind(s.lib, s.frame_get_device_timestamp_usec, "k4abt_frame_get_device_timestamp_usec");
  bind(s.lib, s.frame_get_system_timestamp_nsec, "k4abt_frame_get_system_timestamp_nsec");
}

}  // namespace mvmocap::sensor
