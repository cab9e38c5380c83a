#pragma once
// Shared argument checking for the bindings: arrays cross as C-contiguous float64 (positions) and
// uint8 (tracking states), with shapes checked and errors naming the argument (ValueError).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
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

/// Keyword arguments onto option objects bound with Dataclass: each name is set on the first of
/// `targets` that has that field (its setter converts and checks the value); TypeError naming
/// `who`, the name and every known field for one that none has.
void set_fields(const char* who, const py::kwargs& fields, std::initializer_list<py::object> targets);

/// `options` (None: the C++ defaults) with `fields` overriding its fields by name: what every
/// function that takes an options struct does with ``options=None, **fields``.
template <class T>
T options_with(const char* who, const py::object& options, const py::kwargs& fields) {
  py::object o = py::cast(options.is_none() ? T{} : options.cast<T>());
  set_fields(who, fields, {o});
  return o.cast<T>();
}

/// An options struct bound as a dataclass, after pycolmap's MakeDataclass: every field readable
/// and writable, a constructor taking any field by keyword, ``__repr__``, ``todict()``, ``==`` and
/// copies. The defaults are the C++ struct's alone. Declare each field with field(), then done().
template <class T>
class Dataclass {
 public:
  Dataclass(py::handle scope, const char* name, const char* doc)
      : cls_(scope, name, doc), fields_(std::make_shared<std::vector<std::string>>()) {}

  /// A field stored as it is in the struct.
  template <class V>
  Dataclass& field(const char* name, V T::*member, const char* doc = "") {
    cls_.def_readwrite(name, member, doc);
    fields_->emplace_back(name);
    return *this;
  }
  /// A field converted on the way (an enum by name, an array): its getter and setter.
  template <class Get, class Set>
  Dataclass& field(const char* name, Get&& get, Set&& set, const char* doc = "") {
    cls_.def_property(name, std::forward<Get>(get), std::forward<Set>(set), doc);
    fields_->emplace_back(name);
    return *this;
  }
  /// Anything else the class has (methods).
  template <class... Args>
  Dataclass& def(Args&&... args) {
    cls_.def(std::forward<Args>(args)...);
    return *this;
  }

  py::class_<T> done() {
    const auto fields = fields_;
    py::tuple names(fields->size());
    for (std::size_t i = 0; i < fields->size(); ++i) names[i] = py::str((*fields)[i]);
    cls_.attr("__match_args__") = names;  // the field names, in order, as a dataclass has them
    cls_.def(py::init([](const py::kwargs& values) {
      py::object self = py::cast(T{});
      set_fields(py::str(self.attr("__class__").attr("__name__")).cast<std::string>().c_str(), values, {self});
      return self.cast<T>();
    }), "Any field by name; the others keep the C++ defaults.");
    cls_.def("todict", [fields](const py::object& self) {
      py::dict out;
      for (const std::string& f : *fields) {
        py::object v = self.attr(f.c_str());
        if (py::hasattr(v, "todict")) v = v.attr("todict")();
        else if (py::isinstance<py::array>(v)) v = v.attr("tolist")();
        out[py::str(f)] = v;
      }
      return out;
    }, "The fields as a dict (nested options as dicts, arrays as lists).");
    cls_.def("__eq__", [](const py::object& self, const py::object& other) -> py::object {
      if (!py::isinstance<T>(other)) return py::reinterpret_borrow<py::object>(Py_NotImplemented);
      return py::bool_(self.attr("todict")().equal(other.attr("todict")()));
    }, py::arg("other"));
    cls_.attr("__hash__") = py::none();  // mutable: no hash, as a dataclass with eq
    cls_.def("__repr__", [fields](const py::object& self) {
      std::string out = std::string(py::str(self.attr("__class__").attr("__name__"))) + "(";
      for (const std::string& f : *fields)
        out += std::string(out.back() == '(' ? "" : ", ") + f + "=" + std::string(py::repr(self.attr(f.c_str())));
      return out + ")";
    });
    cls_.def("__copy__", [](const T& self) { return T(self); });
    cls_.def("__deepcopy__", [](const T& self, const py::dict&) { return T(self); }, py::arg("memo"));
    return cls_;
  }

 private:
  py::class_<T> cls_;
  std::shared_ptr<std::vector<std::string>> fields_;
};

}  // namespace mvmocap::bindings
