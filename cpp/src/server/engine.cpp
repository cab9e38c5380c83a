// The engine: admission -> clock offsets -> grouping -> world frame and association -> fusion and
// output, composed with the arrival times it is given (no socket, no clock of its own).
#include "mvmocap/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <stdexcept>

#include "server/admission.hpp"
#include "server/association.hpp"
#include "server/fusion_output.hpp"
#include "server/grouping.hpp"
#include "server/instants.hpp"
#include "server/profile_learner.hpp"
#include "server/sensor_models.hpp"
#include "server/sensors.hpp"

namespace mvmocap {

using namespace detail;

namespace {
ServerOptions validated(ServerOptions o) {
  o.validate();
  return o;
}

}  // namespace

struct Engine::Impl {
  ServerOptions opt;
  SkeletonModel model;
  ServerOptions fusing;  // what the people's fusers are made with: opt, or 'state' while a profile is learned
  std::optional<ProfileLearner> learner;  // without --profile, until the profile is learned
  int learned_bones = 0;
  std::int64_t wall_minus_server;
  std::int64_t timeout = 0, offset_window = 0;
  SensorTable sensors;
  EngineCounters counters;
  SensorModels models;  // each sensor's skeleton model, mapped into `model`
  Admission admission;
  Grouper grouper;
  Instants instants;
  bool at_instants;
  Tracks tracks;
  FusedFrameBuilder builder;
  std::vector<int> known;  // sensor ids in fusion order (sorted)
  std::uint32_t fused_sequence = 0;
  std::uint64_t fused_frames = 0, fused_bodies = 0;
  EngineOutput out;
  std::vector<std::string> warnings;  // from the options, before any datagram
  std::int64_t unassociated_said = 0;   // when the server last said that one person's views stayed apart
  Frame scratch;
  std::vector<Slot> ready;

  Impl(ServerOptions o, std::int64_t wall)
      : opt(validated(std::move(o))),
        model(SkeletonModel::named(opt.model)),
        wall_minus_server(wall),
        models(model, opt.rig),
        admission(opt, models),
        grouper(opt, sensors),
        instants(opt.rate_hz, static_cast<std::int64_t>(opt.latency_ms * 1000.0)),
        at_instants(opt.fuse_at == ServerOptions::FuseAt::Instants),
        tracks(opt.association_distance_m),
        builder(model.num_joints()) {
    timeout = static_cast<std::int64_t>(opt.sensor_timeout_s * 1e6);
    offset_window = static_cast<std::int64_t>(opt.offset_window_s * 1e6);
    if (opt.profile && opt.profile->model().name() != model.name())
      throw std::invalid_argument("profile: it is for skeleton model '" + opt.profile->model().name() +
                                  "', the server uses '" + model.name() + "'");
    fusing = opt;
    if (!opt.profile) {
      learner.emplace(model);
      fusing.method = FusionMethod::State;
      fusing.fuser.rigid = false;
    }
    make_person_fuser(fusing, model, {0});  // checks the method's requirements now rather than at the first frame
    if (opt.rig && admission.strict())
      for (const auto& [id, pose] : opt.rig->sensors)
        if (!opt.keys.count(id))
          warnings.push_back("sensor " + std::to_string(id) + " is in the rig but has no key: it will be ignored");
  }

  void begin() {
    out.accepted = false;
    out.fused.clear();
    out.log.clear();
  }

  static std::string ms(std::int64_t us) {
    char text[48];
    std::snprintf(text, sizeof text, "%+.1f ms", static_cast<double>(us) / 1000.0);
    return text;
  }
  // The frame's send instant on the sensor's clock: its capture plus its age at send (version 2);
  // version 1 says no age, so its capture (its latency then stays inside the offset).
  static std::int64_t sent_instant(const Frame& f) { return f.timestamp_us + static_cast<std::int64_t>(f.age_us); }

  // The sensor's clock against the server's, from this frame (in `scratch`, arrived at `now`): the
  // offset (network delay only), the latency, drift and steps. `capture` is the frame's capture
  // instant on the server's clock, capture_instant(). False: the frame is suspect (hold_out).
  bool follow_clock(SensorState& s, int id, std::int64_t now, std::int64_t& capture) {
    const std::string who = "sensor " + std::to_string(id);
    s.stats.protocol_version = scratch.version;
    if (scratch.version < 2) {
      if (!s.said_v1) {
        s.said_v1 = true;
        out.log.push_back(who + " sends protocol version 1 (no age at send): its pipeline latency cannot be "
                                "separated from its clock offset, so its frames are placed that much late");
      }
    } else {
      s.ages[s.age_count++ % s.ages.size()] = scratch.age_us;
    }
    if (s.stats.received > 1 && scratch.timestamp_us < s.last_timestamp && scratch.sequence == s.max_sequence &&
        !s.said_backwards) {
      s.said_backwards = true;
      out.log.push_back(who + ": its timestamps go backwards (frame " + std::to_string(scratch.sequence) + " " +
                        ms(scratch.timestamp_us - s.last_timestamp) + " after the one before it)");
    }
    if (scratch.sequence == s.max_sequence) s.last_timestamp = scratch.timestamp_us;
    const SensorClock::Sample sample = s.clock.add(now, sent_instant(scratch), offset_window);
    s.stats.clock_offset_us = s.clock.offset(now);
    s.stats.drift_ppm = s.clock.drift_ppm();
    if (sample == SensorClock::Sample::Stepped) {
      ++s.stats.clock_steps;
      if (s.steps_said++ < 5)
        out.log.push_back(who + ": its clock stepped " + (s.clock.step_us() > 0 ? "back" : "ahead") + " by " +
                          ms(std::llabs(s.clock.step_us())).substr(1) + " (NTP, or its PC restarted); offset estimated anew" +
                          (s.steps_said == 5 ? " (further steps are only counted)" : ""));
    }
    if (s.clock.drift_known() && std::abs(s.stats.drift_ppm) > 1000.0 && !s.said_drift) {
      s.said_drift = true;
      char text[160];
      std::snprintf(text, sizeof text, ": its clock runs %+.0f ppm against the server's (%.2f %%; PCs differ by "
                    "10-50 ppm): followed, but check it", s.stats.drift_ppm, s.stats.drift_ppm * 1e-4);
      out.log.push_back(who + text);
    }
    capture = capture_instant(s, scratch, now);
    return sample != SensorClock::Sample::Suspect;
  }

  // A frame far later than the sensor's offset allows (a delayed datagram, or the start of a step
  // back of its clock): not fused at a guessed instant.
  void hold_out(SensorState& s, int id, std::int64_t now) {
    if (s.stats.clock_suspect++ < 3)
      out.log.push_back("sensor " + std::to_string(id) + ": frame " + std::to_string(scratch.sequence) + " arrived " +
                        ms(now - sent_instant(scratch) - s.stats.clock_offset_us).substr(1) +
                        " later than its clock offset allows (a delayed datagram, or its clock set back); not fused" +
                        (s.stats.clock_suspect == 3 ? " (further ones are only counted)" : ""));
  }

  /// A frame's capture instant on the server's clock: its capture timestamp plus the sensor's
  /// clock offset at `now`. The offset comes from the send instants, so a tracker's latency moves
  /// the frame back to when it was captured rather than being taken for clock offset.
  static std::int64_t capture_instant(const SensorState& s, const Frame& f, std::int64_t now) {
    return s.clock.to_server(f.timestamp_us, now);
  }

  void receive(const std::uint8_t* data, std::size_t size, std::int64_t now, const SourceAddress& from) {
    std::string reason;
    if (!decode_frame(data, size, scratch, reason)) {
      admission.malformed(data, size, sensors, counters);
      return;
    }
    const auto [found, fresh] = admission.admit(scratch, data, size, from, sensors, counters, out.log);
    if (!found) return;
    SensorState& s = *found;
    const int id = scratch.sensor_id;
    if (!s.stats.live) {  // first frame, or back after a timeout: a new stream
      if (!fresh) out.log.push_back("sensor " + std::to_string(id) + " is back");
      s.stats.live = true;
      admission.new_stream(s);
      instants.forget(id);
      // Its clock offset is kept (one new sample is a noisy estimate) unless its clock was reset.
      if (!s.clock.empty() && std::llabs(now - sent_instant(scratch) - s.clock.offset(now)) > kClockResetUs) {
        out.log.push_back("sensor " + std::to_string(id) + ": its clock moved by " +
                          ms(now - sent_instant(scratch) - s.clock.offset(now)) + " while it was away; estimated anew");
        s.clock.clear();
      }
      if (std::find(known.begin(), known.end(), id) == known.end()) {
        known.insert(std::upper_bound(known.begin(), known.end(), id), id);
        for (Track& t : tracks.all()) t.fuser = make_person_fuser(fusing, model, known);  // the sensor count changed; ids stay
      }
    }
    if (!admission.in_sequence(s, scratch, out.log)) return;
    models.to_output(models.of(id), scratch);
    ++s.stats.received;
    s.last_arrival = now;
    grouper.arrived(now);
    out.accepted = true;
    std::int64_t capture = 0;
    const bool trusted = follow_clock(s, id, now, capture);
    if (at_instants) {
      if (!trusted) return hold_out(s, id, now);
      if (!instants.add(id, scratch, capture, now)) ++s.stats.late;  // not after its own newest frame
      const std::int64_t interval = instants.interval(id);
      if (!s.said_fast && interval > 0 && kMaxAutoRateHz * static_cast<double>(interval) < 0.9e6) {
        s.said_fast = true;
        out.log.push_back("sensor " + std::to_string(id) + " sends " + std::to_string(1000000 / interval) +
                          " frames/s; the output rate stays at most " + std::to_string(static_cast<int>(kMaxAutoRateHz)) +
                          " Hz (--rate sets it)");
      }
      ready.clear();
      instants.due(now, ready);
      emit_ready(now);
      return;
    }
    if (grouper.late(capture)) {
      if (s.stats.late++ < 3)
        out.log.push_back("sensor " + std::to_string(id) + ": frame " + std::to_string(scratch.sequence) +
                          " is late (captured " + std::to_string((grouper.last_emitted() - capture) / 1000.0) +
                          " ms before the last fused frame); dropped" +
                          (s.stats.late == 3 ? " (further late frames are only counted)" : ""));
      return;
    }
    if (!trusted) return hold_out(s, id, now);
    ready.clear();
    if (!grouper.place(id, scratch, capture, now, ready)) ++s.stats.late;
    emit_ready(now);
  }

  void tick(std::int64_t now) {
    for (auto& [id, s] : sensors)
      if (s.stats.live && now - s.last_arrival > timeout) {
        s.stats.live = false;
        ++s.stats.dropouts;
        instants.forget(id);
        out.log.push_back("sensor " + std::to_string(id) + " went silent; fusing without it");
      }
    ready.clear();
    if (at_instants)
      instants.due(now, ready);
    else
      grouper.due(now, ready);
    emit_ready(now);
    tracks.forget_older(now, timeout);
  }

  void emit_ready(std::int64_t now) {
    for (Slot& slot : ready) emit(slot, now);
    ready.clear();
  }

  // A group: its bodies into the world, joined into people, each fused with its track's fuser.
  void emit(Slot& slot, std::int64_t now) {
    const int n = model.num_joints(), k = static_cast<int>(known.size());
    const std::vector<Body> bodies = world_bodies(slot, opt.rig, known, n);
    EngineOutput::Fused& fused = out.fused.emplace_back();
    builder.start(fused.frame, fused_sequence++, slot.ref + wall_minus_server);
    std::vector<bool> taken(tracks.all().size(), false);
    const auto people = associate(bodies, opt.association_distance_m);
    say_if_unassociated(bodies, people, now);
    for (const auto& [root, members] : people) {
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();
      for (int i : members) centre += bodies[i].centre;
      centre /= static_cast<double>(members.size());
      Track& track = tracks.match(members, bodies, centre, taken, [&] { return make_person_fuser(fusing, model, known); });
      const bool room = builder.add(track, members, bodies, k, fused.frame);
      track.centre = centre;
      track.last_seen = now;
      if (!room) break;
    }
    encode_frame(fused.frame, fused.datagram);
    fused.last_arrival_us = slot.last_arrival;
    ++fused_frames;
    fused_bodies += fused.frame.bodies();
    if (learner && fused.frame.bodies() == 1) {
      learner->add(fused.frame.positions.data(), fused.frame.states.data());
      if (learner->ready()) use_learned_profile();
    }
  }

  // The profile learned: from now on the people are fused with the method asked for, and with it.
  void use_learned_profile() {
    const BodyProfile learned = learner->profile();
    learned_bones = learner->steady_bones();
    const std::uint64_t frames = learner->frames();
    learner.reset();
    fusing = opt;
    fusing.profile = learned;
    for (Track& t : tracks.all()) t.fuser = make_person_fuser(fusing, model, known);
    out.log.push_back("profile learned from " + std::to_string(frames) + " fused frames (" +
                      std::to_string(learned_bones) + " of " + std::to_string(model.bones().size()) +
                      " bones); fusing with " + method_name(opt.method) + (opt.fuser.rigid ? ", rigid" : "") + " now");
    if (opt.save_profile.empty()) return;
    try {
      learned.save(opt.save_profile);
      out.log.push_back("profile written to " + opt.save_profile);
    } catch (const std::exception& e) {
      out.log.push_back(std::string("could not write the profile: ") + e.what());
    }
  }

  // Every sensor of the group sees one body, yet they are not one person: most likely a rig whose
  // poses or sensor ids are not these sensors'. Said at once, then at most every 10 s.
  void say_if_unassociated(const std::vector<Body>& bodies, const std::map<int, std::vector<int>>& people,
                           std::int64_t now) {
    if (people.size() < 2 || bodies.size() != people.size() ||
        (unassociated_said != 0 && now - unassociated_said < 10'000'000))
      return;
    for (std::size_t i = 0; i < bodies.size(); ++i)
      for (std::size_t j = 0; j < i; ++j)
        if (bodies[i].sensor == bodies[j].sensor) return;  // one sensor sees two: perhaps two people
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < bodies.size(); ++i)
      for (std::size_t j = 0; j < i; ++j) nearest = std::min(nearest, (bodies[i].centre - bodies[j].centre).norm());
    std::string ids;
    for (const Body& b : bodies) ids += (ids.empty() ? "" : ", ") + std::to_string(b.sensor_id);
    char metres[64];
    std::snprintf(metres, sizeof metres, "%.2f m apart at the nearest (--association-distance %.2f m)", nearest,
                  opt.association_distance_m);
    out.log.push_back("sensors " + ids + " each see one body, but " + metres +
                      ": fused as separate people; check that the rig's poses and sensor ids are these sensors'");
    unassociated_said = now;
  }
};

Engine::Engine(ServerOptions options, std::int64_t wall_minus_server_us)
    : impl_(std::make_unique<Impl>(std::move(options), wall_minus_server_us)) {}

Engine::~Engine() = default;

const EngineOutput& Engine::receive(const std::uint8_t* data, std::size_t size, std::int64_t now_us,
                                    const SourceAddress& source) {
  impl_->begin();
  impl_->receive(data, size, now_us, source);
  return impl_->out;
}

const EngineOutput& Engine::tick(std::int64_t now_us) {
  impl_->begin();
  impl_->tick(now_us);
  return impl_->out;
}

const EngineOutput& Engine::flush(std::int64_t now_us) {
  impl_->begin();
  impl_->ready.clear();
  if (impl_->at_instants)
    impl_->instants.flush(impl_->ready);
  else
    impl_->grouper.flush(impl_->ready);
  impl_->emit_ready(now_us);
  return impl_->out;
}

std::int64_t Engine::next_deadline() const {
  return impl_->at_instants ? impl_->instants.next_deadline() : impl_->grouper.next_deadline();
}

const ServerOptions& Engine::options() const { return impl_->opt; }

const std::vector<std::string>& Engine::warnings() const { return impl_->warnings; }

ServerStats Engine::stats() const {
  ServerStats st;
  for (const auto& [id, s] : impl_->sensors) {
    SensorStats& x = st.sensors.emplace_back(s.stats);
    x.buffered = impl_->instants.buffered(id);
    const std::size_t n = std::min(s.age_count, s.ages.size());
    if (n == 0 || s.stats.protocol_version < 2) continue;  // unknown: -1
    std::vector<std::uint32_t> ages(s.ages.begin(), s.ages.begin() + static_cast<std::ptrdiff_t>(n));
    auto at = [&](double q) {
      auto k = ages.begin() + static_cast<std::ptrdiff_t>(std::min(n - 1, static_cast<std::size_t>(q * static_cast<double>(n))));
      std::nth_element(ages.begin(), k, ages.end());
      return static_cast<double>(*k);
    };
    x.latency_p50_us = at(0.5);
    x.latency_p99_us = at(0.99);
  }
  st.malformed_unattributed = impl_->counters.malformed_unattributed;
  st.over_sensor_limit = impl_->counters.over_sensor_limit;
  st.unknown_sensor = impl_->counters.unknown_sensor;
  st.fused_frames = impl_->fused_frames;
  st.fused_bodies = impl_->fused_bodies;
  st.profile = impl_->opt.profile ? "given" : impl_->learner ? "learning" : "learned";
  st.profile_bones_steady = impl_->learner ? impl_->learner->steady_bones() : impl_->learned_bones;
  return st;
}

}  // namespace mvmocap
