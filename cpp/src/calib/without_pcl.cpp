// Built with MVMOCAP_WITH_PCL=OFF: the functions that need PCL say so when called (the rest of the
// calibration, the skeleton-based one included, works as usual).
#include <stdexcept>
#include <string>

#include "mvmocap/calibration.hpp"

namespace mvmocap {
namespace {
[[noreturn]] void no_pcl(const char* what) {
  throw std::runtime_error(std::string(what) + " needs PCL: this mvmocap was built with MVMOCAP_WITH_PCL=OFF");
}
}  // namespace

Points3 read_point_cloud(const std::string&) { no_pcl("read_point_cloud"); }
void write_point_cloud(const std::string&, const Points3&) { no_pcl("write_point_cloud"); }
Points3 voxel_downsample(const Points3&, double) { no_pcl("voxel_downsample"); }
IcpResult icp(const Points3&, const Points3&, const Transform&, const IcpOptions&) { no_pcl("icp"); }
FloorPlane find_floor(const Points3&, const Eigen::Vector3d&, double, double) { no_pcl("find_floor"); }

}  // namespace mvmocap
