"""Soak: the native server under valid and hostile traffic at once, over real UDP on 127.0.0.1.

Valid: 8 keyed sensors of a rig at 30 Hz, each frame signed (HMAC-SHA256). Hostile, from another
process as fast as it can send (or at --hostile-rate): random bytes, truncated datagrams of the
rig's sensors, forged tags (structure valid, wrong key), replays of the sensors' own signed
datagrams from the start of the run, and floods of made-up sensor ids. The server runs with
--keys, --rig and --record, printing its statistics every second.

Checked at the end: the server never stopped; every valid frame was received and fused (one
fused body per frame instant, none late); every hostile datagram is in a counter (by reason), or
in the kernel's drop count of the server's socket (/proc/net/udp) which must be zero for the
valid-frame claim to hold; RSS after warm-up against the end. Prints a table (or --json) and
exits non-zero when a check fails.

Run: .venv/bin/python bench/soak.py [--seconds 120] [--hostile-rate 0]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import random
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.sim import poses

SENSORS = 8
FPS = 30.0
KINDS = ("random", "truncated", "forged", "replayed", "unknown_id")


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped at the server's socket (its receive buffer was full)."""
    drops = 0
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if int(fields[1].rsplit(":", 1)[1], 16) == port:
                drops += int(fields[-1])
    return drops


def frame_of(sensor: int, f: int, walk) -> np.ndarray:
    return walk[f % len(walk)][None] + 0.002 * sensor


def valid_sender(address, keys, seconds: float, replay_pool, ready, counts):
    """8 sensors at FPS; the first second's datagrams go to the hostile sender as replay material."""
    walk = poses.walking(300) + [0.0, 0.0, 2.5]
    states = np.full((1, 25), 2, np.uint8)
    clients = {s: mm.SensorClient(*address, sensor_id=s, key=keys[s]) for s in range(SENSORS)}
    start, start_us = time.monotonic(), time.time_ns() // 1000
    f = 0
    while time.monotonic() - start < seconds:
        stamp = start_us + round(f * 1e6 / FPS)  # the capture clock ticks regularly, however late we send
        for s, c in clients.items():
            data = c.send(frame_of(s, f, walk), states, timestamp_us=stamp)
            if f < FPS:
                replay_pool.append(data)
        f += 1
        if f == FPS:
            ready.set()
        time.sleep(max(0.0, start + f / FPS - time.monotonic()))
    counts["frames"] = f
    for c in clients.values():
        c.close()


def hostile_pool(keys, rng: random.Random) -> dict[str, list[bytes]]:
    walk = poses.walking(50) + [0.0, 0.0, 2.5]
    states = np.full((1, 25), 2, np.uint8)
    wrong = mm.generate_key()
    pool = {k: [] for k in KINDS}
    for i in range(256):
        s = i % SENSORS
        pose = frame_of(s, i, walk)
        good = mm.encode_frame(s, 10 ** 6 + i, time.time_ns() // 1000, pose, states, key=keys[s])
        pool["random"].append(rng.randbytes(rng.randrange(0, 3000)))
        pool["truncated"].append(good[:rng.randrange(0, len(good))])
        pool["forged"].append(mm.encode_frame(s, 10 ** 6 + i, time.time_ns() // 1000, pose + 1.0, states, key=wrong))
        pool["unknown_id"].append(mm.encode_frame(rng.randrange(SENSORS, 65535), i, time.time_ns() // 1000, pose,
                                                  states, key=wrong))
    return pool


def hostile_sender(address, pool, replay_pool, ready, seconds: float, rate: float, counts):
    ready.wait(30)
    pool = dict(pool)
    pool["replayed"] = list(replay_pool)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = {k: 0 for k in KINDS}
    start = time.monotonic()
    n = 0
    cycle = [(k, d) for i in range(256) for k in KINDS for d in (pool[k][i % len(pool[k])],)]
    while True:
        elapsed = time.monotonic() - start
        if elapsed >= seconds:
            break
        for kind, data in cycle[:64] if rate else cycle:
            sock.sendto(data, address)
            sent[kind] += 1
            n += 1
        if rate:
            cycle = cycle[64:] + cycle[:64]
            time.sleep(max(0.0, start + n / rate - time.monotonic()))
    counts.update(sent)
    sock.close()


def run(seconds: float, hostile_rate: float, workdir: Path, max_wait_ms: float = 100.0) -> dict:
    keys = {s: mm.generate_key() for s in range(SENSORS)}
    mm.write_key_file(str(workdir / "keys.txt"), keys)
    mm.Rig({s: mm.Transform() for s in range(SENSORS)}, reference=0).save(str(workdir / "rig.json"))
    server = mm.Server(rig=workdir / "rig.json", keys=workdir / "keys.txt", record=workdir / "soak.rec",
                       stats_interval=1.0, max_wait=max_wait_ms, binary=True)
    port = server.address[1]
    manager = mp.Manager()
    replay_pool, counts_valid, counts_hostile = manager.list(), manager.dict(), manager.dict()
    ready = manager.Event()
    pool = hostile_pool(keys, random.Random(1))
    drops0 = kernel_drops(port)
    valid = mp.Process(target=valid_sender, args=(server.address, keys, seconds, replay_pool, ready, counts_valid))
    hostile = mp.Process(target=hostile_sender,
                         args=(server.address, pool, replay_pool, ready, seconds - 1.5, hostile_rate, counts_hostile))
    samples = []
    start = time.monotonic()
    valid.start()
    hostile.start()
    pid = server.process.pid
    while valid.is_alive() or hostile.is_alive():
        time.sleep(1.0)
        stats = server.stats
        received = sum(s.received for s in stats.sensors) if stats else 0
        samples.append((round(time.monotonic() - start, 1), rss_kib(pid), received, stats.fused_frames if stats else 0))
        if server.process.poll() is not None:
            break
    valid.join(10)
    hostile.join(10)
    time.sleep(0.5)
    alive = server.process.poll() is None
    drops = kernel_drops(port) - drops0
    code = server.stop()
    final = json.loads(server.stats.to_json())
    server.close()
    back = mm.read_recording(workdir / "soak.rec")
    sensors = {s["id"]: s for s in final["sensors"]}
    frames = counts_valid.get("frames", 0)
    hostile_sent = dict(counts_hostile)
    counted = {
        "random+truncated": final["malformed_unattributed"] + sum(s["malformed"] for s in sensors.values()),
        "forged": sum(s["forged"] for s in sensors.values()),
        "replayed": sum(s["replayed"] for s in sensors.values()),
        "unknown_id": final["unknown_sensor"],
    }
    warm = next((s for s in samples if s[0] >= min(10.0, seconds / 3)), samples[0])
    result = {
        "seconds": seconds,
        "server_alive_at_end": alive,
        "exit_code": code,
        "valid_frames_per_sensor": frames,
        "valid_received": {k: v["received"] for k, v in sensors.items()},
        "late": sum(v["late"] for v in sensors.values()),
        "fused_frames": final["fused_frames"],
        "fused_bodies": final["fused_bodies"],
        "hostile_sent": hostile_sent,
        "hostile_total": sum(hostile_sent.values()),
        "hostile_counted": counted,
        "kernel_drops": drops,
        "rss_kib": {"warm": warm[1], "end": samples[-1][1], "max": max(s[1] for s in samples)},
        "rss_samples": samples,
        "recording": {"frames": len(back.frames), "damage": back.damage or ""},
        "latency_us": final["latency_us"],
    }
    result["checks"] = {
        "server kept running": alive and code == 0,
        "every valid frame received": all(v == frames for v in result["valid_received"].values())
        and len(result["valid_received"]) == SENSORS,
        "every valid frame fused (one body per instant, none late)":
            final["fused_frames"] == frames and final["fused_bodies"] == frames and result["late"] == 0,
        "every hostile datagram counted": drops == 0
        and counted["random+truncated"] == hostile_sent.get("random", 0) + hostile_sent.get("truncated", 0)
        and counted["forged"] == hostile_sent.get("forged", 0)
        and counted["replayed"] == hostile_sent.get("replayed", 0)
        and counted["unknown_id"] == hostile_sent.get("unknown_id", 0),
        "memory flat after warm-up (< 10% or 4 MiB growth)":
            samples[-1][1] - warm[1] <= max(4096, 0.1 * warm[1]),
        "recording whole": not back.damage and len(back.frames) == SENSORS * frames + final["fused_frames"],
    }
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Example: .venv/bin/python bench/soak.py --seconds 300")
    parser.add_argument("--seconds", type=float, default=120.0, help="how long the valid sensors stream")
    parser.add_argument("--hostile-rate", type=float, default=0.0,
                        help="hostile datagrams per second (0: as fast as one Python process sends)")
    parser.add_argument("--max-wait", type=float, default=100.0,
                        help="the server's --max-wait (ms): how long a frame waits for a sensor stalled by the load")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--keep", metavar="DIR", help="write the keys, rig and recording there (else a temporary folder)")
    args = parser.parse_args(argv)
    if args.seconds < 5:
        parser.error("--seconds: at least 5")
    if args.keep:
        Path(args.keep).mkdir(parents=True, exist_ok=True)
        r = run(args.seconds, args.hostile_rate, Path(args.keep), args.max_wait)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            r = run(args.seconds, args.hostile_rate, Path(tmp), args.max_wait)
    if args.json:
        print(json.dumps(r))
    else:
        total = r["hostile_total"]
        print(f"soak: {r['seconds']:.0f} s, {SENSORS} sensors x {FPS:.0f} Hz valid, "
              f"{total:,} hostile datagrams ({total / max(r['seconds'] - 1.5, 1):,.0f}/s)")
        print(f"{'what':34} {'sent':>12} {'counted':>12}")
        print(f"{'valid frames (per sensor)':34} {r['valid_frames_per_sensor']:>12,} "
              f"{min(r['valid_received'].values(), default=0):>12,}")
        print(f"{'fused frames / bodies':34} {r['valid_frames_per_sensor']:>12,} "
              f"{r['fused_frames']:>6,}/{r['fused_bodies']:<6,}")
        hs, hc = r["hostile_sent"], r["hostile_counted"]
        print(f"{'random + truncated -> malformed':34} {hs.get('random', 0) + hs.get('truncated', 0):>12,} "
              f"{hc['random+truncated']:>12,}")
        for k in ("forged", "replayed", "unknown_id"):
            print(f"{k:34} {hs.get(k, 0):>12,} {hc[k]:>12,}")
        print(f"{'dropped by the kernel (buffer full)':34} {'':>12} {r['kernel_drops']:>12,}")
        m = r["rss_kib"]
        print(f"RSS: {m['warm'] / 1024:.1f} MiB after warm-up, {m['end'] / 1024:.1f} MiB at the end "
              f"(max {m['max'] / 1024:.1f}); recording {r['recording']['frames']:,} frames, "
              f"damage: {r['recording']['damage'] or 'none'}")
        print("RSS over time (s: MiB):", ", ".join(f"{t:.0f}: {k / 1024:.1f}" for t, k, _, _ in r["rss_samples"][::max(1, len(r['rss_samples']) // 12)]))
        for name, ok in r["checks"].items():
            print(f"  [{'ok' if ok else 'FAILED'}] {name}")
    return 0 if all(r["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
