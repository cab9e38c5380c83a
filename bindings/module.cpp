// The compiled module mvmocap._core: one define_<area>() per file, gathered here.
#include <sstream>

#include "common.hpp"
#include "mvmocap/error.hpp"
#include "mvmocap/version.hpp"

namespace mvmocap::bindings {

std::string shape_text(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i) << (a.ndim() == 1 ? "," : "");
  s << ")";
  return s.str();
}

void set_fields(const char* who, const py::kwargs& fields, std::initializer_list<py::object> targets) {
  for (const auto& [key, value] : fields) {
    const std::string name = py::str(key);
    bool done = false;
    for (const py::object& t : targets) {
      for (const py::handle f : py::tuple(t.attr("__match_args__")))
        if (py::str(f).cast<std::string>() == name) {
          py::setattr(t, name.c_str(), value);
          done = true;
          break;
        }
      if (done) break;
    }
    if (!done) {
      std::string known;
      for (const py::object& t : targets)
        for (const py::handle f : py::tuple(t.attr("__match_args__")))
          if (!py::hasattr(t.attr(py::str(f)), "__match_args__"))  // a nested options struct's fields are listed by it
            known += (known.empty() ? "" : ", ") + py::str(f).cast<std::string>();
      throw py::type_error(std::string(who) + ": unknown option '" + name + "' (known: " + known + ")");
    }
  }
}

DoubleArray float_array(const py::handle& obj, const char* name, const std::vector<ShapePattern>& patterns) {
  py::array a = py::module_::import("numpy").attr("asarray")(obj);
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::value_error(std::string(name) + ": expected an array of real numbers, got dtype " +
                          std::string(py::str(a.dtype())));
  bool ok = false;
  for (const auto& p : patterns) {
    if (a.ndim() != static_cast<py::ssize_t>(p.dims.size())) continue;
    ok = true;
    for (std::size_t i = 0; i < p.dims.size(); ++i)
      if (p.dims[i] >= 0 && a.shape(i) != p.dims[i]) ok = false;
    if (ok) break;
  }
  if (!ok) {
    std::string want;
    for (const auto& p : patterns) want += (want.empty() ? "" : " or ") + std::string(p.names);
    throw py::value_error(std::string(name) + ": expected shape " + want + ", got " + shape_text(a));
  }
  return DoubleArray::ensure(a);
}

py::array_t<std::uint8_t, py::array::c_style> state_array(const py::handle& obj, const char* name,
                                                          const std::vector<py::ssize_t>& shape) {
  py::array a = py::module_::import("numpy").attr("asarray")(obj);
  const char kind = a.dtype().kind();
  if (kind != 'i' && kind != 'u')
    throw py::value_error(std::string(name) + ": expected an integer array of tracking states (0, 1, 2), got dtype " +
                          std::string(py::str(a.dtype())));
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i) ok = a.shape(i) == shape[i];
  if (!ok) {
    std::string want = "(";
    for (std::size_t i = 0; i < shape.size(); ++i) want += (i ? ", " : "") + std::to_string(shape[i]);
    throw py::value_error(std::string(name) + ": expected shape " + want + ") to match positions, got " + shape_text(a));
  }
  if (kind == 'u' && a.itemsize() == 1) {
    // Already uint8: no copy when C-contiguous; only the values are checked.
    auto narrow = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
    const std::uint8_t* v = narrow.data();
    const py::ssize_t size = narrow.size();  // (size() multiplies the shape out on every call)
    std::uint8_t worst = 0;
    for (py::ssize_t i = 0; i < size; ++i) worst = v[i] > worst ? v[i] : worst;
    if (worst <= 2) return narrow;
  }
  auto wide = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  py::array_t<std::uint8_t, py::array::c_style> out(shape);
  const std::int64_t* src = wide.data();
  std::uint8_t* dst = out.mutable_data();
  for (py::ssize_t i = 0, size = wide.size(); i < size; ++i) {
    if (src[i] < 0 || src[i] > 2) {
      std::string where;
      for (py::ssize_t d = static_cast<py::ssize_t>(shape.size()) - 1, rest = i; d >= 0; --d) {
        where = std::to_string(rest % shape[d]) + (where.empty() ? "" : ", ") + where;
        rest /= shape[d];
      }
      throw py::value_error(std::string(name) + "[" + where + "] = " + std::to_string(src[i]) +
                            " is not a tracking state (0 NotTracked, 1 Inferred, 2 Tracked)");
    }
    dst[i] = static_cast<std::uint8_t>(src[i]);
  }
  return out;
}

}  // namespace mvmocap::bindings

PYBIND11_MODULE(_core, m) {
  namespace b = mvmocap::bindings;
  m.doc() = "mvmocap's compiled core: skeleton models, rigid fits, body profiles, confidence and fusion.";
  m.attr("__version__") = mvmocap::kVersion;
  pybind11::register_exception<mvmocap::IoError>(m, "MvmocapIOError", PyExc_OSError);
  b::define_skeleton(m);
  b::define_geometry(m);
  b::define_profile(m);
  b::define_fusion(m);
  b::define_protocol(m);
  b::define_calibration(m);
  b::define_server(m);
}
