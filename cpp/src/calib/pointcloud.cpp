// Point cloud files through PCL's readers and writers.
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdio>

#include "mvmocap/calibration.hpp"
#include "mvmocap/error.hpp"

namespace mvmocap {
namespace {

std::string extension(const std::string& path) {
  const auto dot = path.rfind('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

}  // namespace

Points3 read_point_cloud(const std::string& path) {
  const std::string ext = extension(path);
  if (ext != "pcd" && ext != "ply") throw IoError("'" + path + "': point clouds are read from .pcd or .ply files");
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) std::fclose(f);
  else throw IoError("cannot open point cloud '" + path + "'");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  const int rc = ext == "pcd" ? pcl::io::loadPCDFile(path, cloud) : pcl::io::loadPLYFile(path, cloud);
  if (rc < 0) throw IoError("'" + path + "': not a readable " + ext + " point cloud");
  Points3 p(static_cast<Eigen::Index>(cloud.size()), 3);
  Eigen::Index n = 0;
  for (const auto& q : cloud)
    if (std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z)) p.row(n++) << q.x, q.y, q.z;
  p.conservativeResize(n, 3);
  return p;
}

void write_point_cloud(const std::string& path, const Points3& points) {
  const std::string ext = extension(path);
  if (ext != "pcd" && ext != "ply") throw IoError("'" + path + "': point clouds are written as .pcd or .ply");
  if (!points.allFinite()) throw std::invalid_argument("points: NaN or inf");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.reserve(points.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    cloud.push_back(pcl::PointXYZ(static_cast<float>(points(i, 0)), static_cast<float>(points(i, 1)),
                                  static_cast<float>(points(i, 2))));
  const std::string tmp = path + ".tmp";
  const int rc = ext == "pcd" ? pcl::io::savePCDFileBinary(tmp, cloud) : pcl::io::savePLYFileBinary(tmp, cloud);
  if (rc < 0 || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw IoError("cannot write point cloud '" + path + "'");
  }
}

}  // namespace mvmocap
