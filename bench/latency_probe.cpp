// Native sender/receiver for bench/server.py: K sensors' datagrams per frame at a fixed rate to a
// server, each frame's fused datagram awaited (busy-polling, so that this process's own wake-up
// is not measured). Prints one JSON line with the latencies in microseconds.
// Usage: mvmocap-latency-probe SERVER_PORT LISTEN_PORT SENSORS BODIES FPS FRAMES
//
// The floor of this machine: `mvmocap-latency-probe reflect LISTEN_PORT REPLY_PORT SENSORS SPIN`
// stands in for the server: it answers every SENSORS-th datagram at once by sending it back (a
// frame of the same bodies and timestamp as the fused one), with no fusion at all, sleeping in poll() (SPIN 0) or busy-polling (SPIN 1) as the
// server does. It ends after 3 s without a datagram.
#include <mvmocap/protocol.hpp>
#include <mvmocap/skeleton.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

namespace {

sockaddr_in loopback(int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  return a;
}

// A UDP socket bound to 127.0.0.1:port, or -1 (said on stderr).
int bound_socket(int port) {
  const int sock = ::socket(AF_INET, SOCK_DGRAM, 0);
  const sockaddr_in here = loopback(port);
  if (::bind(sock, reinterpret_cast<const sockaddr*>(&here), sizeof here) != 0) {
    std::perror("bind");
    return -1;
  }
  return sock;
}

// The frame index a fused datagram answers, from its timestamp (frame f is captured at
// wall0 + f / fps), or -1 for a datagram that is not a frame.
long long frame_of(const std::uint8_t* data, std::size_t size, long long wall0, double fps) {
  mvmocap::Frame fused;
  std::string reason;
  if (!mvmocap::decode_frame(data, size, fused, reason)) return -1;
  return std::llround(static_cast<double>(fused.timestamp_us - wall0) * fps / 1e6);
}

int reflect(int listen_port, int reply_port, int sensors, bool spin) {
  const int sock = bound_socket(listen_port);
  if (sock < 0) return 1;
  sockaddr_in reply = loopback(reply_port);
  std::printf("ready\n");
  std::fflush(stdout);
  std::vector<std::uint8_t> buffer(65536);
  long long count = 0;
  auto last = std::chrono::steady_clock::now();
  for (;;) {
    if (!spin) {
      pollfd p{sock, POLLIN, 0};
      if (::poll(&p, 1, 3000) <= 0) break;
    }
    const ssize_t got = ::recv(sock, buffer.data(), buffer.size(), MSG_DONTWAIT);
    const auto now = std::chrono::steady_clock::now();
    if (got <= 0) {
      if (now - last > std::chrono::seconds(3)) break;
      continue;
    }
    last = now;
    if (++count % sensors == 0)
      ::sendto(sock, buffer.data(), static_cast<std::size_t>(got), 0, reinterpret_cast<sockaddr*>(&reply),
               sizeof reply);
  }
  std::printf("{\"datagrams\": %lld}\n", count);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 6 && std::string(argv[1]) == "reflect")
    return reflect(std::atoi(argv[2]), std::atoi(argv[3]), std::atoi(argv[4]), std::atoi(argv[5]) != 0);
  if (argc != 7) {
    std::fprintf(stderr, "usage: %s SERVER_PORT LISTEN_PORT SENSORS BODIES FPS FRAMES\n", argv[0]);
    return 2;
  }
  const int server_port = std::atoi(argv[1]), listen_port = std::atoi(argv[2]), sensors = std::atoi(argv[3]),
            bodies = std::atoi(argv[4]), frames = std::atoi(argv[6]);
  const double fps = std::atof(argv[5]);
  const int send_sock = ::socket(AF_INET, SOCK_DGRAM, 0), recv_sock = bound_socket(listen_port);
  if (recv_sock < 0) return 1;
  sockaddr_in server = loopback(server_port);
  using clock = std::chrono::steady_clock;
  const auto wall0 = std::chrono::duration_cast<std::chrono::microseconds>(
                         std::chrono::system_clock::now().time_since_epoch()).count();
  const auto start = clock::now();
  std::vector<double> latencies;
  int missing = 0, stale = 0;
  std::vector<std::uint8_t> buffer(65536);
  for (int f = 0; f < frames; ++f) {
    const auto due = start + std::chrono::microseconds(static_cast<long long>(f * 1e6 / fps));
    std::this_thread::sleep_until(due);
    for (int s = 0; s < sensors; ++s) {
      mvmocap::Frame fr;
      fr.sensor_id = static_cast<std::uint16_t>(s);
      fr.sequence = static_cast<std::uint32_t>(f);
      fr.timestamp_us = wall0 + static_cast<long long>(f * 1e6 / fps);
      fr.joints = 25;
      for (int b = 0; b < bodies; ++b) {
        fr.body_ids.push_back(b);
        for (int j = 0; j < 25; ++j)
          fr.positions.insert(fr.positions.end(), {1.5 * b + 0.01 * s, 0.5 + 0.05 * j + 0.02 * std::sin(f * 0.1), 2.5});
      }
      fr.states.assign(25 * bodies, 2);
      const auto d = mvmocap::encode_frame(fr);
      ::sendto(send_sock, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&server), sizeof server);
    }
    const auto sent = clock::now();
    for (;;) {
      const ssize_t got = ::recv(recv_sock, buffer.data(), buffer.size(), MSG_DONTWAIT);
      const auto now = clock::now();
      // Only this frame's fused datagram counts: one of an earlier frame (fused late, or a second
      // output for it) would time the wrong frame. Its timestamp names the frame it fused.
      if (got > 0 && frame_of(buffer.data(), static_cast<std::size_t>(got), wall0, fps) == f) {
        latencies.push_back(std::chrono::duration<double, std::micro>(now - sent).count());
        break;
      }
      if (got > 0) ++stale;
      if (now - sent > std::chrono::milliseconds(500)) {
        ++missing;
        break;
      }
    }
  }
  std::string list;
  for (double l : latencies) list += (list.empty() ? "" : ",") + std::to_string(l);
  std::printf("{\"missing\": %d, \"stale\": %d, \"latencies_us\": [%s]}\n", missing, stale, list.c_str());
  return 0;
}
