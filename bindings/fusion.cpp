#include "mvmocap/fusion.hpp"

#include "common.hpp"
#include "mvmocap/confidence.hpp"

namespace mvmocap::bindings {
namespace {

struct FusionResult {  // an output that was not asked for is None
  py::object positions = py::none(), states = py::none(), weights = py::none(), confidence = py::none();
};

std::optional<BodyProfile> optional_profile(const py::object& profile) {
  if (profile.is_none()) return std::nullopt;
  if (!py::isinstance<BodyProfile>(profile)) throw py::value_error("profile: expected a BodyProfile or None");
  return profile.cast<BodyProfile>();
}

// Checks positions ((K,N,3), or (F,K,N,3) when batch), states and confidence of one call.
struct CheckedInput {
  DoubleArray positions;
  py::array_t<std::uint8_t, py::array::c_style> states;
  std::optional<DoubleArray> confidence;
};

CheckedInput check_input(const py::object& positions, const py::object& states, const py::object& confidence,
                         int joints, bool batch) {
  CheckedInput in;
  in.positions = batch ? float_array(positions, "positions", {{{-1, -1, joints, 3}, "(F, K, N, 3)"}})
                       : float_array(positions, "positions", {{{-1, joints, 3}, "(K, N, 3)"}});
  std::vector<py::ssize_t> shape(in.positions.shape(), in.positions.shape() + in.positions.ndim() - 1);
  in.states = state_array(states, "states", shape);
  if (!confidence.is_none()) {
    std::vector<py::ssize_t> dims(shape.begin(), shape.end());
    in.confidence = float_array(confidence, "confidence", {{dims, batch ? "(F, K, N)" : "(K, N)"}});
  }
  return in;
}

// An output array of `shape`: `reuse`'s array when one is given (checked: C-contiguous, writeable,
// of this dtype and shape), else a new one.
template <class T>
py::array output_array(const py::object* reuse, const char* name, std::vector<py::ssize_t> shape) {
  if (!reuse) return py::array_t<T>(shape);
  const std::string what = std::string("out.") + name;
  if (!py::isinstance<py::array>(*reuse))
    throw py::value_error(what + ": the result given as out has no " + name + " (ask for it in outputs)");
  const auto a = reuse->cast<py::array>();
  if (!a.dtype().is(py::dtype::of<T>()))
    throw py::value_error(what + ": expected dtype " + std::string(py::str(py::dtype::of<T>())) + ", got " +
                          std::string(py::str(a.dtype())));
  bool same = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t i = 0; same && i < shape.size(); ++i) same = a.shape(i) == shape[i];
  if (!same) throw py::value_error(what + ": its shape " + shape_text(a) + " does not fit this call");
  if (!(a.flags() & py::array::c_style) || !a.writeable())
    throw py::value_error(what + ": must be C-contiguous and writeable");
  return a;
}

}  // namespace

void define_fusion(py::module_& m) {
  Dataclass<ConfidenceOptions>(m, "ConfidenceOptions", R"doc(
The confidence terms' settings (docs/method.md); the defaults are the C++ core's.

state_weights : weights of NotTracked, Inferred, Tracked (the paper's 0, 0.3, 0.7).
bone_kernel, bone_scale : g(|l_pre - l|) of the bone-length term: 'inverse', 'cauchy' or 'gaussian', metres.
rom_kernel, rom_scale_below_deg, rom_scale_above_deg : the range-of-motion term past each bound, degrees.
)doc")
      .field(
          "state_weights", [](const ConfidenceOptions& o) { return py::make_tuple(o.state_weights[0], o.state_weights[1], o.state_weights[2]); },
          [](ConfidenceOptions& o, const py::object& v) {
            DoubleArray w = float_array(v, "state_weights", {{{3}, "(3,): NotTracked, Inferred, Tracked"}});
            for (int i = 0; i < 3; ++i) o.state_weights[i] = w.at(i);
          })
      .field(
          "bone_kernel", [](const ConfidenceOptions& o) { return std::string(kernel_name(o.bone_kernel)); },
          [](ConfidenceOptions& o, const std::string& v) { o.bone_kernel = kernel_from_name(v); })
      .field("bone_scale", &ConfidenceOptions::bone_scale)
      .field(
          "rom_kernel", [](const ConfidenceOptions& o) { return std::string(kernel_name(o.rom_kernel)); },
          [](ConfidenceOptions& o, const std::string& v) { o.rom_kernel = kernel_from_name(v); })
      .field("rom_scale_below_deg", &ConfidenceOptions::rom_scale_below_deg)
      .field("rom_scale_above_deg", &ConfidenceOptions::rom_scale_above_deg)
      .def("validate", &ConfidenceOptions::validate, "ValueError naming a bad setting.")
      .done();

  Dataclass<FuserOptions>(m, "FuserOptions", R"doc(
A fuser's settings besides its method (docs/method.md); the defaults are the C++ core's.

confidence : ConfidenceOptions.
motion_scale : 'motion' only: metres per frame of the displacement kernel.
sensor_positions : (K, 3) world-frame sensor positions; required by 'best_view'.
outlier_distance : 'robust': with 3+ estimates of a joint, one that no other comes within this (m) of is rejected.
filter_min_cutoff_hz, filter_beta, frame_rate_hz : 'robust': its causal One Euro filter.
rigid : any method: every fused frame given the profile's bone lengths, the less confident joint of
    a bone moved the more (needs a profile).
rigid_iterations : 'rigid': passes of the weighted projection before the exact one.
)doc")
      .field("confidence", &FuserOptions::confidence)
      .field("motion_scale", &FuserOptions::motion_scale)
      .field(
          "sensor_positions",
          [](const FuserOptions& o) -> py::object {
            if (o.sensor_positions.empty()) return py::none();
            py::array_t<double> a({static_cast<py::ssize_t>(o.sensor_positions.size()), py::ssize_t{3}});
            for (std::size_t k = 0; k < o.sensor_positions.size(); ++k)
              for (int c = 0; c < 3; ++c) a.mutable_at(k, c) = o.sensor_positions[k][c];
            return std::move(a);
          },
          [](FuserOptions& o, const py::object& v) {
            o.sensor_positions.clear();
            if (v.is_none()) return;
            DoubleArray sp = float_array(v, "sensor_positions", {{{-1, 3}, "(K, 3)"}});
            for (py::ssize_t k = 0; k < sp.shape(0); ++k) o.sensor_positions.emplace_back(sp.at(k, 0), sp.at(k, 1), sp.at(k, 2));
          })
      .field("outlier_distance", &FuserOptions::outlier_distance)
      .field("filter_min_cutoff_hz", &FuserOptions::filter_min_cutoff_hz)
      .field("filter_beta", &FuserOptions::filter_beta)
      .field("frame_rate_hz", &FuserOptions::frame_rate_hz)
      .field("rigid", &FuserOptions::rigid)
      .field("rigid_iterations", &FuserOptions::rigid_iterations)
      .done();

  py::class_<FusionResult>(m, "FusionResult", "Fused skeleton(s): positions, states and the weights used.")
      .def_readonly("positions", &FusionResult::positions, "(N, 3) or (F, N, 3) world-frame metres; NaN where NotTracked")
      .def_readonly("states", &FusionResult::states,
                    "(N,) or (F, N) uint8 tracking states; None when fuse_batch was not asked for them")
      .def_readonly("weights", &FusionResult::weights,
                    "(K, N) or (F, K, N): normalised per-sensor weights (each fused joint's sum is 1); "
                    "None when fuse_batch was not asked for them")
      .def_readonly("confidence", &FusionResult::confidence,
                    "(N,) or (F, N): each fused joint's confidence, sum_k w_kn c_kn (0 where NotTracked); "
                    "None when fuse_batch was not asked for it");

  py::class_<Fuser>(m, "Fuser", R"doc(
Fuses K sensors' skeletons (already in the world frame) joint by joint (paper eq. 2).

Parameters
----------
model : SkeletonModel
profile : BodyProfile, optional; required by 'bone_length', 'physical' and 'robust'.
method : 'average', 'state', 'bone_length', 'physical', 'best_view', 'motion' or 'robust'.
options : FuserOptions, optional (its defaults otherwise).
**settings : any field of FuserOptions or ConfidenceOptions by name, e.g. ``bone_scale=0.05``,
    ``sensor_positions=(K, 3)``, ``state_weights=(0, 0.3, 0.7)``; they override ``options``.
)doc")
      .def(py::init([](const SkeletonModel& model, const py::object& profile, const std::string& method,
                       const py::object& options, const py::kwargs& kwargs) {
             FuserOptions o = options.is_none() ? FuserOptions() : options.cast<FuserOptions>();
             py::object wrapped = py::cast(o);
             set_fields("Fuser", kwargs, {wrapped, wrapped.attr("confidence")});
             o = wrapped.cast<FuserOptions>();
             return std::make_unique<Fuser>(model, optional_profile(profile), method_from_name(method), o);
           }),
           py::arg("model"), py::arg("profile") = py::none(), py::arg("method") = "physical", py::kw_only(),
           py::arg("options") = py::none())
      .def_property_readonly("options", &Fuser::options, "The FuserOptions it fuses with (a copy).")
      .def_property_readonly("method", [](const Fuser& f) { return std::string(method_name(f.method())); })
      .def_property_readonly("model", &Fuser::model)
      .def_property_readonly("profile", [](const Fuser& f) -> py::object {
        if (!f.profile()) return py::none();
        return py::cast(*f.profile());
      })
      .def(
          "fuse",
          [](Fuser& f, const py::object& positions, const py::object& states, const py::object& confidence) {
            const int n = f.model().num_joints();
            CheckedInput in = check_input(positions, states, confidence, n, false);
            const int k = static_cast<int>(in.positions.shape(0));
            py::array_t<double> pos({n, 3});
            py::array_t<std::uint8_t> st(n);
            py::array_t<double> w({k, n});
            py::array_t<double> c(n);
            SensorSkeletons s{in.positions.data(), in.states.data(), in.confidence ? in.confidence->data() : nullptr, k};
            f.fuse(s, {pos.mutable_data(), st.mutable_data(), w.mutable_data(), c.mutable_data()});
            return FusionResult{pos, st, w, c};
          },
          py::arg("positions"), py::arg("states"), py::arg("confidence") = py::none(), R"doc(
Fuses one frame: positions (K, N, 3) world-frame metres, states (K, N); optional confidence (K, N)
reported by the sensors, multiplied in. Returns a FusionResult with positions (N, 3), states (N,),
weights (K, N) and confidence (N,). 'motion' remembers this frame for the next call.
)doc")
      .def(
          "fuse_batch",
          [](Fuser& f, const py::object& positions, const py::object& states, const py::object& confidence,
             const std::vector<std::string>& outputs, const py::object& out) {
            const int n = f.model().num_joints();
            CheckedInput in = check_input(positions, states, confidence, n, true);
            const py::ssize_t frames = in.positions.shape(0), k = in.positions.shape(1);
            bool want_states = false, want_weights = false, want_confidence = false;
            for (const std::string& name : outputs) {
              if (name == "states") want_states = true;
              else if (name == "weights") want_weights = true;
              else if (name == "confidence") want_confidence = true;
              else if (name != "positions")
                throw py::value_error("outputs: unknown output '" + name +
                                      "' (positions, states, weights, confidence)");
            }
            const FusionResult* reuse = nullptr;
            if (!out.is_none()) {
              if (!py::isinstance<FusionResult>(out))
                throw py::value_error("out: expected a FusionResult (an earlier call's result), got " +
                                      std::string(py::str(py::type::of(out).attr("__name__"))));
              reuse = &out.cast<const FusionResult&>();
            }
            const py::ssize_t nn = n;
            FusionResult result;
            result.positions = output_array<double>(reuse ? &reuse->positions : nullptr, "positions", {frames, nn, 3});
            if (want_states)
              result.states = output_array<std::uint8_t>(reuse ? &reuse->states : nullptr, "states", {frames, nn});
            if (want_weights)
              result.weights = output_array<double>(reuse ? &reuse->weights : nullptr, "weights", {frames, k, nn});
            if (want_confidence)
              result.confidence = output_array<double>(reuse ? &reuse->confidence : nullptr, "confidence", {frames, nn});
            SensorSkeletons s{in.positions.data(), in.states.data(), in.confidence ? in.confidence->data() : nullptr,
                              static_cast<int>(k)};
            auto data = [](const py::object& a) { return a.cast<py::array>().mutable_data(); };
            FusedSkeletonView view{
                static_cast<double*>(data(result.positions)),
                want_states ? static_cast<std::uint8_t*>(data(result.states)) : nullptr,
                want_weights ? static_cast<double*>(data(result.weights)) : nullptr,
                want_confidence ? static_cast<double*>(data(result.confidence)) : nullptr};
            {
              py::gil_scoped_release release;
              f.fuse_batch(s, static_cast<int>(frames), view);
            }
            return result;
          },
          py::arg("positions"), py::arg("states"), py::arg("confidence") = py::none(), py::kw_only(),
          py::arg("outputs") = std::vector<std::string>{"positions", "states"}, py::arg("out") = py::none(), R"doc(
Fuses F consecutive frames: positions (F, K, N, 3), states (F, K, N), optional confidence
(F, K, N). Runs without the GIL.

outputs : which results to compute: 'positions' (always), 'states' (F, N), 'weights' (F, K, N),
    'confidence' (F, N); default positions and states. The others are None in the result.
out : a FusionResult of an earlier call whose arrays are written again instead of new ones
    (each output asked for must be there with the right shape and dtype). Returns a FusionResult
    holding those same arrays.
)doc")
      .def("reset", &Fuser::reset, "Forgets the previous frame ('motion' is stateful).")
      .def("__repr__", [](const Fuser& f) {
        return "<Fuser method='" + std::string(method_name(f.method())) + "' model='" + f.model().name() + "'>";
      });

  m.def("methods", &method_names, "Names of the fusion methods.");
  m.def("method_needs_profile", [](const std::string& name) { return method_needs_profile(method_from_name(name)); },
        py::arg("method"));

  m.def(
      "confidence_terms",
      [](const py::object& positions, const py::object& states, const SkeletonModel& model, const py::object& profile,
         const py::object& options, const py::kwargs& kwargs) {
        const auto o = options_with<ConfidenceOptions>("confidence_terms", options, kwargs);
        CheckedInput in = check_input(positions, states, py::none(), model.num_joints(), false);
        ConfidenceModel cm(model, optional_profile(profile), o);
        const int k = static_cast<int>(in.positions.shape(0)), n = model.num_joints();
        py::array_t<double> state({k, n}), bone({k, n}), rom({k, n}), total({k, n});
        for (int s = 0; s < k; ++s) {
          const double* p = in.positions.data() + static_cast<std::size_t>(s) * n * 3;
          const std::uint8_t* st = in.states.data() + static_cast<std::size_t>(s) * n;
          double* ws = state.mutable_data() + static_cast<std::size_t>(s) * n;
          double* wb = bone.mutable_data() + static_cast<std::size_t>(s) * n;
          double* wr = rom.mutable_data() + static_cast<std::size_t>(s) * n;
          double* wt = total.mutable_data() + static_cast<std::size_t>(s) * n;
          cm.state_term(st, ws);
          cm.bone_length_term(p, st, wb);
          cm.range_of_motion_term(p, st, wr);
          for (int j = 0; j < n; ++j) wt[j] = ws[j] * wb[j] * wr[j];
        }
        py::dict out;
        out["state"] = state;
        out["bone_length"] = bone;
        out["range_of_motion"] = rom;
        out["total"] = total;
        return out;
      },
      py::arg("positions"), py::arg("states"), py::arg("model"), py::arg("profile") = py::none(), py::kw_only(),
      py::arg("options") = py::none(), R"doc(
Every confidence term on its own, for diagnostics: positions (K, N, 3), states (K, N) ->
{'state', 'bone_length', 'range_of_motion', 'total'}, each (K, N). Without a profile the
bone-length term is 1 and the ranges of motion are the model's defaults. options: ConfidenceOptions;
**settings: any of its fields by name (``bone_scale=0.05``).
)doc");

  m.def(
      "joint_angles",
      [](const py::object& positions, const py::object& states, const SkeletonModel& model) {
        const int n = model.num_joints();
        DoubleArray p = float_array(positions, "positions", {{{n, 3}, "(N, 3)"}, {{-1, n, 3}, "(F, N, 3)"}});
        const bool single = p.ndim() == 2;
        const py::ssize_t frames = single ? 1 : p.shape(0);
        std::vector<py::ssize_t> shape = single ? std::vector<py::ssize_t>{n} : std::vector<py::ssize_t>{frames, n};
        auto s = state_array(states, "states", shape);
        const py::ssize_t a = static_cast<py::ssize_t>(model.angles().size());
        py::array_t<double> out = single ? py::array_t<double>(a) : py::array_t<double>({frames, a});
        for (py::ssize_t f = 0; f < frames; ++f)
          joint_angles(model, p.data() + f * n * 3, s.data() + f * n, out.mutable_data() + f * a);
        return out;
      },
      py::arg("positions"), py::arg("states"), py::arg("model"), R"doc(
Joint angles in degrees, one per ``model.angle_names``: positions (N, 3) or (F, N, 3), states
(N,) or (F, N) -> (A,) or (F, A); NaN where a needed joint is NotTracked or the angle is undefined.
)doc");
}

}  // namespace mvmocap::bindings
