#pragma once
// Shared argument checking for the bindings: arrays cross as C-contiguous float64 (positions) and
// uint8 (tracking states), with shapes checked and errors naming the argument (ValueError).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "mvmocap/geometry.hpp"

namespace mvmocap::bindings {

namespace py = pybind11;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

void define_skeleton(py::module_& m);
void define_geometry(py::module_& m);
void define_profile(py::module_& m);
void define_fusion(py::module_& m);
void define_protocol(py::module_& m);
void define_calibration(py::module_& m);
void define_server(py::module_& m);

// Transform as Python sees it: the C++ Transform plus, when it comes from a fit, which pairs
// were inliers (and how many).
struct PyTransform {
  Transform transform;
  py::object inliers = py::none();
  int num_pairs = 0;
};
PyTransform from_fit(const RigidFit& fit);

std::string shape_text(const py::array& a);

/// A shape pattern: -1 matches any extent. `names` describes it for messages, e.g. "(K, N, 3)".
struct ShapePattern {
  std::vector<py::ssize_t> dims;
  const char* names;
};

/// Converts `obj` to a C-contiguous float64 array of one of the given shapes (real numbers only).
DoubleArray float_array(const py::handle& obj, const char* name, const std::vector<ShapePattern>& patterns);

/// Converts `obj` to uint8 tracking states with exactly `shape`; each value must be 0, 1 or 2.
py::array_t<std::uint8_t, py::array::c_style> state_array(const py::handle& obj, const char* name,
                                                          const std::vector<py::ssize_t>& shape);

}  // namespace mvmocap::bindings
