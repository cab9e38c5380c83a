#include "mvmocap/profile.hpp"

#include "common.hpp"

namespace mvmocap::bindings {
namespace {

py::array_t<double> to_numpy(const std::vector<double>& v) {
  py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

}  // namespace

void define_profile(py::module_& m) {
  Dataclass<MeasureOptions>(m, "MeasureOptions", R"doc(
How a body profile is measured (BodyProfile.measure, BodyProfile.from_views); the defaults are the
C++ core's.

min_frames : frames in which both joints of a bone are Tracked, per bone.
allow_partial : leave bones with too few frames unmeasured (NaN) instead of failing.
still_speed_m_s : from_views: a sensor's frame counts as still when its Tracked joints moved less
    than this (median, m/s) since its previous frame, at frame_rate_hz.
frame_rate_hz : from_views: the frames' rate.
)doc")
      .field("min_frames", &MeasureOptions::min_frames)
      .field("allow_partial", &MeasureOptions::allow_partial)
      .field("still_speed_m_s", &MeasureOptions::still_speed_m_s)
      .field("frame_rate_hz", &MeasureOptions::frame_rate_hz)
      .done();

  py::class_<BodyProfile>(m, "BodyProfile", R"doc(
A person's pre-measured bone lengths and the range of motion of their joints.

``BodyProfile(model, bone_lengths=None)``: bone_lengths is an (N,) array in metres (the length of
the bone from joint n's parent to joint n; the root's value is ignored; NaN = unknown). Ranges of
motion start at the model's published defaults.
)doc")
      .def(py::init([](const SkeletonModel& model, const py::object& bone_lengths) {
             if (bone_lengths.is_none()) return BodyProfile(model);
             DoubleArray a = float_array(bone_lengths, "bone_lengths", {{{model.num_joints()}, "(N,)"}});
             return BodyProfile(model, std::vector<double>(a.data(), a.data() + a.size()));
           }),
           py::arg("model"), py::arg("bone_lengths") = py::none())
      .def_static(
          "measure",
          [](const py::object& positions, const py::object& states, const SkeletonModel& model,
             const py::object& options, const py::kwargs& fields) {
            const auto opt = options_with<MeasureOptions>("BodyProfile.measure", options, fields);
            DoubleArray p = float_array(positions, "positions", {{{-1, model.num_joints(), 3}, "(F, N, 3)"}});
            auto s = state_array(states, "states", {p.shape(0), p.shape(1)});
            return BodyProfile::measure(model, p.data(), s.data(), static_cast<int>(p.shape(0)), opt);
          },
          py::arg("positions"), py::arg("states"), py::arg("model"), py::kw_only(), py::arg("options") = py::none(),
          R"doc(
Measures bone lengths from F frames of one person standing in front of one sensor.

positions: (F, N, 3) metres in the sensor's frame; states: (F, N). Each bone's length is the
median over the frames in which both of its joints are Tracked; ``bone_spread`` is 1.4826 x the
median absolute deviation and ``bone_frames`` the number of frames used. ValueError naming the
bones with fewer than ``min_frames`` such frames (unless ``allow_partial``: those stay NaN).
options: MeasureOptions (its defaults otherwise); **fields: any of its fields by name, overriding it.
)doc")
      .def_static(
          "from_views",
          [](const py::object& positions, const py::object& states, const SkeletonModel& model,
             const py::object& options, const py::kwargs& fields) {
            const auto opt = options_with<MeasureOptions>("BodyProfile.from_views", options, fields);
            DoubleArray p = float_array(positions, "positions", {{{-1, -1, model.num_joints(), 3}, "(F, K, N, 3)"}});
            auto s = state_array(states, "states", {p.shape(0), p.shape(1), p.shape(2)});
            const int f = static_cast<int>(p.shape(0)), k = static_cast<int>(p.shape(1));
            py::gil_scoped_release release;
            return BodyProfile::from_views(model, p.data(), s.data(), f, k, opt);
          },
          py::arg("positions"), py::arg("states"), py::arg("model"), py::kw_only(), py::arg("options") = py::none(),
          R"doc(
Measures bone lengths from F frames of K sensors' views of one person, from any take.

positions: (F, K, N, 3) metres, each sensor in its own frame (bone lengths need no calibration);
states: (F, K, N). Every sensor's frames are pooled. A bone is measured, as in ``measure``, over the
frames in which the person stands still: a sensor's frame whose Tracked joints moved less than
``still_speed_m_s`` (median, at ``frame_rate_hz``) since its previous one. Where those are too few,
it is measured over every frame. A bone still short of ``min_frames`` takes its left/right
counterpart's length (its ``bone_frames`` 0). ValueError naming the bones left, unless
``allow_partial``. options: MeasureOptions (its defaults otherwise); **fields: any of its fields by
name, overriding it.
)doc")
      .def_property_readonly("model", &BodyProfile::model)
      .def_property_readonly("bone_lengths", [](const BodyProfile& p) { return to_numpy(p.bone_lengths()); },
                             "(N,) metres: bone from parent to joint n; NaN at the root and where unmeasured")
      .def_property_readonly("bone_spread", [](const BodyProfile& p) { return to_numpy(p.bone_spread()); },
                             "(N,) metres: robust spread of each measured bone")
      .def_property_readonly("bone_frames", [](const BodyProfile& p) { return p.bone_frames(); },
                             "frames each bone was measured from")
      .def_property_readonly("angle_ranges",
                             [](const BodyProfile& p) {
                               py::dict out;
                               for (std::size_t i = 0; i < p.angle_min_deg().size(); ++i)
                                 out[py::str(p.model().angles()[i].name)] =
                                     py::make_tuple(p.angle_min_deg()[i], p.angle_max_deg()[i]);
                               return out;
                             },
                             "{angle name: (min_deg, max_deg)}")
      .def(
          "set_bone_length",
          [](BodyProfile& p, const std::string& joint, double length) { p.set_bone_length(p.model().index(joint), length); },
          py::arg("joint"), py::arg("length_m"))
      .def(
          "set_angle_range",
          [](BodyProfile& p, const std::string& angle, double lo, double hi) {
            p.set_angle_range(p.model().angle_index(angle), lo, hi);
          },
          py::arg("angle"), py::arg("min_deg"), py::arg("max_deg"))
      .def("to_json", &BodyProfile::to_json)
      .def("save", &BodyProfile::save, py::arg("path"), "Writes the profile as JSON, atomically.")
      .def_static(
          "load",
          [](const std::string& path, const SkeletonModel* model) { return BodyProfile::load(path, model); },
          py::arg("path"), py::arg("model") = nullptr,
          "Reads a profile; its model is the built-in one named in the file unless given. OSError if unreadable.")
      .def_static(
          "from_json",
          [](const std::string& text, const SkeletonModel* model) { return BodyProfile::from_json(text, model); },
          py::arg("text"), py::arg("model") = nullptr)
      .def("__repr__", [](const BodyProfile& p) {
        int measured = 0;
        for (double l : p.bone_lengths()) measured += l == l ? 1 : 0;
        return "<BodyProfile for '" + p.model().name() + "': " + std::to_string(measured) + " of " +
               std::to_string(p.model().num_joints() - 1) + " bones measured>";
      });
}

}  // namespace mvmocap::bindings
