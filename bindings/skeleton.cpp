#include "mvmocap/skeleton.hpp"

#include <pybind11/native_enum.h>

#include "common.hpp"

namespace mvmocap::bindings {

void define_skeleton(py::module_& m) {
  py::native_enum<TrackingState>(m, "TrackingState", "enum.IntEnum",
                                 "Per-joint tracking state, with the Kinect v2 SDK's values.")
      .value("NOT_TRACKED", TrackingState::NotTracked)
      .value("INFERRED", TrackingState::Inferred)
      .value("TRACKED", TrackingState::Tracked)
      .finalize();

  py::class_<SkeletonModel>(m, "SkeletonModel", R"doc(
A joint set: names, the parent tree, body frames and joint angles (see docs/method.md).

Built-ins: ``kinect_v2()`` (25 joints) and ``azure_kinect()`` (32 joints); others load from a
JSON file with ``SkeletonModel.load(path)``.
)doc")
      .def_static("load", &SkeletonModel::load, py::arg("path"), "Reads a model from a JSON file (OSError if it cannot).")
      .def_static("from_json", &SkeletonModel::from_json, py::arg("text"), "Parses a model from its JSON text.")
      .def_static("builtin", &SkeletonModel::builtin, py::arg("name"), "A built-in model by name.")
      .def_static("builtin_names", &SkeletonModel::builtin_names, "The built-in models' names (the files of cpp/models/).")
      .def_static("named", &SkeletonModel::named, py::arg("name_or_path"),
                  "A built-in model by name, else a model file by its path (OSError naming it).")
      .def("to_json", &SkeletonModel::to_json)
      .def_property_readonly("name", &SkeletonModel::name)
      .def_property_readonly("num_joints", &SkeletonModel::num_joints)
      .def_property_readonly("joint_names", &SkeletonModel::joint_names, "list[str], in joint order")
      .def_property_readonly(
          "parents",
          [](const SkeletonModel& s) {
            py::array_t<std::int64_t> out(s.num_joints());
            for (int j = 0; j < s.num_joints(); ++j) out.mutable_at(j) = s.parents()[j];
            return out;
          },
          "(N,) int64 array: the parent of each joint, -1 for the root")
      .def_property_readonly("root", &SkeletonModel::root)
      .def_property_readonly("bones", &SkeletonModel::bones, "list of (parent, child) joint indices")
      .def("mirror_joints", &SkeletonModel::mirror_joints,
           "Each joint's left/right counterpart's index (a joint on the midline: its own).")
      .def_property_readonly("angle_names",
                             [](const SkeletonModel& s) {
                               std::vector<std::string> names;
                               for (const auto& a : s.angles()) names.push_back(a.name);
                               return names;
                             })
      .def_property_readonly("angle_joints",
                             [](const SkeletonModel& s) {
                               std::vector<int> joints;
                               for (const auto& a : s.angles()) joints.push_back(a.joint);
                               return joints;
                             },
                             "for each angle, the joint its range-of-motion term applies to")
      .def("index", &SkeletonModel::index, py::arg("name"),
           "Index of a joint by name; case, '_' and '-' are ignored. ValueError when unknown.")
      .def("angle_index", &SkeletonModel::angle_index, py::arg("name"))
      .def("__len__", &SkeletonModel::num_joints)
      .def("__repr__", [](const SkeletonModel& s) {
        return "<SkeletonModel '" + s.name() + "': " + std::to_string(s.num_joints()) + " joints, " +
               std::to_string(s.angles().size()) + " angles>";
      });

  m.def("kinect_v2", &kinect_v2, "The Kinect v2 joint set: 25 joints in JointType order, rooted at SpineBase.");
  m.def("azure_kinect", &azure_kinect, "The Azure Kinect joint set: 32 joints in k4abt order, rooted at PELVIS.");
  m.def(
      "joint_mapping",
      [](const SkeletonModel& from, const SkeletonModel& to) {
        const std::vector<int> map = joint_mapping(from, to);
        py::array_t<std::int64_t> out(static_cast<py::ssize_t>(map.size()));
        for (std::size_t n = 0; n < map.size(); ++n) out.mutable_at(n) = map[n];
        return out;
      },
      py::arg("from_model"), py::arg("to_model"),
      R"doc(For each joint of ``to_model``, the joint of ``from_model`` at the same place of the body, or -1:
(N_to,) int64. By name (case, '_' and '-' ignored), and Kinect v2's SpineBase, SpineMid and
SpineShoulder as Azure Kinect's PELVIS, SPINE_NAVEL and SPINE_CHEST.)doc");
}

}  // namespace mvmocap::bindings
