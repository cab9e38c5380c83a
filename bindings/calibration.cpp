// Calibration and capture: point clouds, ICP, skeleton-based calibration, the floor, OpenNI2.
#include "mvmocap/calibration.hpp"

#include <pybind11/eigen.h>
#include <pybind11/stl/filesystem.h>

#include "common.hpp"
#include "mvmocap/capture.hpp"

namespace mvmocap::bindings {
namespace {

Points3 points_of(const py::object& obj, const char* name) {
  DoubleArray a = float_array(obj, name, {{{-1, 3}, "(P, 3)"}});
  return Eigen::Map<const Points3>(a.data(), a.shape(0), 3);
}

Transform transform_of(const py::object& obj) {
  if (obj.is_none()) return Transform();
  const py::object matrix = py::hasattr(obj, "matrix") ? obj.attr("matrix") : obj;
  DoubleArray a = float_array(matrix, "init", {{{4, 4}, "(4, 4)"}});
  return Transform::from_matrix(Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data()));
}

CameraConvention convention_of(const std::string& name) {
  if (name == "kinect") return CameraConvention::Kinect;
  if (name == "optical") return CameraConvention::Optical;
  throw py::value_error("convention: 'kinect' (x left, y up) or 'optical' (x right, y down), got '" + name + "'");
}

Intrinsics intrinsics_of(const py::object& obj) {
  if (obj.is_none()) return {};
  DoubleArray a = float_array(obj, "intrinsics", {{{4}, "(4,): fx, fy, cx, cy"}});
  Intrinsics k{a.at(0), a.at(1), a.at(2), a.at(3)};
  if (!k.valid()) throw py::value_error("intrinsics: fx and fy must be > 0");
  return k;
}

py::array_t<std::uint16_t> depth_array(const DepthFrame& f) {
  py::array_t<std::uint16_t> out({f.height, f.width});
  std::copy(f.depth_mm.begin(), f.depth_mm.end(), out.mutable_data());
  return out;
}

}  // namespace

void define_calibration(py::module_& m) {
  static py::exception<CalibrationError> calibration_error(m, "CalibrationError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const CalibrationError& e) {
      py::set_error(calibration_error, e.what());
    }
  });

  m.def("read_point_cloud", [](const std::filesystem::path& path) { return read_point_cloud(path.string()); }, py::arg("path"),
        "Reads a .pcd or .ply cloud as (P, 3) float64 metres; NaN points are dropped.");
  m.def("write_point_cloud", [](const std::filesystem::path& path, const py::object& points) {
    write_point_cloud(path.string(), points_of(points, "points"));
  }, py::arg("path"), py::arg("points"), "Writes (P, 3) points as binary .pcd or .ply (by extension).");
  m.def("voxel_downsample", [](const py::object& points, double voxel_size) {
    return voxel_downsample(points_of(points, "points"), voxel_size);
  }, py::arg("points"), py::arg("voxel_size"));

  py::class_<IcpResult>(m, "IcpResult")
      .def_property_readonly("T_target_source", [](const IcpResult& r) { return PyTransform{r.T_target_source}; },
                             "Transform mapping source onto target")
      .def_readonly("fitness", &IcpResult::fitness, "fraction of source points with a target point within the final distance")
      .def_readonly("rmse", &IcpResult::rmse, "RMS distance of those correspondences, metres")
      .def_readonly("converged", &IcpResult::converged)
      .def_readonly("iterations", &IcpResult::iterations)
      .def_readonly("source_points", &IcpResult::source_points)
      .def_readonly("target_points", &IcpResult::target_points)
      .def_readonly("information", &IcpResult::information,
                    "(6, 6): the final matches' Gauss-Newton Hessian over a left perturbation of T_target_source "
                    "[rotation rad, translation m] in the target's frame, divided by the residual variance")
      .def("__repr__", [](const IcpResult& r) {
        return "<IcpResult fitness " + std::to_string(r.fitness) + ", rmse " + std::to_string(r.rmse) + " m, " +
               std::to_string(r.iterations) + " iterations>";
      });

  Dataclass<IcpOptions>(m, "IcpOptions", R"doc(
ICP's settings (icp()); the defaults are the C++ core's.

method : 'point_to_plane' or 'point_to_point'.
voxel_size : metres of the downsampling grid; 0: the clouds as they are.
max_correspondence_distance : the coarsest level's, metres; it halves down to twice the voxel size.
max_iterations : per level.
transformation_epsilon : convergence: the squared change of the transform.
min_fitness : refused below this fraction of matched source points.
max_rmse : refused above this inlier RMSE, metres; 0: two thirds of the final distance.
normal_neighbours : point-to-plane: the neighbours each normal is fitted to.
)doc")
      .field(
          "method",
          [](const IcpOptions& o) { return std::string(o.method == IcpMethod::PointToPlane ? "point_to_plane" : "point_to_point"); },
          [](IcpOptions& o, const std::string& v) {
            if (v == "point_to_plane") o.method = IcpMethod::PointToPlane;
            else if (v == "point_to_point") o.method = IcpMethod::PointToPoint;
            else throw py::value_error("method: 'point_to_plane' or 'point_to_point', got '" + v + "'");
          })
      .field("voxel_size", &IcpOptions::voxel_size)
      .field("max_correspondence_distance", &IcpOptions::max_correspondence_distance)
      .field("max_iterations", &IcpOptions::max_iterations)
      .field("transformation_epsilon", &IcpOptions::transformation_epsilon)
      .field("min_fitness", &IcpOptions::min_fitness)
      .field("max_rmse", &IcpOptions::max_rmse)
      .field("normal_neighbours", &IcpOptions::normal_neighbours)
      .def("validate", &IcpOptions::validate, "ValueError naming a bad setting.")
      .done();

  m.def(
      "icp",
      [](const py::object& source, const py::object& target, const py::object& init, const py::object& options,
         const py::kwargs& fields) {
        const IcpOptions o = options_with<IcpOptions>("icp", options, fields);
        const Points3 s = points_of(source, "source"), t = points_of(target, "target");
        const Transform guess = transform_of(init);
        py::gil_scoped_release release;
        return icp(s, t, guess, o);
      },
      py::arg("source"), py::arg("target"), py::arg("init") = py::none(), py::kw_only(),
      py::arg("options") = py::none(), R"doc(
Refines the pose of `source` (P, 3) against `target` (Q, 3), starting from `init` (a Transform or a
4x4 matrix mapping source onto target). PCL ICP after a `voxel_size` downsampling, coarse to fine:
the correspondence distance starts at `max_correspondence_distance` and halves down to twice the
voxel size (coarse levels on coarser grids: an eighth of their distance), correspondences beyond
it rejected, up to `max_iterations` per level. Point-to-plane uses normals from each point's
`normal_neighbours` neighbours (multithreaded).

options : IcpOptions, optional (its defaults otherwise).
**fields : any field of IcpOptions by name (``method="point_to_point"``, ``voxel_size=0.02``);
    they override ``options``.

Returns an IcpResult (.T_target_source, .fitness, .rmse, .converged, .iterations). Raises
CalibrationError rather than return an untrustworthy result: fitness below `min_fitness`, no
convergence, or an RMSE above `max_rmse` (0: two thirds of the final distance).
)doc");

  Dataclass<SkeletonCalibrationOptions>(m, "SkeletonCalibrationOptions", R"doc(
calibrate_from_skeletons()'s settings; the defaults are the C++ core's.

inlier_threshold : metres: a correspondence within this of the RANSAC fit is an inlier.
min_correspondences : fewer joints Tracked by both sensors is an error.
seed : of RANSAC's random samples.
)doc")
      .field("inlier_threshold", &SkeletonCalibrationOptions::inlier_threshold)
      .field("min_correspondences", &SkeletonCalibrationOptions::min_correspondences)
      .field("seed", &SkeletonCalibrationOptions::seed)
      .done();

  m.def(
      "calibrate_from_skeletons",
      [](const py::object& pos_a, const py::object& states_a, const py::object& pos_b, const py::object& states_b,
         const py::object& options, const py::kwargs& fields) {
        const auto o = options_with<SkeletonCalibrationOptions>("calibrate_from_skeletons", options, fields);
        DoubleArray a = float_array(pos_a, "pos_a", {{{-1, -1, 3}, "(F, N, 3)"}});
        DoubleArray b = float_array(pos_b, "pos_b", {{{a.shape(0), a.shape(1), 3}, "(F, N, 3) like pos_a"}});
        auto sa = state_array(states_a, "states_a", {a.shape(0), a.shape(1)});
        auto sb = state_array(states_b, "states_b", {a.shape(0), a.shape(1)});
        const SkeletonCalibration c = calibrate_from_skeletons(a.data(), sa.data(), b.data(), sb.data(),
                                                               static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), o);
        return from_fit(c.fit);
      },
      py::arg("pos_a"), py::arg("states_a"), py::arg("pos_b"), py::arg("states_b"), py::kw_only(),
      py::arg("options") = py::none(), R"doc(
The pose of sensor b in sensor a's frame from skeletons both saw at the same time: frame f of
(F, N, 3) / (F, N) arrays a and b simultaneous. Joints Tracked by both are correspondences;
RANSAC (`inlier_threshold` metres), then least squares on the inliers. Returns a Transform mapping
b's coordinates into a's, with .rms, .inliers (per correspondence) and .num_inliers. ValueError
when fewer than `min_correspondences` joints qualify or they are degenerate.

options : SkeletonCalibrationOptions, optional (its defaults otherwise).
**fields : any of its fields by name (``inlier_threshold=0.1``); they override ``options``.
)doc");

  m.def(
      "optimize_pose_graph",
      [](const py::list& initial, const std::vector<int>& fixed, const py::list& edges, const py::list& priors,
         const py::list& planes, int max_iterations) {
        auto matrix6 = [](const py::handle& obj, const std::string& what) {
          DoubleArray a = float_array(py::reinterpret_borrow<py::object>(obj), what.c_str(), {{{6, 6}, "(6, 6)"}});
          return Eigen::Matrix<double, 6, 6>(Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(a.data()));
        };
        auto plane = [](const py::handle& obj, const std::string& what) {
          const auto pair = obj.cast<py::tuple>();
          if (pair.size() != 2) throw py::value_error(what + ": a plane is (normal (3,), offset)");
          FloorPlane f;
          f.normal = pair[0].cast<Eigen::Vector3d>();
          f.offset = pair[1].cast<double>();
          if (!(f.normal.norm() > 0.0)) throw py::value_error(what + ": the normal must not be zero");
          return f;
        };
        std::vector<Transform> nodes;
        for (const auto& t : initial) nodes.push_back(transform_of(py::reinterpret_borrow<py::object>(t)));
        std::vector<PoseGraphEdge> e;
        for (std::size_t k = 0; k < edges.size(); ++k) {
          const auto row = edges[k].cast<py::tuple>();
          const std::string what = "edges[" + std::to_string(k) + "]";
          if (row.size() != 4) throw py::value_error(what + ": (from, to, T_from_to, information (6, 6))");
          e.push_back({row[0].cast<int>(), row[1].cast<int>(), transform_of(row[2]), matrix6(row[3], what)});
        }
        std::vector<PosePrior> p;
        for (std::size_t k = 0; k < priors.size(); ++k) {
          const auto row = priors[k].cast<py::tuple>();
          const std::string what = "priors[" + std::to_string(k) + "]";
          if (row.size() != 3) throw py::value_error(what + ": (node, T_world_node, information (6, 6))");
          p.push_back({row[0].cast<int>(), transform_of(row[1]), matrix6(row[2], what)});
        }
        std::vector<PlaneConstraint> c;
        for (std::size_t k = 0; k < planes.size(); ++k) {
          const auto row = planes[k].cast<py::tuple>();
          const std::string what = "planes[" + std::to_string(k) + "]";
          if (row.size() != 5) throw py::value_error(what + ": (node, plane in node, plane in world, angle_sigma, offset_sigma)");
          c.push_back({row[0].cast<int>(), plane(row[1], what), plane(row[2], what), row[3].cast<double>(), row[4].cast<double>()});
        }
        PoseGraphOptions o;
        o.max_iterations = max_iterations;
        PoseGraphResult r;
        {
          py::gil_scoped_release release;
          r = optimize_pose_graph(nodes, fixed, e, p, c, o);
        }
        py::list poses;
        for (const auto& t : r.poses) poses.append(PyTransform{t});
        py::array_t<double> covariance({static_cast<py::ssize_t>(r.covariance.size()), py::ssize_t{6}, py::ssize_t{6}});
        for (std::size_t k = 0; k < r.covariance.size(); ++k)
          Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(covariance.mutable_data() + 36 * k) = r.covariance[k];
        py::dict out;
        out["poses"] = poses;
        out["covariance"] = covariance;
        out["initial_cost"] = r.initial_cost;
        out["final_cost"] = r.final_cost;
        out["iterations"] = r.iterations;
        return out;
      },
      py::arg("initial"), py::arg("fixed"), py::arg("edges"), py::arg("priors") = py::list(),
      py::arg("planes") = py::list(), py::kw_only(), py::arg("max_iterations") = PoseGraphOptions{}.max_iterations,
      R"doc(
A pose graph on SE(3) solved jointly (Levenberg-Marquardt). Node k's pose is T_world_node; errors
are left perturbations [rotation rad, translation m].

initial : K Transforms (or 4x4 matrices), the starting poses T_world_node.
fixed : node indices held where they are (the reference sensor).
edges : (from, to, T_from_to, information (6, 6) in `from`'s frame): one node's pose measured in
    another's frame, e.g. an ICP result (source `to`, target `from`) and its `information`.
priors : (node, T_world_node, information (6, 6) in the world frame), e.g. a skeleton fit.
planes : (node, (normal, offset) in the node's frame, (normal, offset) in the world, angle_sigma rad,
    offset_sigma m): a plane the node sees (its floor) that must be the world's.

Returns {"poses": K Transforms, "covariance": (K, 6, 6) (zero for fixed nodes), "initial_cost",
"final_cost", "iterations"}. ValueError for a node out of range or a free node left unconstrained.
)doc");

  m.def(
      "find_floor",
      [](const py::object& points, const Eigen::Vector3d& up, double threshold) {
        const FloorPlane f = find_floor(points_of(points, "points"), up, threshold);
        return py::make_tuple(f.normal, f.offset, f.inliers);
      },
      py::arg("points"), py::arg("up") = Eigen::Vector3d(0.0, 1.0, 0.0), py::arg("threshold") = 0.02,
      "The floor plane by RANSAC: (normal pointing up, offset, inlier count) with normal . x + offset = 0.");
  m.def(
      "floor_aligned_world",
      [](const Eigen::Vector3d& normal, double offset) {
        FloorPlane f;
        f.normal = normal;
        f.offset = offset;
        return PyTransform{floor_aligned_world(f)};
      },
      py::arg("normal"), py::arg("offset"),
      "T_world_reference for a world with Y up along the floor normal and its origin on the floor below the sensor.");

  m.attr("DEPTH_RANGE_M") = py::make_tuple(kMinDepthM, kMaxDepthM);
  m.def(
      "depth_to_points",
      [](const py::array_t<std::uint16_t, py::array::c_style | py::array::forcecast>& depth, const py::object& intrinsics,
         double min_depth, double max_depth, const std::string& convention) {
        if (depth.ndim() != 2) throw py::value_error("depth: expected a (H, W) image of millimetres");
        return depth_to_points(depth.data(), static_cast<int>(depth.shape(1)), static_cast<int>(depth.shape(0)),
                               intrinsics_of(intrinsics), min_depth, max_depth, convention_of(convention));
      },
      py::arg("depth"), py::arg("intrinsics"), py::arg("min_depth") = kMinDepthM, py::arg("max_depth") = kMaxDepthM,
      py::arg("convention") = "kinect", R"doc(
A (H, W) depth image in millimetres (0 = no reading) to (P, 3) points in metres, with intrinsics
(fx, fy, cx, cy) in pixels. convention "kinect": Kinect camera space (x to the sensor's left, y up,
z forward), the skeletons' space; "optical": x right, y down (PCL, OpenNI, OpenCV).
)doc");
  m.def("intrinsics_from_fov", [](int width, int height, double hfov, double vfov) {
    const Intrinsics k = Intrinsics::from_fov(width, height, hfov, vfov);
    return py::make_tuple(k.fx, k.fy, k.cx, k.cy);
  }, py::arg("width"), py::arg("height"), py::arg("hfov_deg"), py::arg("vfov_deg"));
  m.def("median_depth", [](const py::array_t<std::uint16_t, py::array::c_style | py::array::forcecast>& frames) {
    if (frames.ndim() != 3) throw py::value_error("frames: expected (F, H, W) depth images");
    std::vector<DepthFrame> list(frames.shape(0));
    const std::size_t size = static_cast<std::size_t>(frames.shape(1)) * frames.shape(2);
    for (py::ssize_t i = 0; i < frames.shape(0); ++i) {
      list[i].width = static_cast<int>(frames.shape(2));
      list[i].height = static_cast<int>(frames.shape(1));
      list[i].depth_mm.assign(frames.data() + i * size, frames.data() + (i + 1) * size);
    }
    return depth_array(median_depth(list));
  }, py::arg("frames"), "Per-pixel median of (F, H, W) depth frames, ignoring zeros.");

  py::class_<DepthCamera>(m, "DepthCamera", R"doc(
An OpenNI2 depth stream: a sensor's URI, an .oni recording's path, or "Dummy" (OpenNI2's test
device). ``read()`` -> ((H, W) uint16 millimetres, timestamp_us); ``intrinsics`` is
(fx, fy, cx, cy) from the reported field of view, or None when the device reports none.
)doc")
      .def(py::init<const std::string&>(), py::arg("uri"))
      .def("read", [](DepthCamera& c, int timeout_ms) {
        DepthFrame f;
        {
          py::gil_scoped_release release;
          f = c.read(timeout_ms);
        }
        return py::make_tuple(depth_array(f), f.timestamp_us);
      }, py::arg("timeout_ms") = 2000)
      .def_property_readonly("intrinsics", [](const DepthCamera& c) -> py::object {
        const Intrinsics k = c.intrinsics();
        if (!k.valid()) return py::none();
        return py::make_tuple(k.fx, k.fy, k.cx, k.cy);
      })
      .def_property_readonly("width", &DepthCamera::width)
      .def_property_readonly("height", &DepthCamera::height)
      .def_property_readonly("uri", &DepthCamera::uri)
      .def_property_readonly("recorded_frames", &DepthCamera::recorded_frames,
                             "depth frames in an .oni recording; -1 for a live device")
      .def("start_recording", [](DepthCamera& c, const std::filesystem::path& p) { c.start_recording(p.string()); },
           py::arg("path"), "Records every frame read from now on into an .oni file.")
      .def("stop_recording", &DepthCamera::stop_recording);
  m.def("list_devices", []() {
    py::list out;
    for (const auto& d : list_devices()) out.append(py::dict(py::arg("uri") = d.uri, py::arg("name") = d.name,
                                                             py::arg("vendor") = d.vendor));
    return out;
  }, "Depth devices OpenNI2 sees (not recordings or the Dummy device: open those by name).");
}

}  // namespace mvmocap::bindings
