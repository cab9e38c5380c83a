"""Fusion at output instants against grouping by capture time, measured with the server's engine.

Three sensors see one person (the bundled CMU walk, cmu_131_01, moved to 2.5 m in front of them),
each joint with its own Gaussian error (--noise, 10 mm per axis), all Tracked, in the world frame
(no rig). Each sensor captures at its own rate and phase; its datagram arrives 2 to 5 ms after the
capture (uniform). Fed to mm.Engine (no socket) with the arrival times, ticked every millisecond;
each fused frame is compared with the truth at its own timestamp (less the 2 ms minimum delay,
which the clock offset takes for the sensor's clock). Rigs:

- free-running: 30 fps each, phases 0 / 11 / 22 ms (sensors without a sync cable);
- wired: 30 fps each, phases 0 / 0.3 / 0.6 ms (sync cable, the subordinates' delays);
- mixed: 30 / 30 / 15 fps, phases 0 / 11 / 22 ms.

Printed per rig and setting: the fused frames, the MPJPE (mm, mean over frames and joints) and the
fused frame's median age when it goes out (ms after its timestamp).

Run: .venv/bin/python bench/fuse_at.py [--seconds 4] [--latencies 0,10,20,33,40,50,70]
"""

from __future__ import annotations

import argparse

import numpy as np

import mvmocap as mm
from mvmocap.sim import mocap

MIN_DELAY_US = 2000
RIGS = {
    "free-running": [(30.0, 0.0), (30.0, 11.0), (30.0, 22.0)],
    "wired": [(30.0, 0.0), (30.0, 0.3), (30.0, 0.6)],
    "mixed 30/30/15": [(30.0, 0.0), (30.0, 11.0), (15.0, 22.0)],
}


def truth_clip():
    bvh = mocap.read_bvh(mocap.bundled_clip("cmu_131_01"))
    joints = mocap.cmu_to_kinect(bvh)
    joints = joints - joints[0, 0] + np.array([0.0, 0.95, 2.5])
    return joints, 1.0 / bvh.frame_time if hasattr(bvh, "frame_time") else 120.0


def truth_at(clip, fps, t_s):
    x = t_s * fps
    i = int(np.floor(x))
    i = min(max(i, 0), len(clip) - 2)
    w = x - i
    return (1 - w) * clip[i] + w * clip[i + 1]


def run(rig, options, seconds, noise_m, seed=0):
    rng = np.random.default_rng(seed)
    clip, fps = truth_clip()
    seconds = min(seconds, (len(clip) - 2) / fps - 0.1)
    start = 1_000_000
    events = []
    for sensor, (rate, phase_ms) in enumerate(rig):
        period = 1e6 / rate
        f = 0
        while (c := f * period + phase_ms * 1000) < seconds * 1e6:
            capture = start + int(round(c))
            arrival = capture + MIN_DELAY_US + int(rng.uniform(0, 3000))
            pose = truth_at(clip, fps, (capture - start) / 1e6) + rng.normal(0, noise_m, (25, 3))
            events.append((arrival, sensor, f, capture, pose))
            f += 1
    events.sort(key=lambda e: e[0])
    s = mm.ServerSettings()
    s.apply("method", "average")
    for k, v in options.items():
        s.apply(k, str(v))
    engine = mm.Engine(s)
    fused = []

    def take(out, now):
        for f in out.fused:
            fused.append((f.frame.timestamp_us, f.frame.positions, now))

    tracked = np.full((1, 25), 2)
    now = events[0][0]
    for arrival, sensor, f, capture, pose in events:
        while now + 1000 < arrival:
            now += 1000
            take(engine.tick(now), now)
        now = arrival
        take(engine.receive(mm.encode_frame(sensor, f, capture, pose[None], tracked), arrival, "127.0.0.1:4000"), now)
    for _ in range(200):
        now += 1000
        take(engine.tick(now), now)
    errors, ages = [], []
    for ts, positions, out_at in fused:
        t = (ts - MIN_DELAY_US - start) / 1e6
        if positions.shape[0] != 1 or not 0.2 < t < seconds - 0.2:
            continue
        errors.append(np.linalg.norm(positions[0] - truth_at(clip, fps, t), axis=1).mean())
        ages.append((out_at - ts + MIN_DELAY_US) / 1000.0)
    return len(fused), 1000 * float(np.mean(errors)), float(np.median(ages))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--noise", type=float, default=0.01, help="per-axis joint error, m")
    parser.add_argument("--latencies", default="0,10,20,33,40,50,70", help="--latency values, ms")
    args = parser.parse_args()
    settings = [("groups, --sync-window 12", {"fuse-at": "groups", "sync-window": 12}),
                ("groups, --sync-window 33", {"fuse-at": "groups", "sync-window": 33})]
    settings += [(f"instants, --latency {lat:g}", {"fuse-at": "instants", "latency": lat})
                 for lat in (float(x) for x in args.latencies.split(","))]
    for name, rig in RIGS.items():
        print(f"{name}: " + ", ".join(f"{r:g} fps at {p:g} ms" for r, p in rig))
        print(f"  {'setting':<28}{'fused':>8}{'MPJPE mm':>10}{'age ms':>8}")
        for label, options in settings:
            n, mpjpe, age = run(rig, options, args.seconds, args.noise)
            print(f"  {label:<28}{n:>8}{mpjpe:>10.1f}{age:>8.1f}")


if __name__ == "__main__":
    main()
