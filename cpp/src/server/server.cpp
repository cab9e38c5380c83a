#include "mvmocap/server.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "mvmocap/error.hpp"
#include "mvmocap/recording.hpp"

namespace mvmocap {
namespace {

// A returning sensor whose clock moved this much against its old offset has been reset.
constexpr std::int64_t kClockResetUs = 100000;
// With keys: a frame newer in sequence may be older in time by this much (a sender's clock step).
constexpr std::int64_t kReplaySlackUs = 1000000;
// Open groups kept at most (a sensor flooding valid frames cannot grow the server without bound).
constexpr std::size_t kMaxOpenSlots = 1024;

// A source address as compared with the rig's: family, address bytes, port (0: any port).
struct Source {
  int family = 0;
  std::uint8_t addr[16] = {};
  std::uint16_t port = 0;
  bool matches(const Source& from) const {
    return family == from.family && std::memcmp(addr, from.addr, family == AF_INET ? 4 : 16) == 0 &&
           (port == 0 || port == from.port);
  }
};

// IPv4-mapped IPv6 addresses (a dual-stack socket) compare as IPv4.
Source source_of(const sockaddr* a) {
  Source s;
  if (a->sa_family == AF_INET) {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(a);
    s.family = AF_INET;
    std::memcpy(s.addr, &v4->sin_addr, 4);
    s.port = ntohs(v4->sin_port);
  } else if (a->sa_family == AF_INET6) {
    const auto* v6 = reinterpret_cast<const sockaddr_in6*>(a);
    s.port = ntohs(v6->sin6_port);
    if (IN6_IS_ADDR_V4MAPPED(&v6->sin6_addr)) {
      s.family = AF_INET;
      std::memcpy(s.addr, &v6->sin6_addr.s6_addr[12], 4);
    } else {
      s.family = AF_INET6;
      std::memcpy(s.addr, &v6->sin6_addr, 16);
    }
  }
  return s;
}

// "IP", "IP:PORT", "[IPv6]" or "[IPv6]:PORT" (numeric only: a rig names machines by address).
bool parse_source(const std::string& text, Source& out) {
  std::string host = text, port;
  if (!text.empty() && text[0] == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos) return false;
    host = text.substr(1, close - 1);
    if (close + 1 < text.size()) {
      if (text[close + 1] != ':') return false;
      port = text.substr(close + 2);
    }
  } else if (std::count(text.begin(), text.end(), ':') == 1) {
    host = text.substr(0, text.find(':'));
    port = text.substr(text.find(':') + 1);
  }
  sockaddr_storage a{};
  if (inet_pton(AF_INET, host.c_str(), &reinterpret_cast<sockaddr_in*>(&a)->sin_addr) == 1) a.ss_family = AF_INET;
  else if (inet_pton(AF_INET6, host.c_str(), &reinterpret_cast<sockaddr_in6*>(&a)->sin6_addr) == 1) a.ss_family = AF_INET6;
  else return false;
  out = source_of(reinterpret_cast<const sockaddr*>(&a));
  out.port = 0;
  if (!port.empty()) {
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (*end != '\0' || p < 1 || p > 65535) return false;
    out.port = static_cast<std::uint16_t>(p);
  }
  return true;
}

struct Endpoint {
  sockaddr_storage addr{};
  socklen_t len = 0;
  std::string text;
};

// "HOST:PORT", "[v6]:PORT" or "udp://..." -> a resolved address.
Endpoint resolve(const std::string& spec, const char* what, bool passive) {
  std::string s = spec;
  if (s.rfind("udp://", 0) == 0) s = s.substr(6);
  else if (s.find("://") != std::string::npos)
    throw std::invalid_argument(std::string(what) + " '" + spec + "': only udp:// is supported");
  std::string host, port;
  if (!s.empty() && s[0] == '[') {
    const auto close = s.find(']');
    if (close == std::string::npos || close + 1 >= s.size() || s[close + 1] != ':')
      throw std::invalid_argument(std::string(what) + " '" + spec + "': expected [IPv6]:PORT");
    host = s.substr(1, close - 1);
    port = s.substr(close + 2);
  } else {
    const auto colon = s.rfind(':');
    if (colon == std::string::npos) throw std::invalid_argument(std::string(what) + " '" + spec + "': expected HOST:PORT");
    host = s.substr(0, colon);
    port = s.substr(colon + 1);
  }
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (port.empty() || *end != '\0' || p < 0 || p > 65535 || (!passive && p == 0))
    throw std::invalid_argument(std::string(what) + " '" + spec + "': bad port '" + port + "'");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = passive ? AI_PASSIVE : 0;
  addrinfo* res = nullptr;
  const int rc = getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &res);
  if (rc != 0 || !res)
    throw std::invalid_argument(std::string(what) + " '" + spec + "': cannot resolve host '" + host + "': " + gai_strerror(rc));
  Endpoint e;
  std::memcpy(&e.addr, res->ai_addr, res->ai_addrlen);
  e.len = static_cast<socklen_t>(res->ai_addrlen);
  freeaddrinfo(res);
  e.text = spec;
  return e;
}

std::string address_text(const sockaddr_storage& a) {
  char host[INET6_ADDRSTRLEN] = "?";
  int port = 0;
  if (a.ss_family == AF_INET) {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
    inet_ntop(AF_INET, &v4->sin_addr, host, sizeof host);
    port = ntohs(v4->sin_port);
    return std::string(host) + ":" + std::to_string(port);
  }
  const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
  inet_ntop(AF_INET6, &v6->sin6_addr, host, sizeof host);
  port = ntohs(v6->sin6_port);
  return "[" + std::string(host) + "]:" + std::to_string(port);
}

// Sliding-window minimum of (arrival - capture): the clock offset plus the smallest delay.
class OffsetEstimator {
 public:
  void add(std::int64_t arrival, std::int64_t delta, std::int64_t window) {
    while (!q_.empty() && q_.back().second >= delta) q_.pop_back();
    q_.emplace_back(arrival, delta);
    while (q_.front().first < arrival - window) q_.pop_front();
  }
  std::int64_t offset() const { return q_.empty() ? 0 : q_.front().second; }
  void clear() { q_.clear(); }

 private:
  std::deque<std::pair<std::int64_t, std::int64_t>> q_;
};

struct SensorState {
  SensorStats stats;
  OffsetEstimator offset;
  std::int64_t last_arrival = 0;
  std::int64_t newest_timestamp = 0;  // of the stream's accepted frames (replay window)
  bool has_sequence = false;
  std::uint32_t max_sequence = 0;
  std::uint64_t seen = 0;  // bit i: max_sequence - i was received
};

struct Slot {
  std::int64_t ref = 0;       // capture time on the server clock
  std::int64_t deadline = 0;  // emitted by then at the latest
  std::int64_t last_arrival = 0;
  std::map<int, Frame> frames;  // sensor id -> frame
};

struct Track {
  std::uint64_t id = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::int64_t last_seen = 0;
  std::vector<std::pair<int, std::uint64_t>> members;  // (sensor, sensor's body id) last time
  std::unique_ptr<Fuser> fuser;
};

// Centre of a body for association: mean of its Tracked joints (else of the Inferred ones).
bool body_centre(const double* p, const std::uint8_t* s, int n, Eigen::Vector3d& c) {
  for (int want = 2; want >= 1; --want) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (int j = 0; j < n; ++j)
      if (s[j] == want) {
        sum += Eigen::Vector3d(p[3 * j], p[3 * j + 1], p[3 * j + 2]);
        ++count;
      }
    if (count > 0) {
      c = sum / count;
      return true;
    }
  }
  return false;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = static_cast<std::size_t>(q * (v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace

void ServerOptions::validate() const {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) throw std::invalid_argument(std::string(name) + " must be finite and > 0");
  };
  positive(sync_window_ms, "sync_window_ms");
  positive(max_wait_ms, "max_wait_ms");
  positive(sensor_timeout_s, "sensor_timeout");
  positive(association_distance_m, "association_distance");
  positive(offset_window_s, "offset_window");
  if (max_sensors < 1 || max_sensors > 65535) throw std::invalid_argument("max_sensors must be 1..65535");
  if (!(std::isfinite(stats_interval_s) && stats_interval_s >= 0.0))
    throw std::invalid_argument("stats_interval must be finite and >= 0");
  if (method_needs_profile(method) && !profile)
    throw std::invalid_argument(std::string("method '") + method_name(method) +
                                "' needs a body profile (--profile FILE); without one use state, average, best_view or motion");
}

std::string ServerStats::to_json() const {
  nlohmann::json doc;
  doc["fused_frames"] = fused_frames;
  doc["fused_bodies"] = fused_bodies;
  doc["malformed_unattributed"] = malformed_unattributed;
  doc["over_sensor_limit"] = over_sensor_limit;
  doc["unknown_sensor"] = unknown_sensor;
  doc["recording"] = {{"bytes", recorded_bytes}, {"error", recording_error}};
  doc["latency_us"] = {{"p50", latency_p50_us}, {"p99", latency_p99_us}, {"max", latency_max_us}};
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : sensors)
    list.push_back({{"id", s.sensor_id}, {"live", s.live}, {"received", s.received}, {"malformed", s.malformed},
                    {"duplicate", s.duplicate}, {"out_of_order", s.out_of_order}, {"late", s.late},
                    {"rejected", s.rejected}, {"unauthenticated", s.unauthenticated}, {"forged", s.forged},
                    {"replayed", s.replayed}, {"wrong_source", s.wrong_source}, {"dropouts", s.dropouts},
                    {"clock_offset_us", s.clock_offset_us}});
  doc["sensors"] = list;
  return doc.dump();
}

std::string ServerStats::to_text() const {
  char line[512];
  std::snprintf(line, sizeof line,
                "fused %llu frames (%llu bodies), latency p50 %.0f us p99 %.0f us, unattributed bad %llu, "
                "unknown sensor %llu, over the sensor limit %llu\n",
                static_cast<unsigned long long>(fused_frames), static_cast<unsigned long long>(fused_bodies),
                latency_p50_us, latency_p99_us, static_cast<unsigned long long>(malformed_unattributed),
                static_cast<unsigned long long>(unknown_sensor), static_cast<unsigned long long>(over_sensor_limit));
  std::string out = line;
  if (!recording_error.empty()) out += "  recording stopped: " + recording_error + "\n";
  for (const auto& s : sensors) {
    std::snprintf(line, sizeof line,
                  "  sensor %5d %-4s received %llu malformed %llu duplicate %llu out-of-order %llu late %llu "
                  "rejected %llu unauthenticated %llu forged %llu replayed %llu wrong-source %llu dropouts %llu "
                  "offset %+.3f s\n",
                  s.sensor_id, s.live ? "live" : "gone", static_cast<unsigned long long>(s.received),
                  static_cast<unsigned long long>(s.malformed), static_cast<unsigned long long>(s.duplicate),
                  static_cast<unsigned long long>(s.out_of_order), static_cast<unsigned long long>(s.late),
                  static_cast<unsigned long long>(s.rejected), static_cast<unsigned long long>(s.unauthenticated),
                  static_cast<unsigned long long>(s.forged), static_cast<unsigned long long>(s.replayed),
                  static_cast<unsigned long long>(s.wrong_source), static_cast<unsigned long long>(s.dropouts),
                  s.clock_offset_us * 1e-6);
    out += line;
  }
  return out;
}

struct Server::Impl {
  ServerOptions opt;
  SkeletonModel model;
  std::int64_t sync_half = 0, max_wait = 0, timeout = 0, offset_window = 0;
  int sock = -1, out_sock = -1;
  std::string bound;
  std::vector<Endpoint> outputs, raw_outputs;
  std::unique_ptr<RecordingWriter> recording;
  std::function<void(const Frame&)> callback;

  std::map<int, SensorState> sensors;
  std::vector<int> known;  // sensor ids in fusion order (sorted)
  std::deque<Slot> slots;  // open groups, by ref
  bool emitted_any = false;
  std::int64_t first_arrival = std::numeric_limits<std::int64_t>::max();  // of a sensor's frame
  std::int64_t last_emitted_ref = 0;
  std::vector<Track> tracks;
  std::uint64_t next_track_id = 1;
  std::uint32_t fused_sequence = 0;
  std::uint64_t malformed_unattributed = 0, over_sensor_limit = 0, unknown_sensor = 0, fused_frames = 0, fused_bodies = 0;
  std::map<int, Source> sources;  // from the rig
  bool strict = false;            // keys given: signed datagrams only, strict replay window
  std::string recording_error;
  std::uint64_t recorded_bytes = 0;  // of a recording that stopped
  std::vector<double> latencies;  // ring of the last ones
  std::size_t latency_next = 0;
  double latency_max = 0.0;
  std::int64_t wall_minus_steady = 0;
  Frame scratch;
  std::vector<std::uint8_t> encoded;

  explicit Impl(ServerOptions o) : opt(std::move(o)), model(load_model(opt.model)) {
    opt.validate();
    sync_half = static_cast<std::int64_t>(opt.sync_window_ms * 500.0);
    max_wait = static_cast<std::int64_t>(opt.max_wait_ms * 1000.0);
    timeout = static_cast<std::int64_t>(opt.sensor_timeout_s * 1e6);
    offset_window = static_cast<std::int64_t>(opt.offset_window_s * 1e6);
    if (opt.profile && opt.profile->model().name() != model.name())
      throw std::invalid_argument("profile: it is for skeleton model '" + opt.profile->model().name() +
                                  "', the server uses '" + model.name() + "'");
    // Checks the method's requirements now rather than at the first frame.
    Fuser probe(model, opt.profile, opt.method, with_positions(opt.fuser, {Eigen::Vector3d::Zero()}));
    (void)probe;
    const auto wall = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::system_clock::now().time_since_epoch()).count();
    wall_minus_steady = wall - Server::now_us();
    strict = !opt.keys.empty();
    if (opt.rig)
      for (const auto& [id, text] : opt.rig->sources) {
        if (!opt.rig->pose(id)) throw std::invalid_argument("rig: a source is given for sensor " + std::to_string(id) + ", which has no pose");
        if (!parse_source(text, sources[id]))
          throw std::invalid_argument("rig: sensor " + std::to_string(id) + "'s source '" + text +
                                      "' is not an IP address (\"IP\" or \"IP:PORT\")");
      }
    if (opt.rig && strict)
      for (const auto& [id, pose] : opt.rig->sensors)
        if (!opt.keys.count(id)) log("sensor " + std::to_string(id) + " is in the rig but has no key: it will be ignored");
  }

  // The allowlist: the rig's sensors and, with keys, only those that have one.
  bool allowed(int id) const { return (!opt.rig || opt.rig->pose(id)) && (!strict || opt.keys.count(id)); }
  bool has_allowlist() const { return opt.rig.has_value() || strict; }

  ~Impl() {
    if (sock >= 0) ::close(sock);
    if (out_sock >= 0) ::close(out_sock);
  }

  static SkeletonModel load_model(const std::string& name) {
    if (name == "kinect_v2") return kinect_v2();
    if (name == "azure_kinect") return azure_kinect();
    return SkeletonModel::load(name);
  }

  FuserOptions with_positions(FuserOptions f, std::vector<Eigen::Vector3d> positions) const {
    f.sensor_positions = std::move(positions);
    return f;
  }

  void open_sockets() {
    const Endpoint listen = resolve(opt.listen, "listen", true);
    sock = ::socket(listen.addr.ss_family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (sock < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
    // A large receive buffer rides out bursts and moments the server is not scheduled. Past
    // net.core.rmem_max only with CAP_NET_ADMIN (SO_RCVBUFFORCE); otherwise as much as allowed.
    int size = 32 << 20;
    if (::setsockopt(sock, SOL_SOCKET, SO_RCVBUFFORCE, &size, sizeof size) != 0) {
      size = 8 << 20;
      ::setsockopt(sock, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    }
    if (::bind(sock, reinterpret_cast<const sockaddr*>(&listen.addr), listen.len) != 0)
      throw std::runtime_error("cannot listen on " + opt.listen + ": " + std::strerror(errno));
    sockaddr_storage actual{};
    socklen_t len = sizeof actual;
    ::getsockname(sock, reinterpret_cast<sockaddr*>(&actual), &len);
    bound = address_text(actual);
    for (const auto& o : opt.outputs) outputs.push_back(resolve(o, "output", false));
    for (const auto& o : opt.raw_outputs) raw_outputs.push_back(resolve(o, "raw-output", false));
    if (!outputs.empty() || !raw_outputs.empty()) {
      out_sock = ::socket(AF_INET6, SOCK_DGRAM | SOCK_CLOEXEC, 0);
      if (out_sock >= 0) {
        int off = 0;  // dual stack: IPv4 outputs as v4-mapped addresses
        ::setsockopt(out_sock, IPPROTO_IPV6, IPV6_V6ONLY, &off, sizeof off);
      }
      for (auto* list : {&outputs, &raw_outputs})
        for (auto& e : *list)
          if (e.addr.ss_family == AF_INET && out_sock >= 0) {
            const auto v4 = *reinterpret_cast<const sockaddr_in*>(&e.addr);
            sockaddr_in6 v6{};
            v6.sin6_family = AF_INET6;
            v6.sin6_port = v4.sin_port;
            v6.sin6_addr.s6_addr[10] = v6.sin6_addr.s6_addr[11] = 0xFF;
            std::memcpy(&v6.sin6_addr.s6_addr[12], &v4.sin_addr, 4);
            std::memcpy(&e.addr, &v6, sizeof v6);
            e.len = sizeof v6;
          }
      if (out_sock < 0) throw std::runtime_error(std::string("output socket: ") + std::strerror(errno));
    }
  }

  void log(const std::string& message) const { std::fprintf(stderr, "mvmocap-server: %s\n", message.c_str()); }

  // ---- receiving ----------------------------------------------------------------------------
  void handle(const std::uint8_t* data, std::size_t size, std::int64_t now, const sockaddr* from) {
    std::string reason;
    if (!decode_frame(data, size, scratch, reason)) {
      // Attribute it to a sensor when the header at least says which one.
      if (size >= protocol::kHeaderSize && std::memcmp(data, "MVMC", 4) == 0) {
        const int id = data[6] | (data[7] << 8);
        auto it = sensors.find(id);
        if (it != sensors.end()) {
          ++it->second.stats.malformed;
          return;
        }
      }
      ++malformed_unattributed;
      return;
    }
    const int id = scratch.sensor_id;
    if (id == protocol::kFusedSensorId) {  // a fused frame (a loop in the set-up?): not a sensor
      ++malformed_unattributed;
      return;
    }
    if (!allowed(id)) {  // before any state is kept for it
      if (unknown_sensor++ == 0)
        log("sensor " + std::to_string(id) + " is not " + (opt.rig && !opt.rig->pose(id) ? "in the rig" : "in the key file") +
            ": dropped (further datagrams of unknown sensors are only counted)");
      return;
    }
    if (!sensors.count(id) && static_cast<int>(sensors.size()) >= opt.max_sensors) {
      if (over_sensor_limit++ == 0)
        log("sensor " + std::to_string(id) + " ignored: already " + std::to_string(opt.max_sensors) +
            " sensors (--max-sensors); further ones are only counted");
      return;
    }
    auto [it, fresh] = sensors.try_emplace(id);
    SensorState& s = it->second;
    if (fresh) s.stats.sensor_id = id;
    const auto bound = sources.find(id);
    if (bound != sources.end() && !(from && bound->second.matches(source_of(from)))) {
      if (s.stats.wrong_source++ == 0)
        log("sensor " + std::to_string(id) + ": a datagram from " + (from ? address_text(*reinterpret_cast<const sockaddr_storage*>(from)) : "an unknown address") +
            ", the rig says it sends from " + opt.rig->sources.at(id) + "; dropped (further ones are only counted)");
      return;
    }
    if (strict) {
      if (!scratch.tagged) {
        if (s.stats.unauthenticated++ == 0)
          log("sensor " + std::to_string(id) + ": an unsigned datagram; dropped (further ones are only counted)");
        return;
      }
      if (!verify_datagram(data, size, opt.keys.at(id))) {
        if (s.stats.forged++ == 0)
          log("sensor " + std::to_string(id) + ": a datagram with a wrong tag (forged, or signed with another key); "
              "dropped (further ones are only counted)");
        return;
      }
    }
    if (fresh) log("sensor " + std::to_string(id) + " joined");
    if (scratch.joints != model.num_joints()) {
      if (s.stats.rejected++ == 0)
        log("sensor " + std::to_string(id) + ": frames rejected (" + std::to_string(scratch.joints) +
            " joints, the model '" + model.name() + "' has " + std::to_string(model.num_joints()) + ")");
      return;
    }
    if (!s.stats.live) {  // first frame, or back after a timeout: a new stream
      if (!fresh) log("sensor " + std::to_string(id) + " is back");
      s.stats.live = true;
      if (!strict) s.has_sequence = false;  // with keys the replay window outlives a dropout
      // Its clock offset is kept (one new sample is a noisy estimate) unless its clock was reset.
      if (std::llabs(now - scratch.timestamp_us - s.offset.offset()) > kClockResetUs) s.offset.clear();
      if (std::find(known.begin(), known.end(), id) == known.end()) {
        known.insert(std::upper_bound(known.begin(), known.end(), id), id);
        for (Track& t : tracks) t.fuser = make_fuser();  // the sensor count changed; ids stay
      }
    }
    // Sequence: duplicates are dropped, reordering is counted. With keys, a signed datagram
    // seen before, or older than the stream in both sequence and time, is a replay.
    const std::uint32_t seq = scratch.sequence;
    const std::int64_t ts = scratch.timestamp_us;
    auto replay = [&]() {
      if (s.stats.replayed++ == 0)
        log("sensor " + std::to_string(id) + ": a replayed datagram (sequence " + std::to_string(seq) +
            "); dropped (further ones are only counted)");
    };
    if (s.has_sequence) {
      const std::int32_t ahead = static_cast<std::int32_t>(seq - s.max_sequence);
      if (ahead > 0) {
        if (strict && ts < s.newest_timestamp - kReplaySlackUs) return replay();
        s.seen = ahead >= 64 ? 1 : (s.seen << ahead) | 1;
        s.max_sequence = seq;
      } else if (ahead > -64) {
        const std::uint64_t bit = std::uint64_t{1} << (-ahead);
        if (s.seen & bit) {
          if (strict) return replay();
          ++s.stats.duplicate;
          return;
        }
        s.seen |= bit;
        ++s.stats.out_of_order;
      } else if (!strict && ahead > -1000) {
        ++s.stats.out_of_order;  // too old to tell a duplicate; it will be late anyway
      } else {                   // the sender restarted its count (with keys: only if its clock went on)
        if (strict && ts <= s.newest_timestamp) return replay();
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
    ++s.stats.received;
    s.last_arrival = now;
    first_arrival = std::min(first_arrival, now);
    s.offset.add(now, now - scratch.timestamp_us, offset_window);
    s.stats.clock_offset_us = s.offset.offset();
    record(data, size, now + wall_minus_steady);
    for (const auto& o : raw_outputs)
      ::sendto(out_sock, data, size, 0, reinterpret_cast<const sockaddr*>(&o.addr), o.len);
    const std::int64_t capture = scratch.timestamp_us + s.stats.clock_offset_us;
    if (emitted_any && capture <= last_emitted_ref + sync_half) {
      if (s.stats.late++ < 3)
        log("sensor " + std::to_string(id) + ": frame " + std::to_string(seq) + " is late (captured " +
            std::to_string((last_emitted_ref - capture) / 1000.0) + " ms before the last fused frame); dropped" +
            (s.stats.late == 3 ? " (further late frames are only counted)" : ""));
      return;
    }
    place(id, capture, now);
  }

  // Recording errors (a full disk) stop the recording, never the server.
  void record(const std::uint8_t* data, std::size_t size, std::int64_t received) {
    if (!recording) return;
    try {
      recording->append(data, size, received);
    } catch (const IoError& e) {
      stop_recording(e.what());
    }
  }
  void flush_recording() {
    if (!recording) return;
    try {
      recording->flush();
    } catch (const IoError& e) {
      stop_recording(e.what());
    }
  }
  void stop_recording(const std::string& why) {
    recording_error = why;
    recorded_bytes = recording->written_bytes();
    log("recording stopped: " + why + "; fusing and sending go on");
    try {
      recording->close();
    } catch (const IoError&) {
    }
    recording.reset();
  }

  void place(int id, std::int64_t capture, std::int64_t now) {
    // The open group closest in capture time that this sensor has not filled yet.
    auto it = slots.end();
    std::int64_t best = sync_half + 1;
    for (auto sl = slots.begin(); sl != slots.end(); ++sl) {
      const std::int64_t d = std::llabs(sl->ref - capture);
      if (d < best && !sl->frames.count(id)) best = d, it = sl;
    }
    if (it == slots.end()) {
      if (slots.size() >= kMaxOpenSlots) {  // a flood of frames: the oldest group goes out as it is
        emit_through(0, now);
        if (emitted_any && capture <= last_emitted_ref + sync_half) {
          ++sensors[id].stats.late;
          return;
        }
      }
      Slot sl;
      sl.ref = capture;
      sl.deadline = now + max_wait;
      it = slots.insert(std::upper_bound(slots.begin(), slots.end(), capture,
                                         [](std::int64_t c, const Slot& x) { return c < x.ref; }),
                        std::move(sl));
    }
    it->frames[id] = scratch;
    it->last_arrival = now;
    if (complete(*it, now)) emit_through(it - slots.begin(), now);
  }

  // Every live sensor has contributed. In the first max_wait after start-up no group is complete
  // early: the sensors are still joining (their first frames would otherwise be late).
  bool complete(const Slot& sl, std::int64_t now) const {
    if (now - first_arrival < max_wait) return false;
    for (const auto& [id, s] : sensors)
      if (s.stats.live && !sl.frames.count(id)) return false;
    return true;
  }

  void emit_through(std::ptrdiff_t index, std::int64_t now) {
    for (std::ptrdiff_t i = 0; i <= index; ++i) {
      Slot sl = std::move(slots.front());
      slots.pop_front();
      emit(sl, now);
    }
  }

  // ---- timers -------------------------------------------------------------------------------
  void timers(std::int64_t now) {
    for (auto& [id, s] : sensors)
      if (s.stats.live && now - s.last_arrival > timeout) {
        s.stats.live = false;
        ++s.stats.dropouts;
        log("sensor " + std::to_string(id) + " went silent; fusing without it");
      }
    std::ptrdiff_t last = -1;
    for (std::size_t i = 0; i < slots.size(); ++i)
      if (slots[i].deadline <= now || complete(slots[i], now)) last = static_cast<std::ptrdiff_t>(i);
    if (last >= 0) emit_through(last, now);
    tracks.erase(std::remove_if(tracks.begin(), tracks.end(), [&](const Track& t) { return now - t.last_seen > timeout; }),
                 tracks.end());
  }

  std::int64_t next_deadline() const { return slots.empty() ? std::numeric_limits<std::int64_t>::max() : slots.front().deadline; }

  // ---- fusion -------------------------------------------------------------------------------
  struct Body {
    int sensor = 0;  // index into known
    int sensor_id = 0;
    std::uint64_t body_id = 0;
    const double* p = nullptr;
    const std::uint8_t* s = nullptr;
    const double* c = nullptr;
    Eigen::Vector3d centre;
  };

  void emit(Slot& sl, std::int64_t now) {
    emitted_any = true;
    last_emitted_ref = std::max(last_emitted_ref, sl.ref);
    const int n = model.num_joints(), k = static_cast<int>(known.size());
    // Into the world frame.
    std::vector<Body> bodies;
    for (auto& [id, f] : sl.frames) {
      const Transform* pose = opt.rig ? opt.rig->pose(id) : nullptr;
      const int index = static_cast<int>(std::lower_bound(known.begin(), known.end(), id) - known.begin());
      for (int b = 0; b < f.bodies(); ++b) {
        double* p = f.positions.data() + static_cast<std::size_t>(b) * n * 3;
        const std::uint8_t* st = f.states.data() + static_cast<std::size_t>(b) * n;
        if (pose)
          for (int j = 0; j < n; ++j)
            if (st[j]) {
              const Eigen::Vector3d w = pose->apply(Eigen::Vector3d(p[3 * j], p[3 * j + 1], p[3 * j + 2]));
              p[3 * j] = w.x(), p[3 * j + 1] = w.y(), p[3 * j + 2] = w.z();
            }
        Body body{index, id, f.body_ids[b], p, st, f.confidence.empty() ? nullptr : f.confidence.data() + b * n, {}};
        if (body_centre(p, st, n, body.centre)) bodies.push_back(body);
      }
    }
    // Associate: join the closest pairs from different sensors first, one body per sensor per person.
    std::vector<int> cluster(bodies.size());
    for (std::size_t i = 0; i < bodies.size(); ++i) cluster[i] = static_cast<int>(i);
    std::vector<std::tuple<double, int, int>> pairs;
    for (std::size_t i = 0; i < bodies.size(); ++i)
      for (std::size_t j = i + 1; j < bodies.size(); ++j)
        if (bodies[i].sensor != bodies[j].sensor) {
          const double d = (bodies[i].centre - bodies[j].centre).norm();
          if (d <= opt.association_distance_m) pairs.emplace_back(d, static_cast<int>(i), static_cast<int>(j));
        }
    std::sort(pairs.begin(), pairs.end());
    auto root = [&](int i) {
      while (cluster[i] != i) i = cluster[i] = cluster[cluster[i]];
      return i;
    };
    for (const auto& [d, i, j] : pairs) {
      const int a = root(i), b = root(j);
      if (a == b) continue;
      bool clash = false;  // would the merged group hold two bodies of one sensor?
      for (std::size_t x = 0; x < bodies.size() && !clash; ++x)
        if (root(static_cast<int>(x)) == a)
          for (std::size_t y = 0; y < bodies.size() && !clash; ++y)
            clash = root(static_cast<int>(y)) == b && bodies[x].sensor == bodies[y].sensor;
      if (!clash) cluster[b] = a;
    }
    std::map<int, std::vector<int>> groups;
    for (std::size_t i = 0; i < bodies.size(); ++i) groups[root(static_cast<int>(i))].push_back(static_cast<int>(i));

    // Fuse each person with its track's fuser; a track keeps its id from frame to frame.
    Frame out;
    out.sensor_id = protocol::kFusedSensorId;
    out.sequence = fused_sequence++;
    out.timestamp_us = sl.ref + wall_minus_steady;
    out.joints = n;
    std::vector<bool> taken(tracks.size(), false);
    std::vector<double> positions(static_cast<std::size_t>(k) * n * 3), confidence(static_cast<std::size_t>(k) * n);
    std::vector<std::uint8_t> states(static_cast<std::size_t>(k) * n);
    std::vector<double> fused_p(static_cast<std::size_t>(n) * 3), fused_c(n);
    std::vector<std::uint8_t> fused_s(n);
    for (auto& [r, members] : groups) {
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();
      for (int i : members) centre += bodies[i].centre;
      centre /= static_cast<double>(members.size());
      const int t = match_track(members, bodies, centre, taken);
      Track& track = tracks[t];
      std::fill(positions.begin(), positions.end(), 0.0);
      std::fill(states.begin(), states.end(), 0);
      std::fill(confidence.begin(), confidence.end(), 1.0);
      bool any_confidence = false;
      track.members.clear();
      for (int i : members) {
        const Body& b = bodies[i];
        std::copy(b.p, b.p + 3 * n, positions.begin() + static_cast<std::size_t>(b.sensor) * n * 3);
        std::copy(b.s, b.s + n, states.begin() + static_cast<std::size_t>(b.sensor) * n);
        if (b.c) {
          any_confidence = true;
          std::copy(b.c, b.c + n, confidence.begin() + static_cast<std::size_t>(b.sensor) * n);
        }
        track.members.emplace_back(b.sensor_id, b.body_id);
      }
      for (std::size_t i = 0; i < states.size(); ++i)
        if (!states[i]) positions[3 * i] = positions[3 * i + 1] = positions[3 * i + 2] = 0.0;
      track.fuser->fuse({positions.data(), states.data(), any_confidence ? confidence.data() : nullptr, k},
                        {fused_p.data(), fused_s.data(), nullptr, fused_c.data()});
      track.centre = centre;
      track.last_seen = now;
      out.body_ids.push_back(track.id);
      out.positions.insert(out.positions.end(), fused_p.begin(), fused_p.end());
      out.states.insert(out.states.end(), fused_s.begin(), fused_s.end());
      out.confidence.insert(out.confidence.end(), fused_c.begin(), fused_c.end());
      if (out.bodies() == protocol::kMaxBodies ||
          protocol::datagram_size(out.bodies() + 1, n, true) > protocol::kMaxDatagram)
        break;  // the fused datagram is full (16 bodies of 25 joints fit)
    }
    encoded.clear();
    encode_frame(out, encoded);
    const std::int64_t sent = Server::now_us();
    for (const auto& o : outputs)
      ::sendto(out_sock, encoded.data(), encoded.size(), 0, reinterpret_cast<const sockaddr*>(&o.addr), o.len);
    record(encoded.data(), encoded.size(), sent + wall_minus_steady);
    ++fused_frames;
    fused_bodies += out.bodies();
    const double latency = static_cast<double>(std::max<std::int64_t>(0, sent - sl.last_arrival));
    if (latencies.size() < 4096) latencies.push_back(latency);
    else latencies[latency_next++ % latencies.size()] = latency;
    latency_max = std::max(latency_max, latency);
    if (callback) callback(out);
  }

  // One fuser per person (Motion remembers the person's previous frame), over the known sensors.
  std::unique_ptr<Fuser> make_fuser() const {
    std::vector<Eigen::Vector3d> where;
    for (int id : known) {
      const Transform* pose = opt.rig ? opt.rig->pose(id) : nullptr;
      where.push_back(pose ? pose->translation() : Eigen::Vector3d::Zero());
    }
    return std::make_unique<Fuser>(model, opt.profile, opt.method, with_positions(opt.fuser, where));
  }

  int match_track(const std::vector<int>& members, const std::vector<Body>& bodies, const Eigen::Vector3d& centre,
                  std::vector<bool>& taken) {
    // First by the sensors' own body ids, then by distance, else a new person.
    int best = -1, best_votes = 0;
    for (std::size_t t = 0; t < tracks.size(); ++t) {
      if (taken[t]) continue;
      int votes = 0;
      for (int i : members)
        for (const auto& m : tracks[t].members) votes += m.first == bodies[i].sensor_id && m.second == bodies[i].body_id;
      if (votes > best_votes) best = static_cast<int>(t), best_votes = votes;
    }
    if (best < 0) {
      double best_d = opt.association_distance_m;
      for (std::size_t t = 0; t < tracks.size(); ++t) {
        const double d = (tracks[t].centre - centre).norm();
        if (!taken[t] && d <= best_d) best = static_cast<int>(t), best_d = d;
      }
    }
    if (best < 0) {
      Track t;
      t.id = next_track_id++;
      t.fuser = make_fuser();
      tracks.push_back(std::move(t));
      taken.push_back(false);
      best = static_cast<int>(tracks.size()) - 1;
    }
    taken[best] = true;
    return best;
  }

  ServerStats stats() const {
    ServerStats st;
    for (const auto& [id, s] : sensors) st.sensors.push_back(s.stats);
    st.malformed_unattributed = malformed_unattributed;
    st.over_sensor_limit = over_sensor_limit;
    st.unknown_sensor = unknown_sensor;
    st.recorded_bytes = recording ? recording->written_bytes() : recorded_bytes;
    st.recording_error = recording_error;
    st.fused_frames = fused_frames;
    st.fused_bodies = fused_bodies;
    st.latency_p50_us = percentile(latencies, 0.5);
    st.latency_p99_us = percentile(latencies, 0.99);
    st.latency_max_us = latency_max;
    return st;
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  impl_->open_sockets();
  if (!impl_->opt.record.empty()) impl_->recording = std::make_unique<RecordingWriter>(impl_->opt.record);
}

Server::~Server() = default;

std::string Server::address() const { return impl_->bound; }

std::int64_t Server::now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void Server::handle_datagram(const std::uint8_t* data, std::size_t size, std::int64_t now, const std::string& source) {
  Source parsed;
  sockaddr_storage a{};
  if (!source.empty() && parse_source(source, parsed)) {
    if (parsed.family == AF_INET) {
      auto* v4 = reinterpret_cast<sockaddr_in*>(&a);
      v4->sin_family = AF_INET;
      std::memcpy(&v4->sin_addr, parsed.addr, 4);
      v4->sin_port = htons(parsed.port);
    } else {
      auto* v6 = reinterpret_cast<sockaddr_in6*>(&a);
      v6->sin6_family = AF_INET6;
      std::memcpy(&v6->sin6_addr, parsed.addr, 16);
      v6->sin6_port = htons(parsed.port);
    }
  }
  impl_->handle(data, size, now, a.ss_family ? reinterpret_cast<const sockaddr*>(&a) : nullptr);
}
void Server::handle_timers(std::int64_t now) { impl_->timers(now); }
void Server::flush(std::int64_t now) {
  if (!impl_->slots.empty()) impl_->emit_through(static_cast<std::ptrdiff_t>(impl_->slots.size()) - 1, now);
}
void Server::on_fused(std::function<void(const Frame&)> callback) { impl_->callback = std::move(callback); }
ServerStats Server::stats() const { return impl_->stats(); }

void Server::run(const std::atomic<bool>& stop) {
  Impl& s = *impl_;
  constexpr int kBatch = 64;
  std::vector<std::uint8_t> buffers(static_cast<std::size_t>(kBatch) * (protocol::kMaxDatagram + 1));
  mmsghdr msgs[kBatch];
  iovec iovs[kBatch];
  sockaddr_storage senders[kBatch];
  const std::int64_t stats_every = static_cast<std::int64_t>(s.opt.stats_interval_s * 1e6);
  std::int64_t next_stats = now_us() + stats_every;
  while (!stop.load()) {
    std::int64_t now = now_us();
    std::int64_t wait = 100000;
    wait = std::min(wait, s.next_deadline() - now);
    if (stats_every > 0) wait = std::min(wait, next_stats - now);
    pollfd pfd{s.sock, POLLIN, 0};
    const int timeout_ms = wait <= 0 || s.opt.spin ? 0 : static_cast<int>((wait + 999) / 1000);
    const int ready = ::poll(&pfd, 1, timeout_ms);
    if (ready < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
    if (ready > 0) {
      for (int round = 0; round < 16; ++round) {  // drain, but let timers run under a flood
        for (int i = 0; i < kBatch; ++i) {
          iovs[i] = {buffers.data() + static_cast<std::size_t>(i) * (protocol::kMaxDatagram + 1), protocol::kMaxDatagram + 1};
          msgs[i] = {};
          msgs[i].msg_hdr.msg_iov = &iovs[i];
          msgs[i].msg_hdr.msg_iovlen = 1;
          msgs[i].msg_hdr.msg_name = &senders[i];
          msgs[i].msg_hdr.msg_namelen = sizeof senders[i];
        }
        const int got = ::recvmmsg(s.sock, msgs, kBatch, MSG_DONTWAIT, nullptr);
        if (got <= 0) break;
        now = now_us();
        for (int i = 0; i < got; ++i)
          s.handle(static_cast<const std::uint8_t*>(iovs[i].iov_base), msgs[i].msg_len, now,
                   reinterpret_cast<const sockaddr*>(&senders[i]));
        if (got < kBatch) break;
      }
    }
    now = now_us();
    s.timers(now);
    if (stats_every > 0 && now >= next_stats) {
      const ServerStats st = s.stats();
      if (s.opt.stats_json) std::fprintf(stderr, "stats %s\n", st.to_json().c_str());
      else std::fprintf(stderr, "%s", st.to_text().c_str());
      std::fflush(stderr);
      next_stats = now + stats_every;
    }
    s.flush_recording();
  }
  flush(now_us());
  s.flush_recording();
  if (s.recording) {
    try {
      s.recording->close();
    } catch (const IoError& e) {
      s.stop_recording(e.what());
    }
  }
}

}  // namespace mvmocap
