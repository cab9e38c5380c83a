// mvmocap-capture: depth frames from an OpenNI2 device to a point cloud. See --help.
#include <mvmocap/calibration.hpp>
#include <mvmocap/capture.hpp>
#include <mvmocap/version.hpp>

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace {

constexpr const char* kHelp = R"(usage: mvmocap-capture --device URI --out FILE.pcd|.ply [options]
       mvmocap-capture --list

Reads depth frames from an OpenNI2 device (a sensor's URI, an .oni recording's path, or Dummy,
OpenNI2's test device), combines them by per-pixel median and writes the point cloud in metres,
in the sensor's camera space.

options:
  --device URI              the device
  --out FILE                .pcd or .ply
  --frames N                frames to read (default 30)
  --intrinsics FX,FY,CX,CY  pixels (default: from the device's field of view; required when it
                            reports none, as Dummy does)
  --no-median               keep the last frame instead of the median
  --min-depth M, --max-depth M   keep depths in this range (default 0.5, 4.5)
  --convention kinect|optical    axes: x left, y up (default, the skeletons') or x right, y down
  --record FILE.oni         also record the frames read
  --list                    list the OpenNI2 devices
  --version, -h/--help

example:
  mvmocap-capture --device Dummy --intrinsics 365.5,365.5,160,120 --frames 30 --out view.pcd
)";

struct Usage : std::runtime_error {
  using std::runtime_error::runtime_error;
};

double number(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end) throw Usage(flag + ": '" + v + "' is not a number");
  return x;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string device, out, record, convention = "kinect";
    int frames = 30;
    bool median = true, list = false;
    double min_depth = 0.5, max_depth = 4.5;
    mvmocap::Intrinsics k;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw Usage(a + " needs a value");
        return argv[++i];
      };
      if (a == "-h" || a == "--help") {
        std::fputs(kHelp, stdout);
        return 0;
      } else if (a == "--version") {
        std::printf("mvmocap-capture %s\n", mvmocap::kVersion);
        return 0;
      } else if (a == "--list") list = true;
      else if (a == "--device") device = value();
      else if (a == "--out") out = value();
      else if (a == "--record") record = value();
      else if (a == "--frames") frames = static_cast<int>(number(a, value()));
      else if (a == "--no-median") median = false;
      else if (a == "--min-depth") min_depth = number(a, value());
      else if (a == "--max-depth") max_depth = number(a, value());
      else if (a == "--convention") {
        convention = value();
        if (convention != "kinect" && convention != "optical") throw Usage("--convention: kinect or optical");
      } else if (a == "--intrinsics") {
        std::stringstream in(value());
        std::string part;
        std::vector<double> v;
        while (std::getline(in, part, ',')) v.push_back(number("--intrinsics", part));
        if (v.size() != 4 || v[0] <= 0 || v[1] <= 0) throw Usage("--intrinsics: expected fx,fy,cx,cy with fx, fy > 0");
        k = {v[0], v[1], v[2], v[3]};
      } else throw Usage("unknown option " + a + " (see --help)");
    }
    if (list) {
      const auto devices = mvmocap::list_devices();
      for (const auto& d : devices) std::printf("%s\t%s %s\n", d.uri.c_str(), d.vendor.c_str(), d.name.c_str());
      if (devices.empty()) std::printf("no OpenNI2 devices found (recordings and Dummy are opened by name)\n");
      return 0;
    }
    if (device.empty() || out.empty()) throw Usage("--device and --out are required (see --help)");
    if (frames < 1) throw Usage("--frames must be >= 1");
    mvmocap::DepthCamera camera(device);
    if (!k.valid()) k = camera.intrinsics();
    if (!k.valid()) throw Usage("device '" + device + "' reports no field of view: give --intrinsics fx,fy,cx,cy");
    if (!record.empty()) camera.start_recording(record);
    std::vector<mvmocap::DepthFrame> read;
    for (int f = 0; f < frames; ++f) read.push_back(camera.read());
    camera.stop_recording();
    const mvmocap::DepthFrame depth = median ? mvmocap::median_depth(read) : read.back();
    const mvmocap::Points3 points =
        mvmocap::depth_to_points(depth.depth_mm.data(), depth.width, depth.height, k, min_depth, max_depth,
                                 convention == "kinect" ? mvmocap::CameraConvention::Kinect : mvmocap::CameraConvention::Optical);
    if (points.rows() == 0) throw std::runtime_error("no depth readings in range: nothing written");
    mvmocap::write_point_cloud(out, points);
    std::printf("%lld points from %d frames -> %s\n", static_cast<long long>(points.rows()), frames, out.c_str());
    return 0;
  } catch (const Usage& e) {
    std::fprintf(stderr, "mvmocap-capture: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-capture: %s\n", e.what());
    return 1;
  }
}
