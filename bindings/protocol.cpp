// The wire protocol, recordings and rigs (docs/protocol.md).
#include "mvmocap/protocol.hpp"

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <optional>

#include "common.hpp"
#include "mvmocap/auth.hpp"
#include "mvmocap/error.hpp"
#include "mvmocap/recording.hpp"
#include "mvmocap/rig.hpp"

namespace mvmocap::bindings {
namespace {

py::array_t<double> positions_of(const Frame& f) {
  py::array_t<double> out({static_cast<py::ssize_t>(f.bodies()), static_cast<py::ssize_t>(f.joints), py::ssize_t{3}});
  std::copy(f.positions.begin(), f.positions.end(), out.mutable_data());
  return out;
}

py::array_t<std::uint8_t> states_of(const Frame& f) {
  py::array_t<std::uint8_t> out({static_cast<py::ssize_t>(f.bodies()), static_cast<py::ssize_t>(f.joints)});
  std::copy(f.states.begin(), f.states.end(), out.mutable_data());
  return out;
}

py::array_t<std::uint64_t> ids_of(const Frame& f) {
  py::array_t<std::uint64_t> out(static_cast<py::ssize_t>(f.bodies()));
  std::copy(f.body_ids.begin(), f.body_ids.end(), out.mutable_data());
  return out;
}

// A key as Python gives it: bytes (16..64 of them).
AuthKey key_of(const py::object& key) {
  if (!py::isinstance<py::bytes>(key))
    throw py::value_error("key: expected bytes (16 to 64 of them), got " + std::string(py::str(py::type::of(key))));
  const std::string raw = key.cast<std::string>();
  try {
    return AuthKey(std::vector<std::uint8_t>(raw.begin(), raw.end()));
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
}

py::bytes encode(int sensor_id, long long sequence, long long timestamp_us, const py::object& positions,
                 const py::object& states, const py::object& body_ids, const py::object& confidence,
                 const py::object& key, long long age_us, int version) {
  if (sensor_id < 0 || sensor_id > 65535) throw py::value_error("sensor_id: must be 0..65535");
  if (sequence < 0 || sequence > 0xFFFFFFFFLL) throw py::value_error("sequence: must be 0..2**32-1");
  if (age_us < 0 || age_us > 0xFFFFFFFFLL) throw py::value_error("age_us: must be 0..2**32-1 microseconds");
  if (version != 1 && version != 2) throw py::value_error("version: must be 1 or 2");
  if (version == 1 && age_us != 0) throw py::value_error("age_us: version 1 has no age at send");
  DoubleArray p = float_array(positions, "positions", {{{-1, -1, 3}, "(B, N, 3)"}});
  auto s = state_array(states, "states", {p.shape(0), p.shape(1)});
  Frame f;
  f.sensor_id = static_cast<std::uint16_t>(sensor_id);
  f.sequence = static_cast<std::uint32_t>(sequence);
  f.timestamp_us = timestamp_us;
  f.age_us = static_cast<std::uint32_t>(age_us);
  f.version = static_cast<std::uint8_t>(version);
  f.joints = static_cast<int>(p.shape(1));
  f.positions.assign(p.data(), p.data() + p.size());
  f.states.assign(s.data(), s.data() + s.size());
  if (body_ids.is_none()) {
    for (py::ssize_t b = 0; b < p.shape(0); ++b) f.body_ids.push_back(static_cast<std::uint64_t>(b));
  } else {
    const py::module_ np = py::module_::import("numpy");
    if (!py::isinstance<py::array>(body_ids)) {  // a list of Python ints: exact, even past int64
      if (!py::isinstance<py::sequence>(body_ids) || py::isinstance<py::str>(body_ids))
        throw py::value_error("body_ids: expected a sequence of integers, one per body");
      const py::sequence seq = py::reinterpret_borrow<py::sequence>(body_ids);
      if (static_cast<py::ssize_t>(seq.size()) != p.shape(0))
        throw py::value_error("body_ids: " + std::to_string(seq.size()) + " ids for " + std::to_string(p.shape(0)) +
                              " bodies");
      for (const auto& item : seq) {
        if (!py::isinstance<py::int_>(item) && !py::isinstance(item, np.attr("integer")))
          throw py::value_error("body_ids: expected integers, got " + std::string(py::str(py::type::of(item))));
        try {
          f.body_ids.push_back(py::int_(item).cast<unsigned long long>());
        } catch (const py::cast_error&) {
          throw py::value_error("body_ids: " + std::string(py::str(item)) + " is not in 0..2**64-1");
        }
      }
    } else {
      py::array ids = py::reinterpret_borrow<py::array>(body_ids);
      if (ids.ndim() != 1 || ids.shape(0) != p.shape(0) || (ids.dtype().kind() != 'i' && ids.dtype().kind() != 'u'))
        throw py::value_error("body_ids: expected " + std::to_string(p.shape(0)) + " integers (one per body), got " +
                              shape_text(ids) + " of dtype " + std::string(py::str(ids.dtype())));
      if (ids.dtype().kind() == 'i' && np.attr("any")(np.attr("less")(ids, 0)).cast<bool>())
        throw py::value_error("body_ids: must be >= 0");
      auto u = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(ids);
      f.body_ids.assign(u.data(), u.data() + u.size());
    }
  }
  if (!confidence.is_none()) {
    DoubleArray c = float_array(confidence, "confidence", {{{p.shape(0), p.shape(1)}, "(B, N)"}});
    f.confidence.assign(c.data(), c.data() + c.size());
  }
  std::optional<AuthKey> k;
  if (!key.is_none()) k = key_of(key);
  const std::vector<std::uint8_t> bytes = encode_frame(f, k ? &*k : nullptr);
  return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

Frame decode(const py::buffer& data, const py::object& key) {
  const py::buffer_info info = data.request();
  if (info.ndim != 1 || info.itemsize != 1) throw py::value_error("data: expected bytes");
  std::string reason;
  Frame f;
  const auto* bytes = static_cast<const std::uint8_t*>(info.ptr);
  const auto size = static_cast<std::size_t>(info.size);
  if (!decode_frame(bytes, size, f, reason)) throw py::value_error("datagram: " + reason);
  if (!key.is_none()) {
    if (!f.tagged) throw py::value_error("datagram: not signed, but a key was given");
    if (!verify_datagram(bytes, size, key_of(key))) throw py::value_error("datagram: its tag was not made with this key (forged or another sensor's)");
  }
  return f;
}

}  // namespace

void define_protocol(py::module_& m) {
  py::class_<Frame>(m, "Frame", "One decoded skeleton frame: B bodies of N joints.")
      .def_readonly("sensor_id", &Frame::sensor_id, "sender's sensor id (65535: a server's fused frame)")
      .def_readonly("sequence", &Frame::sequence)
      .def_readonly("timestamp_us", &Frame::timestamp_us, "capture time, microseconds on the sender's clock")
      .def_readonly("age_us", &Frame::age_us,
                    "microseconds from capture to sending on the sender's clock (version 2; 0 from version 1)")
      .def_readonly("version", &Frame::version, "the datagram's protocol version (1 or 2)")
      .def_readonly("tagged", &Frame::tagged, "it carried an authentication tag (checked only when decoded with a key)")
      .def_property_readonly("body_ids", &ids_of, "(B,) uint64 tracking ids")
      .def_property_readonly("positions", &positions_of, "(B, N, 3) metres; NaN where NotTracked")
      .def_property_readonly("states", &states_of, "(B, N) uint8 tracking states")
      .def_property_readonly("confidence",
                             [](const Frame& f) -> py::object {
                               if (f.confidence.empty()) return py::none();
                               py::array_t<double> out({static_cast<py::ssize_t>(f.bodies()), static_cast<py::ssize_t>(f.joints)});
                               std::copy(f.confidence.begin(), f.confidence.end(), out.mutable_data());
                               return std::move(out);
                             },
                             "(B, N) per-joint confidence, or None")
      .def("__repr__", [](const Frame& f) {
        return "<Frame sensor " + std::to_string(f.sensor_id) + " seq " + std::to_string(f.sequence) + " t " +
               std::to_string(f.timestamp_us) + " us, " + std::to_string(f.bodies()) + " bodies x " +
               std::to_string(f.joints) + " joints>";
      });

  m.def("encode_frame", &encode, py::arg("sensor_id"), py::arg("sequence"), py::arg("timestamp_us"),
        py::arg("positions"), py::arg("states"), py::arg("body_ids") = py::none(), py::arg("confidence") = py::none(),
        py::kw_only(), py::arg("key") = py::none(), py::arg("age_us") = 0, py::arg("version") = 2,
        R"doc(
Encodes one sensor frame as a datagram (docs/protocol.md).

positions: (B, N, 3) metres in the sensor's camera space; states: (B, N); body_ids: (B,) integers
(default 0..B-1); confidence: optional (B, N); key: this sensor's shared key (bytes): the datagram
is signed with HMAC-SHA256. age_us: microseconds from the capture to this send, on the
sender's clock (its pipeline latency; default 0: sent as it was captured, or unknown). version: 2
(default) or 1, the old header without the age. ValueError naming what is wrong (shapes, states, NaN/inf where a
joint is tracked, more than the protocol's 8192 bytes, a key of the wrong size).
)doc");
  m.def("decode_frame", &decode, py::arg("data"), py::kw_only(), py::arg("key") = py::none(),
        "Decodes a datagram; ValueError with the reason for a bad one. With a key, also checks that the datagram "
        "is signed with it.");
  auto as_bytes = [](const AuthKey& k) {
    const std::vector<std::uint8_t> raw = k.bytes();
    return py::bytes(reinterpret_cast<const char*>(raw.data()), raw.size());
  };
  m.def(
      "generate_key", [as_bytes](int size) { return as_bytes(AuthKey::generate(static_cast<std::size_t>(std::max(size, 0)))); },
      py::arg("size") = 32, "A new random key (bytes) from the operating system's generator.");
  m.def(
      "read_key_file",
      [as_bytes](const std::string& path) {
        py::dict out;
        for (const auto& [id, k] : load_key_file(path)) out[py::int_(id)] = as_bytes(k);
        return out;
      },
      py::arg("path"), "A key file (lines '<sensor id> <key as hex>') as {sensor id: key bytes}; OSError naming the line.");
  m.def(
      "write_key_file",
      [](const std::string& path, const py::dict& keys) {
        std::map<int, AuthKey> out;
        for (const auto& [id, key] : keys) {
          const int sensor = id.cast<int>();
          if (sensor < 0 || sensor >= protocol::kFusedSensorId) throw py::value_error("keys: sensor id " + std::to_string(sensor) + " is not 0..65534");
          out.emplace(sensor, key_of(py::reinterpret_borrow<py::object>(key)));
        }
        save_key_file(path, out);
      },
      py::arg("path"), py::arg("keys"), "Writes {sensor id: key bytes} as a key file, atomically, mode 0600.");
  m.attr("FUSED_SENSOR_ID") = protocol::kFusedSensorId;
  m.attr("MAX_DATAGRAM") = protocol::kMaxDatagram;

  py::class_<RecordedFrame>(m, "RecordedFrame", "One record: a datagram decoded and when it was received.")
      .def_readonly("received_us", &RecordedFrame::received_us)
      .def_readonly("frame", &RecordedFrame::frame);
  py::class_<RecordingContents>(m, "RecordingContents", "What read_recording found: whole records and what is past them.")
      .def_readonly("frames", &RecordingContents::frames)
      .def_readonly("valid_bytes", &RecordingContents::valid_bytes)
      .def_readonly("file_bytes", &RecordingContents::file_bytes)
      .def_readonly("damage", &RecordingContents::damage);
  m.def("_read_recording", [](const std::string& path) {
    py::gil_scoped_release release;
    return read_recording(path);
  });
  py::class_<RecordingWriter>(m, "RecordingWriter", "Appends datagrams to a recording (created if missing).")
      .def(py::init<const std::string&>(), py::arg("path"))
      .def(
          "append",
          [](RecordingWriter& w, const py::bytes& datagram, long long received_us) {
            const std::string s = datagram;
            std::string reason;
            Frame f;
            if (!decode_frame(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), f, reason))
              throw py::value_error("datagram: " + reason);
            w.append(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), received_us);
          },
          py::arg("datagram"), py::arg("received_us"))
      .def("flush", &RecordingWriter::flush)
      .def("close", &RecordingWriter::close)
      .def("__enter__", [](RecordingWriter& w) -> RecordingWriter& { return w; })
      .def("__exit__", [](RecordingWriter& w, const py::args&) { w.close(); });

  py::class_<Rig>(m, "Rig", R"doc(
The sensors of a capture set-up and their poses: ``rig.poses[sensor_id]`` is T_world_sensor.
``world`` is "reference" (the reference sensor's camera space) or "floor" (Y up, origin on the floor).
``models`` names the skeleton model of sensors that send another model than the server's (a rig
mixing Kinect v2 and Azure Kinect: their frames are mapped into the server's model by joint names).
)doc")
      .def(py::init([](const py::dict& poses, const std::string& world, int reference, const py::dict& sources,
                       const py::dict& models, const py::dict& calibrations) {
             Rig r;
             const py::object dumps = py::module_::import("json").attr("dumps");
             for (const auto& [key, value] : calibrations) {
               const int id = key.cast<int>();
               if (!poses.contains(key)) throw py::value_error("calibrations: sensor " + std::to_string(id) + " has no pose");
               if (!py::isinstance<py::dict>(value))
                 throw py::value_error("calibrations: sensor " + std::to_string(id) + ": a dict (JSON object)");
               r.calibrations[id] = dumps(value, py::arg("allow_nan") = false).cast<std::string>();
             }
             r.world = world;
             r.reference = reference;
             for (const auto& [key, value] : sources) {
               const int id = key.cast<int>();
               if (!poses.contains(key)) throw py::value_error("sources: sensor " + std::to_string(id) + " has no pose");
               r.sources[id] = value.cast<std::string>();
             }
             for (const auto& [key, value] : models) {
               const int id = key.cast<int>();
               if (!poses.contains(key)) throw py::value_error("models: sensor " + std::to_string(id) + " has no pose");
               r.models[id] = value.cast<std::string>();
             }
             for (const auto& [key, value] : poses) {
               if (py::isinstance<PyTransform>(value)) {  // with the rms of the fit that made it
                 r.sensors[key.cast<int>()] = value.cast<const PyTransform&>().transform;
                 continue;
               }
               const py::object matrix = py::hasattr(value, "matrix") ? value.attr("matrix") : py::reinterpret_borrow<py::object>(value);
               DoubleArray a = float_array(matrix, "poses", {{{4, 4}, "(4, 4)"}});
               r.sensors[key.cast<int>()] = Transform::from_matrix(Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data()));
             }
             try {
               return Rig::from_json(r.to_json());  // the same checks as a file gets
             } catch (const IoError& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("poses"), py::arg("world") = "reference", py::arg("reference") = -1, py::arg("sources") = py::dict(),
           py::arg("models") = py::dict(), py::arg("calibrations") = py::dict())
      .def_readonly("world", &Rig::world)
      .def_readonly("sources", &Rig::sources, "{sensor id: the address its datagrams must come from}")
      .def_readonly("models", &Rig::models,
                    "{sensor id: its skeleton model (a built-in name or a model file)}; a sensor without one "
                    "sends the server's model")
      .def_readonly("reference", &Rig::reference)
      .def_property_readonly("calibrations",
                             [](const Rig& r) {
                               const py::object loads = py::module_::import("json").attr("loads");
                               py::dict out;
                               for (const auto& [id, text] : r.calibrations) out[py::int_(id)] = loads(text);
                               return out;
                             },
                             "{sensor id: how it was calibrated (a dict: method, fitness, ...)}")
      .def_property_readonly("poses",
                             [](const Rig& r) {
                               py::dict out;
                               for (const auto& [id, t] : r.sensors) out[py::int_(id)] = PyTransform{t};
                               return out;
                             },
                             "{sensor id: Transform T_world_sensor; its rms is the residual of the sensor's fit}")
      .def("save", &Rig::save, py::arg("path"))
      .def_static("load", &Rig::load, py::arg("path"))
      .def("to_json", &Rig::to_json);
}

}  // namespace mvmocap::bindings
