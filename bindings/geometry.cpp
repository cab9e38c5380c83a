#include "mvmocap/geometry.hpp"

#include <pybind11/eigen.h>

#include "common.hpp"

namespace mvmocap::bindings {
namespace {


Points3 to_points(const DoubleArray& a) {
  return Eigen::Map<const Points3>(a.data(), a.shape(0), 3);
}

}  // namespace

PyTransform from_fit(const RigidFit& fit) {
  py::array_t<bool> in(static_cast<py::ssize_t>(fit.inliers.size()));
  for (std::size_t i = 0; i < fit.inliers.size(); ++i) in.mutable_at(i) = fit.inliers[i];
  return PyTransform{fit.transform, in, fit.num_inliers};
}

void define_geometry(py::module_& m) {
  py::class_<PyTransform>(m, "Transform", R"doc(
A proper rigid transform x' = R x + t (rotation, never a reflection), in metres.

Named after the frames it maps, e.g. ``T_world_sensor`` maps sensor coordinates to world ones.
``Transform()`` is the identity; ``Transform(matrix)`` takes a 4x4 homogeneous matrix and
``Transform(rotation, translation)`` a (3,3) rotation and a (3,) translation.
)doc")
      .def(py::init<>())
      .def(py::init([](const py::object& matrix) {
             DoubleArray a = float_array(matrix, "matrix", {{{4, 4}, "(4, 4)"}});
             Eigen::Matrix4d mat = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
             return PyTransform{Transform::from_matrix(mat)};
           }),
           py::arg("matrix"))
      .def(py::init([](const py::object& rotation, const py::object& translation) {
             DoubleArray r = float_array(rotation, "rotation", {{{3, 3}, "(3, 3)"}});
             DoubleArray t = float_array(translation, "translation", {{{3}, "(3,)"}});
             Eigen::Matrix4d mat = Eigen::Matrix4d::Identity();
             mat.topLeftCorner<3, 3>() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(r.data());
             mat.topRightCorner<3, 1>() = Eigen::Map<const Eigen::Vector3d>(t.data());
             return PyTransform{Transform::from_matrix(mat)};
           }),
           py::arg("rotation"), py::arg("translation"))
      .def_property_readonly("rotation", [](const PyTransform& t) { return Eigen::Matrix3d(t.transform.rotation()); },
                             "(3, 3) rotation matrix")
      .def_property_readonly("translation",
                             [](const PyTransform& t) { return Eigen::Vector3d(t.transform.translation()); },
                             "(3,) translation, metres")
      .def_property_readonly("matrix", [](const PyTransform& t) { return t.transform.matrix(); }, "(4, 4) matrix")
      .def_property_readonly("rms", [](const PyTransform& t) { return t.transform.rms(); },
                             "RMS residual of the fit that produced it (metres; 0 if not fitted)")
      .def_property_readonly("inliers", [](const PyTransform& t) { return t.inliers; },
                             "(M,) bool array of the pairs used by the fit, or None if not fitted")
      .def_property_readonly("num_inliers",
                             [](const PyTransform& t) -> py::object {
                               if (t.inliers.is_none()) return py::none();
                               return py::int_(t.num_pairs);
                             })
      .def(
          "apply",
          [](const PyTransform& t, const py::object& points) -> py::object {
            DoubleArray a = float_array(points, "points", {{{3}, "(3,)"}, {{-1, 3}, "(P, 3)"}});
            if (a.ndim() == 1) return py::cast(Eigen::Vector3d(t.transform.apply(Eigen::Vector3d(a.at(0), a.at(1), a.at(2)))));
            return py::cast(t.transform.apply(to_points(a)));
          },
          py::arg("points"), "Maps (P, 3) points (or one (3,) point); returns the same shape.")
      .def("inverse", [](const PyTransform& t) { return PyTransform{t.transform.inverse()}; })
      .def("__matmul__", [](const PyTransform& a, const PyTransform& b) { return PyTransform{a.transform * b.transform}; },
           "(a @ b) applies b first, then a.")
      .def_static("identity", []() { return PyTransform{}; })
      .def("__repr__", [](const PyTransform& t) {
        const Eigen::AngleAxisd aa(t.transform.rotation());
        const Eigen::Vector3d tr = t.transform.translation();
        char buf[160];
        std::snprintf(buf, sizeof buf, "<Transform rotation %.3f deg, translation (%.4f, %.4f, %.4f) m, rms %.4g m>",
                      aa.angle() * 180.0 / 3.14159265358979323846, tr.x(), tr.y(), tr.z(), t.transform.rms());
        return std::string(buf);
      });

  Dataclass<RansacOptions>(m, "RansacOptions", R"doc(
rigid_transform()'s outlier rejection; the defaults are the C++ core's.

enabled : reject outlier pairs by RANSAC before the fit.
inlier_threshold : metres: a pair is an inlier when |R s + t - d| is at most this.
max_iterations : minimal samples of 3 pairs, at most.
confidence : stop early once an all-inlier sample has been drawn with this probability.
seed : of the random samples.
)doc")
      .field("enabled", &RansacOptions::enabled)
      .field("inlier_threshold", &RansacOptions::inlier_threshold)
      .field("max_iterations", &RansacOptions::max_iterations)
      .field("confidence", &RansacOptions::confidence)
      .field("seed", &RansacOptions::seed)
      .done();

  m.def(
      "rigid_transform",
      [](const py::object& src, const py::object& dst, const py::object& weights, const py::object& ransac,
         const py::kwargs& fields) {
        const bool flag = py::isinstance<py::bool_>(ransac);
        RansacOptions opt = options_with<RansacOptions>("rigid_transform", flag ? py::none() : ransac, fields);
        if (flag) opt.enabled = ransac.cast<bool>();
        DoubleArray s = float_array(src, "src", {{{-1, 3}, "(M, 3)"}});
        DoubleArray d = float_array(dst, "dst", {{{-1, 3}, "(M, 3)"}});
        if (d.shape(0) != s.shape(0))
          throw py::value_error("dst: has " + std::to_string(d.shape(0)) + " points, src has " +
                                std::to_string(s.shape(0)));
        std::vector<double> w;
        if (!weights.is_none()) {
          DoubleArray wa = float_array(weights, "weights", {{{s.shape(0)}, "(M,)"}});
          w.assign(wa.data(), wa.data() + wa.size());
        }
        RigidFit fit = fit_rigid(to_points(s), to_points(d), w, opt);
        return from_fit(fit);
      },
      py::arg("src"), py::arg("dst"), py::arg("weights") = py::none(), py::kw_only(), py::arg("ransac") = false,
      R"doc(
Least-squares rigid transform mapping src onto dst (Kabsch/Umeyama, no scale, no reflection).

Parameters
----------
src, dst : (M, 3) arrays, metres; M >= 3 non-collinear pairs.
weights : (M,) non-negative array, optional.
ransac : True to reject outlier pairs first, or RansacOptions (its defaults otherwise: no RANSAC).
**fields : any field of RansacOptions by name (``inlier_threshold=0.02``, ``seed=3``); they
    override ``ransac``'s.

Returns
-------
Transform with ``.rms`` (weighted RMS residual over the inliers), ``.inliers`` and
``.num_inliers``. ValueError on fewer than 3 pairs, collinear points, NaN or inf.
)doc");
}

}  // namespace mvmocap::bindings
