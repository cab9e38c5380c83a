// The server from Python: its option table, its settings, its statistics as objects, the engine
// (datagrams in with the times and sources a caller chooses) and the UDP server run in process.
#include <pybind11/functional.h>

#include <atomic>
#include <memory>

#include "common.hpp"
#include "mvmocap/engine.hpp"
#include "mvmocap/server.hpp"
#include "mvmocap/server_config.hpp"

namespace mvmocap::bindings {
namespace {

struct PyFused {
  Frame frame;
  py::bytes datagram;
  std::int64_t last_arrival_us;
};

struct PyEngineOutput {
  bool accepted = false;
  std::vector<PyFused> fused;
  std::vector<std::string> log;
};

PyEngineOutput to_python(const EngineOutput& out) {
  PyEngineOutput r{out.accepted, {}, out.log};
  for (const auto& f : out.fused)
    r.fused.push_back({f.frame, py::bytes(reinterpret_cast<const char*>(f.datagram.data()), f.datagram.size()),
                       f.last_arrival_us});
  return r;
}

// The UDP server with its own stop flag, run from a Python thread.
struct PyServer {
  std::unique_ptr<Server> server;
  std::atomic<bool> stop{false};
};

}  // namespace

void define_server(py::module_& m) {
  py::class_<ServerOption>(m, "ServerOption", "One option of the server (mvmocap-server --help, --config, mm.Server).")
      .def_readonly("name", &ServerOption::name, "the flag without its dashes, e.g. 'sync-window'")
      .def_readonly("metavar", &ServerOption::metavar, "what its value is, e.g. 'MS'; '' for a switch")
      .def_readonly("help", &ServerOption::help)
      .def_readonly("repeatable", &ServerOption::repeatable, "may be given more than once")
      .def_readonly("default", &ServerOption::default_value, "as text; '' for none")
      .def("__repr__", [](const ServerOption& o) { return "<ServerOption --" + o.name + ">"; });
  m.def("server_options", &server_options, "The server's options, in mvmocap-server --help order.");

  py::class_<SensorStats>(m, "SensorStats", "One sensor's counters in the server (docs/protocol.md).")
      .def_readonly("sensor_id", &SensorStats::sensor_id)
      .def_readonly("live", &SensorStats::live, "sending now (not silent past the sensor timeout)")
      .def_readonly("received", &SensorStats::received, "datagrams taken")
      .def_readonly("malformed", &SensorStats::malformed)
      .def_readonly("duplicate", &SensorStats::duplicate)
      .def_readonly("out_of_order", &SensorStats::out_of_order)
      .def_readonly("late", &SensorStats::late, "captured before the last fused frame: dropped")
      .def_readonly("rejected", &SensorStats::rejected, "of another joint count than the model's")
      .def_readonly("unauthenticated", &SensorStats::unauthenticated, "unsigned although the server has keys")
      .def_readonly("forged", &SensorStats::forged, "a tag this sensor's key did not make")
      .def_readonly("replayed", &SensorStats::replayed)
      .def_readonly("wrong_source", &SensorStats::wrong_source, "from another address than the rig's source")
      .def_readonly("dropouts", &SensorStats::dropouts, "times it went silent")
      .def_readonly("clock_offset_us", &SensorStats::clock_offset_us,
                    "server clock - sensor clock (with the least network delay, without its pipeline latency)")
      .def_readonly("protocol_version", &SensorStats::protocol_version,
                    "of its last datagram (1: no age at send, its latency is inside its offset)")
      .def_readonly("latency_p50_us", &SensorStats::latency_p50_us,
                    "median capture-to-send latency of its last 1024 frames, its own clock; -1: unknown (version 1)")
      .def_readonly("latency_p99_us", &SensorStats::latency_p99_us, "99th percentile of the same; -1: unknown")
      .def_readonly("drift_ppm", &SensorStats::drift_ppm,
                    "its clock's drift against the server's, ppm (positive: it runs slow); 0 until fitted")
      .def_readonly("clock_steps", &SensorStats::clock_steps, "steps of its clock found (offset estimated anew)")
      .def_readonly("clock_suspect", &SensorStats::clock_suspect,
                    "frames far later than its offset allows (delayed, or a clock set back): not fused")
      .def_readonly("buffered", &SensorStats::buffered, "fusing at instants: its frames held for interpolation (bounded)")
      .def("__repr__", [](const SensorStats& s) {
        return "<SensorStats " + std::to_string(s.sensor_id) + (s.live ? " live" : " gone") + ", received " +
               std::to_string(s.received) + ">";
      });

  py::class_<ServerStats>(m, "ServerStats", "The server's statistics: per sensor, and what no sensor is charged with.")
      .def_readonly("sensors", &ServerStats::sensors, "[SensorStats], by sensor id")
      .def_readonly("malformed_unattributed", &ServerStats::malformed_unattributed,
                    "bad datagrams whose sensor id could not be read")
      .def_readonly("over_sensor_limit", &ServerStats::over_sensor_limit)
      .def_readonly("unknown_sensor", &ServerStats::unknown_sensor, "of sensor ids outside the rig / key file")
      .def_readonly("recorded_bytes", &ServerStats::recorded_bytes, "whole records in the recording file")
      .def_readonly("recording_error", &ServerStats::recording_error, "why recording stopped, or ''")
      .def_readonly("fused_frames", &ServerStats::fused_frames)
      .def_readonly("fused_bodies", &ServerStats::fused_bodies)
      .def_readonly("latency_p50_us", &ServerStats::latency_p50_us, "last datagram in -> fused frame out")
      .def_readonly("latency_p99_us", &ServerStats::latency_p99_us)
      .def_readonly("latency_max_us", &ServerStats::latency_max_us)
      .def_readonly("profile", &ServerStats::profile,
                    "'given' (--profile), 'learning' (online, not steady yet) or 'learned'")
      .def_readonly("profile_bones_steady", &ServerStats::profile_bones_steady)
      .def("sensor", [](const ServerStats& st, int id) {
             for (const auto& s : st.sensors)
               if (s.sensor_id == id) return s;
             throw py::key_error("no statistics of sensor " + std::to_string(id));
           }, py::arg("sensor_id"), "One sensor's counters (KeyError when it never sent).")
      .def("to_json", &ServerStats::to_json)
      .def_static("from_json", &ServerStats::from_json, py::arg("text"),
                  "From to_json()'s text (mvmocap-server's 'stats {...}' lines).")
      .def("__str__", &ServerStats::to_text)
      .def("__repr__", [](const ServerStats& st) {
        return "<ServerStats " + std::to_string(st.sensors.size()) + " sensors, " + std::to_string(st.fused_frames) +
               " fused frames>";
      });

  py::class_<ServerSettings>(m, "ServerSettings", R"doc(
The server's settings as mvmocap-server's flags give them: apply(name, value) for each (names as in
server_options(), values as text), apply_config(json_text) for a --config file.
)doc")
      .def(py::init<>())
      .def_property_readonly("output", [](const ServerSettings& s) { return s.options.outputs; },
                             "the fused frames' destinations so far")
      .def_property_readonly("raw_output", [](const ServerSettings& s) { return s.options.raw_outputs; })
      .def("apply", &ServerSettings::apply, py::arg("name"), py::arg("value"))
      .def("apply_config", &ServerSettings::apply_config, py::arg("json_text"), py::arg("origin") = "config")
      .def("apply_arguments", &ServerSettings::apply_arguments, py::arg("options"),
           "[(name, value), ...] in command-line order: ('config', PATH) reads a --config file; a repeatable "
           "option given here replaces the config file's list.");

  m.def(
      "bodies_at_instants",
      [](const py::handle& capture_us, const py::handle& positions, const py::handle& states,
         const py::handle& instants_us) {
        auto times = [](const py::handle& obj, const char* name) {
          const auto a = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(obj);
          if (!a || a.ndim() != 1)
            throw py::value_error(std::string(name) + ": a 1-d array of microseconds");
          return std::vector<std::int64_t>(a.data(), a.data() + a.size());
        };
        const std::vector<std::int64_t> c = times(capture_us, "capture_us"), t = times(instants_us, "instants_us");
        const DoubleArray p = float_array(positions, "positions", {{{static_cast<py::ssize_t>(c.size()), -1, 3}, "(F, N, 3)"}});
        const auto n = p.shape(1);
        const auto st = state_array(states, "states", {static_cast<py::ssize_t>(c.size()), n});
        BodiesAtInstants r;
        try {
          r = bodies_at_instants(c, std::vector<double>(p.data(), p.data() + p.size()),
                                 std::vector<std::uint8_t>(st.data(), st.data() + st.size()), static_cast<int>(n), t);
        } catch (const std::invalid_argument& e) {
          throw py::value_error(e.what());
        }
        const auto k = static_cast<py::ssize_t>(t.size());
        py::array_t<double> po({k, n, static_cast<py::ssize_t>(3)});
        py::array_t<std::uint8_t> so({k, n});
        py::array_t<std::uint8_t> ko(k);
        std::copy(r.positions.begin(), r.positions.end(), po.mutable_data());
        std::copy(r.states.begin(), r.states.end(), so.mutable_data());
        std::copy(r.kind.begin(), r.kind.end(), ko.mutable_data());
        return py::make_tuple(po, so, ko);
      },
      py::arg("capture_us"), py::arg("positions"), py::arg("states"), py::arg("instants_us"), R"doc(
One sensor's single-body frames brought to the given instants by the server's own rule for fusion at
instants (docs/method.md, "Bodies at an output instant"): for fusing arrays offline as the server
fuses streams. capture_us (F,) increasing, positions (F, N, 3), states (F, N), instants_us (T,)
non-decreasing, all on one clock. Returns (positions (T, N, 3), states (T, N), kind (T,)): kind 1
where the body was taken as it is (a frame within 1 ms) or interpolated, 2 where predicted past the
newest frame (for at most one frame interval), 0 where none (states 0, positions 0).
)doc");

  py::class_<PyFused>(m, "FusedOutput", "A fused frame the engine emits: .frame, its .datagram, .last_arrival_us.")
      .def_readonly("frame", &PyFused::frame)
      .def_readonly("datagram", &PyFused::datagram)
      .def_readonly("last_arrival_us", &PyFused::last_arrival_us);
  py::class_<PyEngineOutput>(m, "EngineOutput", "What one engine call asks the transport to do.")
      .def_readonly("accepted", &PyEngineOutput::accepted, "the datagram was taken (forward it, record it)")
      .def_readonly("fused", &PyEngineOutput::fused, "[FusedOutput] to send and record, in order")
      .def_readonly("log", &PyEngineOutput::log, "lines for the operator");

  py::class_<Engine>(m, "Engine", R"doc(
The server's engine without sockets or clocks: datagrams go in with the arrival time (microseconds,
any monotonic clock) and source address a caller gives; what to forward, send and record comes out.
For tests, simulations and replays at any speed; mm.Server runs the real UDP server.
)doc")
      .def(py::init([](const ServerSettings& settings) { return std::make_unique<Engine>(settings.resolve()); }),
           py::arg("settings"))
      .def(
          "receive",
          [](Engine& e, const py::bytes& data, std::int64_t now_us, const std::string& source) {
            const std::string bytes = data;  // a copy the engine can read without the GIL
            const SourceAddress from = source.empty() ? SourceAddress() : SourceAddress::parse(source);
            const EngineOutput* out = nullptr;
            {
              py::gil_scoped_release release;
              out = &e.receive(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), now_us, from);
            }
            return to_python(*out);
          },
          py::arg("data"), py::arg("now_us"), py::arg("source") = "",
          "A datagram that arrived at now_us from source ('IP:PORT'; '' for none).")
      .def(
          "tick",
          [](Engine& e, std::int64_t now_us) {
            const EngineOutput* out = nullptr;
            {
              py::gil_scoped_release release;
              out = &e.tick(now_us);
            }
            return to_python(*out);
          },
          py::arg("now_us"), "Emits the groups whose wait is over.")
      .def("flush", [](Engine& e, std::int64_t now_us) { return to_python(e.flush(now_us)); }, py::arg("now_us"),
           "Emits every open group.")
      .def_property_readonly("next_deadline", &Engine::next_deadline)
      .def("stats", &Engine::stats)
      .def_property_readonly("warnings", &Engine::warnings);

  py::class_<PyServer>(m, "_Server", "The UDP server in this process (use mvmocap.Server).")
      .def(py::init([](const ServerSettings& settings) {
             auto s = std::make_unique<PyServer>();
             s->server = std::make_unique<Server>(settings.resolve());
             return s;
           }),
           py::arg("settings"))
      .def_property_readonly("address", [](const PyServer& s) { return s.server->address(); })
      .def("on_log", [](PyServer& s, std::function<void(const std::string&)> sink) { s.server->on_log(std::move(sink)); },
           py::arg("sink"), "sink(line) is called (with the GIL) for every log line, from run()'s thread.")
      .def("run", [](PyServer& s) { s.server->run(s.stop); }, py::call_guard<py::gil_scoped_release>(),
           "Serves until stop(); then fuses what is pending and closes the recording. Without the GIL.")
      .def("stop", [](PyServer& s) { s.stop.store(true); })
      .def("stats", [](const PyServer& s) { return s.server->stats(); }, py::call_guard<py::gil_scoped_release>());
}

}  // namespace mvmocap::bindings
