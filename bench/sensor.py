"""A sensor PC's cost per frame: the embeddable C sender (cpp/include/mvmocap/sender.h) beside
mm.SensorClient, for 1 and 6 bodies of 25 joints: encoding, encoding and signing (HMAC-SHA256),
and the whole send (encode, sign, sendto) to a UDP socket on 127.0.0.1 that drains them.

The C side is built here with the system's compiler (-O2) from the library's source and timed by
bench/sender_bench.c; the Python side calls mm.encode_frame and SensorClient.send. Each figure is
the median (and p99) over 200 rounds of 200 frames, nanoseconds a frame; in one run, the C side's
rounds first, then the Python side's.

Then the time a frame spends in mvmocap-sensor from the tracker's result to the datagram sent
(k4abt_tracker_pop_result returning to mvm_sender_send returning: the joints' mapping, the
encoding, signing and sendto), median and p99 over 600 captures at 30 fps (the camera's fastest
rate) and back to back, 1 and
6 bodies of 32 joints, from the fake Azure Kinect SDK of the tests (tests/fake_k4a; no real device
here), beside the C sender's own send of the same datagram in a tight loop.

Run: .venv/bin/python bench/sensor.py   (about two minutes)
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import mvmocap as mm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "python"))
import fake_sdk  # noqa: E402  (the tests' fake Azure Kinect SDK)

ROUNDS, BATCH = 200, 200
CAPTURES = 600


def build_c() -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        sys.exit("bench/sensor.py: needs a C compiler (cc or gcc)")
    out = Path(tempfile.mkdtemp(prefix="mvmocap-sender-bench-")) / "sender_bench"
    sources = [ROOT / "bench" / "sender_bench.c", *sorted((ROOT / "cpp" / "src" / "sender").glob("*.c"))]
    subprocess.run([cc, "-std=c99", "-O2", f"-I{ROOT / 'cpp' / 'include'}", *map(str, sources), "-lm", "-o", str(out)],
                   check=True)
    return out


def python_side(port: int, bodies: int) -> dict:
    positions = (np.arange(bodies * 25 * 3) * 0.001).reshape(bodies, 25, 3)
    states = np.full((bodies, 25), 2, np.uint8)
    key = bytes([7]) * 32
    plain, signed = mm.SensorClient("127.0.0.1", port, 1), mm.SensorClient("127.0.0.1", port, 2, key=key)
    cases = {"encode": lambda i: mm.encode_frame(1, i, i, positions, states),
             "encode+sign": lambda i: mm.encode_frame(1, i, i, positions, states, key=key),
             "send": lambda i: plain.send(positions, states, timestamp_us=i),
             "send+sign": lambda i: signed.send(positions, states, timestamp_us=i)}
    out = {}
    for name, call in cases.items():
        times = []
        for _ in range(ROUNDS):
            start = time.perf_counter_ns()
            for i in range(BATCH):
                call(i)
            times.append((time.perf_counter_ns() - start) / BATCH)
        out[name] = (float(np.median(times)), float(np.percentile(times, 99)))
    plain.close()
    signed.close()
    return out


def c_side(exe: Path, port: int, bodies: int, joints: int = 25) -> dict:
    done = subprocess.run([str(exe), str(port), str(bodies), str(ROUNDS), str(BATCH), str(joints)], capture_output=True,
                          text=True, check=True)
    return {name: (float(med), float(p99)) for name, med, p99 in (line.split() for line in done.stdout.splitlines())}


def in_program(sdk: Path, port: int, bodies: int, key_file: Path | None, folder: Path,
               paced: bool) -> tuple[float, float]:
    """mvmocap-sensor's tracker result -> datagram sent, µs: (median, p99), from its --report; the
    captures at 30 fps, or back to back (paced=False: a queue that holds them all)."""
    rng = np.random.default_rng(bodies)
    skeleton = rng.uniform(-500, 500, (bodies, 32, 3)) + [0, 0, 2500]
    events = [("frame", 1000 + i * 33333, [(b + 1, skeleton[b] + i, np.full(32, 2)) for b in range(bodies)])
              for i in range(CAPTURES)]
    script = fake_sdk.write_script(folder / f"script{bodies}.txt", events, pace=paced, queue=CAPTURES)
    report = folder / "report.json"
    args = [mm.net.native_binary("mvmocap-sensor"), "--source", "k4a", "--sdk-dir", str(sdk), "--to",
            f"127.0.0.1:{port}", "--sensor-id", "3", "--frames", str(CAPTURES), "--status", "0", "--report", str(report)]
    if key_file is not None:
        args += ["--keys", str(key_file)]
    subprocess.run(args, check=True, capture_output=True, env=dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script)))
    latency = json.loads(report.read_text())["latency_us"]
    return latency["median"], latency["p99"]


def main() -> int:
    import argparse

    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()
    exe = build_c()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    port = sink.getsockname()[1]
    stop = threading.Event()

    def drain():
        sink.settimeout(0.2)
        while not stop.is_set():
            try:
                sink.recv(9000)
            except OSError:
                pass

    threading.Thread(target=drain, daemon=True).start()
    print(f"ns a frame, median (p99) over {ROUNDS} rounds of {BATCH} frames; 25 joints a body")
    print(f"{'bodies':>6} {'case':<12}{'C sender':>20}{'SensorClient':>22}{'ratio':>8}")
    try:
        for bodies in (1, 6):
            c = c_side(exe, port, bodies)
            py = python_side(port, bodies)
            for name in ("encode", "encode+sign", "send", "send+sign"):
                print(f"{bodies:>6} {name:<12}{c[name][0]:>11.0f} ({c[name][1]:>6.0f}){py[name][0]:>13.0f} "
                      f"({py[name][1]:>6.0f}){py[name][0] / c[name][0]:>8.1f}")
        folder = Path(tempfile.mkdtemp(prefix="mvmocap-sensor-bench-"))
        sdk = fake_sdk.build(folder / "sdk")
        mm.write_key_file(str(folder / "keys.txt"), {3: bytes([7]) * 32})
        print(f"\nmvmocap-sensor, tracker result to datagram sent, us: median (p99) over {CAPTURES} captures, at "
              "30 fps and\nback to back; 32 joints a body, the fake Azure Kinect SDK; beside the C sender's send of "
              "that datagram")
        print(f"{'bodies':>6} {'case':<12}{'at 30 fps':>20}{'back to back':>20}{'C sender send':>20}")
        for bodies in (1, 6):
            c = c_side(exe, port, bodies, joints=32)
            for name, key_file in (("send", None), ("send+sign", folder / "keys.txt")):
                row = [in_program(sdk, port, bodies, key_file, folder, paced) for paced in (True, False)]
                row.append((c[name][0] / 1000, c[name][1] / 1000))
                print(f"{bodies:>6} {name:<12}" + "".join(f"{med:>11.1f} ({p99:>6.1f})" for med, p99 in row))
    finally:
        stop.set()
    return 0


if __name__ == "__main__":
    sys.exit(main())
