"""The native server under load, over real UDP on 127.0.0.1.

1. Latency at the nominal load: 8 sensors x 30 Hz x 2 bodies. For each frame the 8 datagrams are
   sent back to back by a native probe (bench/latency_probe.cpp, built on first use); latency = the
   last one sent -> the fused datagram received, by the probe's clock. With the server sleeping in
   poll() (the default) and with --spin, each beside the machine's floor: the same probe against
   a reflector that answers at once without fusing. The CPU use comes from /proc/PID/stat.
2. Ingest: datagrams/s offered at increasing rates (8 sensors, 1 body each, pre-encoded, sent in
   1 ms bursts); the server's count of received datagrams against the count sent. The highest
   rate with no loss is reported.

Run: .venv/bin/python bench/server.py [--seconds 10] [--method physical]
Targets: p99 < 1 ms at the nominal load; >= 100,000 datagrams/s ingest on one core.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.sim import poses

CLK_TCK = os.sysconf("SC_CLK_TCK")
ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "build" / "cpp" / "mvmocap-latency-probe"


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def bodies(frames: int, people: int, sensor: int, rng) -> np.ndarray:
    walk = poses.walking(frames) + [0.0, 0.0, 2.5]
    both = np.stack([walk + [1.5 * p, 0.0, 0.0] for p in range(people)], axis=1)
    return both + rng.normal(0, 0.01, both.shape)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@functools.cache
def ensure_probe() -> Path:
    subprocess.run(["cmake", "-S", str(ROOT), "-B", str(PROBE.parent), "-G", "Ninja", "-DCMAKE_BUILD_TYPE=Release",
                    "-DMVMOCAP_BUILD_BENCH=ON"], check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(PROBE.parent), "--target", "mvmocap-latency-probe"], check=True,
                   stdout=subprocess.DEVNULL)
    return PROBE


def probe(target_port: int, listen_port: int, pid: int, sensors: int, people: int, fps: float, frames: int) -> dict:
    """Runs the native probe (bench/latency_probe.cpp): it sends each frame's datagrams to
    `target_port` and busy-polls `listen_port` for the answer, so its own wake-up is not counted.
    Latencies of the steady state (the first second, sensors joining, left out) and the CPU use
    of process `pid` meanwhile."""
    cpu0, wall0 = cpu_seconds(pid), time.monotonic()
    done = subprocess.run([str(ensure_probe()), str(target_port), str(listen_port), str(sensors), str(people),
                           str(fps), str(frames)], check=True, capture_output=True, text=True)
    cpu = (cpu_seconds(pid) - cpu0) / (time.monotonic() - wall0)
    result = json.loads(done.stdout)
    steady = np.array(result["latencies_us"][int(fps):])
    return {"frames": frames, "lost": result["missing"], "p50_us": float(np.percentile(steady, 50)),
            "p99_us": float(np.percentile(steady, 99)), "max_us": float(steady.max()), "cpu": cpu,
            "server_p50_us": float("nan"), "server_p99_us": float("nan")}


def latency_run(seconds: float, method: str, profile: str | None, sensors: int = 8, fps: float = 30.0,
                people: int = 2, spin: bool = False):
    """The server at the nominal load, measured by the probe, with its own in-server latency."""
    port = free_port()
    server = mm.Server(method=method, profile=profile, output=[f"udp://127.0.0.1:{port}"], spin=spin, binary=True)
    try:
        run = probe(server.address[1], port, server.process.pid, sensors, people, fps, int(seconds * fps))
    finally:
        server.close()
    inside = server.stats  # the server's own latency: last contributing datagram in -> fused out
    return run | {"server_p50_us": inside.latency_p50_us, "server_p99_us": inside.latency_p99_us}


def floor_run(seconds: float, sensors: int = 8, fps: float = 30.0, people: int = 2, spin: bool = False):
    """The same probe against a reflector (bench/latency_probe.cpp `reflect`) that answers each
    frame's last datagram at once with no fusion: this machine's floor for the same measurement."""
    listen, reply = free_port(), free_port()
    reflector = subprocess.Popen([str(ensure_probe()), "reflect", str(listen), str(reply), str(sensors),
                                  "1" if spin else "0"], stdout=subprocess.PIPE, text=True)
    try:
        assert reflector.stdout.readline().strip() == "ready"
        return probe(listen, reply, reflector.pid, sensors, people, fps, int(seconds * fps))
    finally:
        reflector.terminate()
        reflector.wait(10)


def ingest_run(rate: int, seconds: float, sensors: int = 8):
    """Offers `rate` datagrams/s for `seconds`; returns (sent, received by the server)."""
    rng = np.random.default_rng(1)
    frames = int(rate * seconds / sensors)
    skeleton = bodies(1, 1, 0, rng)[0]
    states = np.full((1, 25), 2, dtype=np.uint8)
    interval_us = 1e6 * sensors / rate
    # A sync window well under the frame interval, so that the frames group as they should.
    server = mm.Server(method="state", sync_window=f"{interval_us / 3000.0:.4f}", binary=True)
    send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    send.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
    try:
        t0 = time.time_ns() // 1000
        # Each frame's sensors in a random order: every sensor is sometimes first in a burst, so
        # the server's clock offsets (minimum delays) come out alike, as for sensors on a LAN.
        data = [mm.encode_frame(int(s), f, t0 + round(f * interval_us), skeleton, states)
                for f in range(frames) for s in rng.permutation(sensors)]
        per_ms = max(1, rate // 1000)
        address = server.address
        start = time.monotonic()
        for i in range(0, len(data), per_ms):
            for d in data[i:i + per_ms]:
                send.sendto(d, address)
            delay = start + (i + per_ms) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        achieved = len(data) / (time.monotonic() - start)
        time.sleep(0.3)
    finally:
        server.close()
        send.close()
    received = sum(s.received + s.duplicate + s.malformed for s in server.stats.sensors)
    return len(data), received, achieved, server.stats.fused_frames


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Example: .venv/bin/python bench/server.py --seconds 10")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of the latency run")
    parser.add_argument("--method", default="physical")
    parser.add_argument("--rates", default="25000,50000,100000,150000,200000,300000")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        profile = None
        if mm.method_needs_profile(args.method):
            profile = str(Path(tmp) / "profile.json")
            mm.BodyProfile.measure(poses.walking(60), np.full((60, 25), 2), mm.kinect_v2()).save(profile)
        # Side by side, interleaved: the server and the machine's floor (a reflector, no fusion).
        runs = {"sleeping in poll (default)": latency_run(args.seconds, args.method, profile),
                "floor: reflector, poll": floor_run(args.seconds),
                "--spin": latency_run(args.seconds, args.method, profile, spin=True),
                "floor: reflector, spinning": floor_run(args.seconds, spin=True)}
    frames = next(iter(runs.values()))["frames"]
    print(f"latency, 8 sensors x 30 Hz x 2 bodies, method '{args.method}', {frames} frames each "
          f"(first second left out)")
    print(f"{'server mode':<28}{'p50 us':>9}{'p99 us':>9}{'max us':>9}{'in-server p50':>15}{'p99':>7}"
          f"{'CPU':>8}{'missing':>9}")
    for name, lat in runs.items():
        inside = "" if np.isnan(lat["server_p50_us"]) else f"{lat['server_p50_us']:.0f}"
        inside_p99 = "" if np.isnan(lat["server_p99_us"]) else f"{lat['server_p99_us']:.0f}"
        print(f"{name:<28}{lat['p50_us']:>9.0f}{lat['p99_us']:>9.0f}{lat['max_us']:>9.0f}"
              f"{inside:>15}{inside_p99:>7}{lat['cpu'] * 100:>7.1f}%{lat['lost']:>9}")
    print("p50/p99/max: last datagram sent -> fused datagram received, by the native probe;")
    print("in-server: the server's own, from receiving the last datagram to sending. Target: p99 < 1000 us")
    print("floor: the same probe against a reflector that answers each frame's last datagram at once, with no")
    print("fusion: what loopback UDP and this machine's scheduling cost by themselves")
    print()
    print("ingest, 8 sensors x 1 body, 2 s per rate, one server thread")
    print(f"{'offered/s':>10}{'achieved/s':>12}{'sent':>9}{'received':>10}{'lost':>7}{'fused':>8}")
    best = 0
    for rate in (int(r) for r in args.rates.split(",")):
        sent, received, achieved, fused = ingest_run(rate, 2.0)
        print(f"{rate:>10,}{achieved:>12,.0f}{sent:>9}{received:>10}{sent - received:>7}{fused:>8}")
        if received == sent:
            best = max(best, int(achieved))
    print(f"highest rate with no loss: {best:,} datagrams/s (target >= 100,000)")
    print("(fused: frames out; ideally sent / 8; more where a burst's datagrams spread past the sync window)")
    print(f"({os.cpu_count()} cores on this machine; the sender is this Python process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
