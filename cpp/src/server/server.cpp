// The UDP transport around the engine: the sockets, the poll loop, the clock, the outputs, the
// recording and the latency; everything between a datagram in and a fused frame out is the
// engine's (engine.cpp).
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
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>

#include "mvmocap/error.hpp"
#include "mvmocap/recording.hpp"

namespace mvmocap {
namespace {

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


double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = static_cast<std::size_t>(q * (v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}


// The datagram's sender as the engine compares it with the rig's pins (IPv4-mapped IPv6 as IPv4).
SourceAddress source_of(const sockaddr_storage& a) {
  SourceAddress s;
  if (a.ss_family == AF_INET) {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
    s.family = 4;
    std::memcpy(s.bytes, &v4->sin_addr, 4);
    s.port = ntohs(v4->sin_port);
  } else if (a.ss_family == AF_INET6) {
    const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
    s.port = ntohs(v6->sin6_port);
    if (IN6_IS_ADDR_V4MAPPED(&v6->sin6_addr)) {
      s.family = 4;
      std::memcpy(s.bytes, &v6->sin6_addr.s6_addr[12], 4);
    } else {
      s.family = 6;
      std::memcpy(s.bytes, &v6->sin6_addr, 16);
    }
  }
  return s;
}

std::int64_t wall_now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

struct Server::Impl {
  std::int64_t wall_minus_steady;
  Engine engine;
  const ServerOptions& opt;
  int sock = -1, out_sock = -1;
  std::string bound;
  std::vector<Endpoint> outputs, raw_outputs;
  std::unique_ptr<RecordingWriter> recording;
  std::string recording_error;
  std::uint64_t recorded_bytes = 0;  // of a recording that stopped
  std::vector<double> latencies;  // ring of the last ones
  std::size_t latency_next = 0;
  double latency_max = 0.0;
  std::function<void(const Frame&)> on_fused;
  std::function<void(const std::string&)> sink = [](const std::string& line) {
    std::fputs(line.c_str(), stderr);
    std::fflush(stderr);
  };
  mutable std::recursive_mutex mutex;  // the engine and the counters, between run() and stats()

  explicit Impl(ServerOptions o)
      : wall_minus_steady(wall_now_us() - Server::now_us()), engine(std::move(o), wall_minus_steady),
        opt(engine.options()) {}

  ~Impl() {
    if (sock >= 0) ::close(sock);
    if (out_sock >= 0) ::close(out_sock);
  }

  void log(const std::string& message) const { sink("mvmocap-server: " + message + "\n"); }

  void open_sockets() {
    const Endpoint listen = resolve(opt.listen, "listen", true);
    for (const auto& o : opt.outputs) outputs.push_back(resolve(o, "output", false));
    for (const auto& o : opt.raw_outputs) raw_outputs.push_back(resolve(o, "raw-output", false));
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

  // Does what the engine asked: the datagram it took forwarded and recorded, then each fused frame
  // sent, recorded and handed to the callback.
  void apply(const EngineOutput& out, const std::uint8_t* data, std::size_t size, std::int64_t arrival) {
    for (const std::string& line : out.log) log(line);
    if (out.accepted) {
      record(data, size, arrival + wall_minus_steady);
      for (const auto& o : raw_outputs)
        ::sendto(out_sock, data, size, 0, reinterpret_cast<const sockaddr*>(&o.addr), o.len);
    }
    for (const EngineOutput::Fused& f : out.fused) {
      const std::int64_t sent = Server::now_us();
      for (const auto& o : outputs)
        ::sendto(out_sock, f.datagram.data(), f.datagram.size(), 0, reinterpret_cast<const sockaddr*>(&o.addr), o.len);
      record(f.datagram.data(), f.datagram.size(), sent + wall_minus_steady);
      const double latency = static_cast<double>(std::max<std::int64_t>(0, sent - f.last_arrival_us));
      if (latencies.size() < 4096) latencies.push_back(latency);
      else latencies[latency_next++ % latencies.size()] = latency;
      latency_max = std::max(latency_max, latency);
      if (on_fused) on_fused(f.frame);
    }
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

  ServerStats stats() const {
    std::lock_guard<std::recursive_mutex> lock(mutex);
    ServerStats st = engine.stats();
    st.recorded_bytes = recording ? recording->written_bytes() : recorded_bytes;
    st.recording_error = recording_error;
    st.latency_p50_us = percentile(latencies, 0.5);
    st.latency_p99_us = percentile(latencies, 0.99);
    st.latency_max_us = latency_max;
    return st;
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  impl_->open_sockets();
  if (!impl_->opt.record.empty()) impl_->recording = std::make_unique<RecordingWriter>(impl_->opt.record);
  for (const std::string& line : impl_->engine.warnings()) impl_->log(line);
}

Server::~Server() = default;

std::string Server::address() const { return impl_->bound; }

std::int64_t Server::now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void Server::on_fused(std::function<void(const Frame&)> callback) { impl_->on_fused = std::move(callback); }
void Server::on_log(std::function<void(const std::string&)> sink) { impl_->sink = std::move(sink); }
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
    {
      std::lock_guard<std::recursive_mutex> lock(s.mutex);
      wait = std::min(wait, s.engine.next_deadline() - now);
    }
    if (stats_every > 0) wait = std::min(wait, next_stats - now);
    pollfd pfd{s.sock, POLLIN, 0};
    const int timeout_ms = wait <= 0 || s.opt.spin ? 0 : static_cast<int>((wait + 999) / 1000);
    const int ready = ::poll(&pfd, 1, timeout_ms);
    if (ready < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
    std::lock_guard<std::recursive_mutex> lock(s.mutex);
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
        for (int i = 0; i < got; ++i) {
          const auto* data = static_cast<const std::uint8_t*>(iovs[i].iov_base);
          s.apply(s.engine.receive(data, msgs[i].msg_len, now, source_of(senders[i])), data, msgs[i].msg_len, now);
        }
        if (got < kBatch) break;
      }
    }
    now = now_us();
    s.apply(s.engine.tick(now), nullptr, 0, now);
    if (stats_every > 0 && now >= next_stats) {
      const ServerStats st = s.stats();
      s.sink(s.opt.stats_json ? "stats " + st.to_json() + "\n" : st.to_text());
      next_stats = now + stats_every;
    }
    s.flush_recording();
  }
  std::lock_guard<std::recursive_mutex> lock(s.mutex);
  const std::int64_t now = now_us();
  s.apply(s.engine.flush(now), nullptr, 0, now);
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
