// mvmocap-sensor: one per sensor PC. Reads an Azure Kinect / Orbbec Femto body tracker (the Body
// Tracking SDK over libk4a, loaded at run time) and streams its bodies to mvmocap-server through
// the C sender; or writes a depth cloud of the same camera for the ICP refinement. See --help and
// docs/sensor.md. The options (options.cpp), the camera (camera.cpp), streaming (stream.cpp), the
// depth cloud (cloud.cpp) and the SDKs (sdk.cpp) each have their own file.
#include "cloud.hpp"
#include "options.hpp"
#include "sdk.hpp"
#include "stop.hpp"
#include "stream.hpp"

#include <csignal>
#include <cstdio>
#include <exception>

namespace {
extern "C" void on_signal(int) { mvmocap::sensor::g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace mvmocap::sensor;
  try {
    const Options o = parse(argc, argv);
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
#ifdef SIGPIPE
    std::signal(SIGPIPE, SIG_IGN);
#endif
    return o.cloud.empty() ? stream(o) : capture_cloud(o);
  } catch (const Failure& e) {
    std::fprintf(stderr, "mvmocap-sensor: %s\n", e.what());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-sensor: %s\n", e.what());
    return kRuntime;
  }
}
