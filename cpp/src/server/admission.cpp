#include "server/admission.hpp"

#include <arpa/inet.h>
#include <sys/socket.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace mvmocap {

// ---- source addresses --------------------------------------------------------------------------
SourceAddress SourceAddress::parse(const std::string& text) {
  const auto bad = [&]() {
    return std::invalid_argument("'" + text + "' is not an IP address (\"IP\", \"IP:PORT\", \"[IPv6]:PORT\")");
  };
  std::string host = text, port;
  if (!text.empty() && text[0] == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos) throw bad();
    host = text.substr(1, close - 1);
    if (close + 1 < text.size()) {
      if (text[close + 1] != ':') throw bad();
      port = text.substr(close + 2);
    }
  } else if (std::count(text.begin(), text.end(), ':') == 1) {
    host = text.substr(0, text.find(':'));
    port = text.substr(text.find(':') + 1);
  }
  SourceAddress a;
  std::uint8_t v6[16];
  if (inet_pton(AF_INET, host.c_str(), a.bytes) == 1) {
    a.family = 4;
  } else if (inet_pton(AF_INET6, host.c_str(), v6) == 1) {
    static const std::uint8_t mapped[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF};
    if (std::memcmp(v6, mapped, 12) == 0) {
      a.family = 4;
      std::memcpy(a.bytes, v6 + 12, 4);
    } else {
      a.family = 6;
      std::memcpy(a.bytes, v6, 16);
    }
  } else {
    throw bad();
  }
  if (!port.empty()) {
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (*end != '\0' || p < 1 || p > 65535) throw bad();
    a.port = static_cast<std::uint16_t>(p);
  }
  return a;
}

bool SourceAddress::matches(const SourceAddress& from) const {
  return family != 0 && family == from.family && std::memcmp(bytes, from.bytes, family == 4 ? 4 : 16) == 0 &&
         (port == 0 || port == from.port);
}

std::string SourceAddress::to_string() const {
  if (family == 0) return "an unknown address";
  char host[INET6_ADDRSTRLEN] = "?";
  inet_ntop(family == 4 ? AF_INET : AF_INET6, bytes, host, sizeof host);
  return family == 4 ? std::string(host) + ":" + std::to_string(port)
                     : "[" + std::string(host) + "]:" + std::to_string(port);
}

namespace detail {
namespace {

// With keys: a frame newer in sequence may be older in time by this much (a sender's clock step).
constexpr std::int64_t kReplaySlackUs = 1000000;

}  // namespace

Admission::Admission(const ServerOptions& options, const SensorModels& models)
    : options_(options), models_(models), strict_(!options.keys.empty()) {
  if (options_.rig)
    for (const auto& [id, text] : options_.rig->sources) {
      if (!options_.rig->pose(id))
        throw std::invalid_argument("rig: a source is given for sensor " + std::to_string(id) + ", which has no pose");
      try {
        sources_[id] = SourceAddress::parse(text);
      } catch (const std::invalid_argument&) {
        throw std::invalid_argument("rig: sensor " + std::to_string(id) + "'s source '" + text +
                                    "' is not an IP address (\"IP\" or \"IP:PORT\")");
      }
    }
}

bool Admission::allowed(int id) const {
  return (!options_.rig || options_.rig->pose(id)) && (!strict_ || options_.keys.count(id));
}

void Admission::malformed(const std::uint8_t* data, std::size_t size, SensorTable& sensors,
                          EngineCounters& counters) const {
  // Attribute it to a sensor when the header at least says which one.
  if (size >= protocol::kHeaderSizeV1 && std::memcmp(data, "MVMC", 4) == 0) {
    const int id = data[6] | (data[7] << 8);
    auto it = sensors.find(id);
    if (it != sensors.end()) {
      ++it->second.stats.malformed;
      return;
    }
  }
  ++counters.malformed_unattributed;
}

Admission::Admitted Admission::admit(const Frame& frame, const std::uint8_t* data, std::size_t size,
                                     const SourceAddress& from, SensorTable& sensors, EngineCounters& counters,
                                     std::vector<std::string>& log) const {
  const int id = frame.sensor_id;
  if (id == protocol::kFusedSensorId) {  // a fused frame (a loop in the set-up?): not a sensor
    ++counters.malformed_unattributed;
    return {};
  }
  if (!allowed(id)) {  // before any state is kept for it
    if (counters.unknown_sensor++ == 0)
      log.push_back("sensor " + std::to_string(id) + " is not " +
                    (options_.rig && !options_.rig->pose(id) ? "in the rig" : "in the key file") +
                    ": dropped (further datagrams of unknown sensors are only counted)");
    return {};
  }
  if (!sensors.count(id) && static_cast<int>(sensors.size()) >= options_.max_sensors) {
    if (counters.over_sensor_limit++ == 0)
      log.push_back("sensor " + std::to_string(id) + " ignored: already " + std::to_string(options_.max_sensors) +
                    " sensors (--max-sensors); further ones are only counted");
    return {};
  }
  auto [it, fresh] = sensors.try_emplace(id);
  SensorState& s = it->second;
  if (fresh) s.stats.sensor_id = id;
  const auto pin = sources_.find(id);
  if (pin != sources_.end() && !pin->second.matches(from)) {
    if (s.stats.wrong_source++ == 0)
      log.push_back("sensor " + std::to_string(id) + ": a datagram from " + from.to_string() +
                    ", the rig says it sends from " + options_.rig->sources.at(id) +
                    "; dropped (further ones are only counted)");
    return {};
  }
  if (strict_) {
    if (!frame.tagged) {
      if (s.stats.unauthenticated++ == 0)
        log.push_back("sensor " + std::to_string(id) + ": an unsigned datagram; dropped (further ones are only counted)");
      return {};
    }
    if (!verify_datagram(data, size, options_.keys.at(id))) {
      if (s.stats.forged++ == 0)
        log.push_back("sensor " + std::to_string(id) +
                      ": a datagram with a wrong tag (forged, or signed with another key); "
                      "dropped (further ones are only counted)");
      return {};
    }
  }
  if (fresh) log.push_back("sensor " + std::to_string(id) + " joined");
  const SensorModel& model = models_.of(id);
  if (frame.joints != model.joints) {
    const bool own = options_.rig && options_.rig->models.count(id);
    if (s.stats.rejected++ == 0)
      log.push_back("sensor " + std::to_string(id) + ": frames rejected (" + std::to_string(frame.joints) +
                    " joints, " + (own ? "its model '" : "the model '") + model.name + "'" + (own ? " in the rig" : "") +
                    " has " + std::to_string(model.joints) + ")");
    return {};
  }
  return {&s, fresh};
}

void Admission::new_stream(SensorState& s) const {
  if (!strict_) s.has_sequence = false;
}

bool Admission::in_sequence(SensorState& s, const Frame& frame, std::vector<std::string>& log) const {
  const std::uint32_t seq = frame.sequence;
  const std::int64_t ts = frame.timestamp_us;
  auto replay = [&]() {
    if (s.stats.replayed++ == 0)
      log.push_back("sensor " + std::to_string(frame.sensor_id) + ": a replayed datagram (sequence " +
                    std::to_string(seq) + "); dropped (further ones are only counted)");
    return false;
  };
  if (s.has_sequence) {
    const std::int32_t ahead = static_cast<std::int32_t>(seq - s.max_sequence);
    if (ahead > 0) {
      if (strict_ && ts < s.newest_timestamp - kReplaySlackUs) return replay();
      s.seen = ahead >= 64 ? 1 : (s.seen << ahead) | 1;
      s.max_sequence = seq;
    } else if (ahead > -64) {
      const std::uint64_t bit = std::uint64_t{1} << (-ahead);
      if (s.seen & bit) {
        if (strict_) return replay();
        ++s.stats.duplicate;
        return false;
      }
      s.seen |= bit;
      ++s.stats.out_of_order;
    } else if (!strict_ && ahead > -1000) {
      ++s.stats.out_of_order;  // too old to tell a duplicate; it will be late anyway
    } else {                   // the sender restarted its count (with keys: only if its clock went on)
      if (strict_ && ts <= s.newest_timestamp) return replay();
      s.max_sequence = seq;
      s.seen = 1;
      s.newest_timestamp = ts;
    }
  } else {
    s.has_sequence = true;
    s.max_sequence = seq;
    s.seen = 1;
    s.newest_timestamp = ts;
  }
  s.newest_timestamp = std::max(s.newest_timestamp, ts);
  return true;
}

}  // namespace detail
}  // namespace mvmocap
