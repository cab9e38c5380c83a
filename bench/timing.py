"""Timing: free-running sensors streamed in real time to the real server, beside lockstep ones.

Three virtual Kinect v2 sensors (mvmocap.sim, the errors fitted to real Kinect v2s; --exact: none,
which shows only the clock: a frame fused from one exact sensor is exact) see a CMU walk (the bundled cmu_131_01, 30 Hz) from an arc in front of
the person. Each case's frames are streamed in real time over UDP on 127.0.0.1 to the native
`mvmocap-server` (--method state by default), each sensor's frames at their send times (capture +
tracker latency), stamped with their capture instants on the sensor's own clock
(mvmocap.workflows.demo.stream). The rig is the sensors' true poses and the profile the truth's
bone lengths, so that only time differs. Each case runs twice per seed, beside itself:

- lockstep: every sensor captures on the clip's frames (the simulator's timing="lockstep");
- free: each sensor on its own clock, a random phase (from the seed) and 0.3 ms jitter;

with every sensor at 30 Hz, with one at 15 Hz, and with trackers taking 60 / 60 / 250 ms from capture
to send (Kinect v2, Azure Kinect).

Every fused frame is compared with the truth at the fused frame's own timestamp (the capture
instant on the server's wall clock; one constant clock shift searched for the whole run, within
+-400 ms, as the server's clock model may be off by a latency: the one at which the fused motion,
each joint's mean error taken off, fits the truth's best). Columns: fused frames (and each
sensor's captures sent), MPJPE (mm), its ratio to the lockstep run's of the same seed, the output's
latency behind the capture instant it shows (its arrival here minus that instant: median and p99,
ms; and the median less the slowest tracker's latency) and the fused track's jitter (mean |second
derivative| over its own timestamps, mm/s^2). MPJPE
leaves out the fused frames at instants when a sensor tracks the person mirrored (walking away
from it): the mirroring's error is the same in every case.

Options for the server go through --server-args (e.g. --server-args="--fuse-at groups", or a
server's --rate/--latency). Run: .venv/bin/python bench/timing.py [--seeds 10] [--frames 249]
[--method state] [--server-args "..."] [--exact]
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap import sim
from mvmocap.net.sensor import SensorClient
from mvmocap.net.server import Server
from mvmocap.sim import mocap
from mvmocap.workflows import demo

FPS = demo.FPS
ZERO = {g: 0.0 for g in ("torso", "arms", "hands", "knees", "ankles", "feet")}
EXACT = dataclasses.replace(sim.KINECT_V2, root_offset_m=0.0, root_drift_m=0.0, offset_rad=ZERO, drift_rad=ZERO,
                            jitter_m=ZERO, bone_stretch=0.0, inferred_rate=ZERO, inferred_stretch=0.0)

#: case name -> per-sensor settings; each case runs free-running and in lockstep (the same sensors,
#: rates and trackers, every capture on the clip's frames)
CASES = {
    "30/30/30 Hz": [{}, {}, {}],
    "30/30/15 Hz": [{}, {}, {"rate_hz": 15.0}],
    "trackers 60/60/250 ms": [{"latency_us": 60_000.0}, {"latency_us": 60_000.0}, {"latency_us": 250_000.0}],
}


def scene(frames: int):
    """The truth (F, 25, 3) at 30 Hz, centred on the walk, and three sensors on a 150 degree arc facing it."""
    bvh = mocap.read_bvh(mocap.bundled_clip("cmu_131_01"))
    step = max(1, int(round(1.0 / (bvh.frame_time * FPS))))
    truth = mocap.cmu_to_kinect(bvh)[::step][:frames]
    centre = truth[:, 0].mean(axis=0)
    return truth - [centre[0], 0.0, centre[2]]


def second_derivative_mm_s2(times_us: np.ndarray, positions: np.ndarray) -> float:
    """Mean |d2x/dt2| of every joint over irregular instants (repeated instants skipped), mm/s^2."""
    t = np.asarray(times_us, float) * 1e-6
    keep = np.concatenate([[True], np.diff(t) > 1e-4])
    t, x = t[keep], positions[keep]
    if len(t) < 3:
        return float("nan")
    d1, d2 = np.diff(t)[:-1, None, None], np.diff(t)[1:, None, None]
    a = 2.0 * ((x[2:] - x[1:-1]) / d2 - (x[1:-1] - x[:-2]) / d1) / (d1 + d2)
    with np.errstate(all="ignore"):
        return float(np.nanmean(np.linalg.norm(a, axis=-1)) * 1000.0)


def run_case(truth, timing, settings, seed, method, server_args, exact, folder: Path) -> dict:
    rig = sim.ring_of_sensors(3, radius=2.8, yaw_deg=180.0, arc_deg=150.0, seed=seed)
    for s, extra in zip(rig, settings):
        s.errors = EXACT if exact else s.errors
        for k, v in extra.items():
            setattr(s, k, v)
    outputs = sim.simulate(truth, rig, fps=FPS, seed=seed, timing=timing, start_us=demo.START_US)
    reference = rig[0].pose
    truth_world = reference.inverse().apply(truth.reshape(-1, 3)).reshape(truth.shape)
    model = mm.kinect_v2()
    lengths = np.full(25, np.nan)
    for parent, child in model.bones:
        # the truth's bone lengths (a joint the CMU skeleton puts on its parent: 5 mm, the least taken)
        lengths[child] = max(0.005, np.linalg.norm(truth_world[:, child] - truth_world[:, parent], axis=-1).mean())
    mm.BodyProfile(model, lengths).save(str(folder / "profile.json"))
    mm.Rig({s.sensor_id: reference.inverse() @ s.pose for s in rig}, reference=0).save(str(folder / "rig.json"))

    received: list = []  # (arrival on this machine's wall clock, us; the frame)
    with Server(rig=folder / "rig.json", profile=folder / "profile.json", method=method, sensor_timeout=2,
                binary=True, extra=shlex.split(server_args)) as server:
        stop = threading.Event()

        def collect():
            while not stop.is_set():
                for fr in server.frames(timeout=0.2):
                    received.append((time.time_ns() / 1000.0, fr))
                    if stop.is_set():
                        break

        reader = threading.Thread(target=collect, daemon=True)
        reader.start()
        clients = [SensorClient(*server.address, sensor_id=o.sensor.sensor_id) for o in outputs]
        start = min(int(o.capture_us[0]) for o in outputs)
        wall0 = time.time_ns() / 1000.0  # the schedule's 0: the earliest capture instant, `start`
        demo.stream(outputs, clients, 1.0)
        time.sleep(0.6)
        stop.set()
        reader.join(2.0)
        for c in clients:
            c.close()
    got = [(t, fr) for t, fr in received if fr.positions.shape[0] > 0]
    row = {"captures": [int(o.sent.sum()) for o in outputs], "fused": len(got)}
    if len(got) < 3:
        return {**row, "mpjpe": float("nan"), "latency": (float("nan"),) * 2, "jitter": float("nan")}
    arrival = np.array([t for t, _ in got])
    stamps = np.array([fr.timestamp_us for _, fr in got], dtype=np.int64)
    positions = np.stack([fr.positions[0] for _, fr in got])
    # The fused frame's timestamp on this machine's wall clock, as us after the clip's start.
    rel = stamps - wall0 + (start - demo.START_US)
    shifts = np.arange(-400.0, 400.5, 1.0) * 1000.0
    sub = slice(None, None, max(1, len(rel) // 300))

    def cost(d):  # each joint's constant error (a sensor's biases) taken off: the motion's misfit
        miss = positions[sub] - sim.truth_at(truth_world, (rel[sub] + d) * 1e-6 * FPS)
        return np.nanmean(np.linalg.norm(miss - np.nanmean(miss, axis=0), axis=-1))

    cost = [cost(d) for d in shifts]
    shift = shifts[int(np.nanargmin(cost))]
    at = (rel + shift) * 1e-6 * FPS
    inside = (at >= 0) & (at <= len(truth) - 1)
    # frames a sensor tracks mirrored (the person walking away from it) left out: their error is the
    # mirroring's, the same in every case
    mirrored = demo.mirrored_frames(outputs, len(truth))
    inside &= ~mirrored[np.clip(np.rint(at).astype(int), 0, len(truth) - 1)]
    error = np.linalg.norm(positions - sim.truth_at(truth_world, at), axis=-1)[inside] * 1000.0
    # The instant it shows, on this machine's wall clock, against its arrival here.
    behind_ms = (arrival - (stamps + shift)) / 1000.0
    return {**row, "mpjpe": float(np.nanmean(error)), "shift_ms": shift / 1000.0,
            "latency": (float(np.median(behind_ms)), float(np.percentile(behind_ms, 99))),
            "jitter": second_derivative_mm_s2(stamps, positions)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="Example: .venv/bin/python bench/timing.py --seeds 10")
    parser.add_argument("--seeds", type=int, default=1, help="run each case with seeds 0 .. N-1 (default 1; 10 for the figures)")
    parser.add_argument("--frames", type=int, default=249, help="the clip's first N frames at 30 Hz (default: all 249, 8.3 s)")
    parser.add_argument("--method", default="state", help="the server's --method (default state)")
    parser.add_argument("--server-args", default="", help="more flags for mvmocap-server, one string")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated, of: " + "; ".join(CASES))
    parser.add_argument("--exact", action="store_true",
                        help="sensors without errors (default: the errors fitted to real Kinect v2s)")
    args = parser.parse_args()
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        parser.error(f"--cases: unknown {unknown}")
    truth = scene(args.frames)
    rows: dict = {(c, timing): [] for c in cases for timing in ("lockstep", "free")}
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            for case in cases:
                for timing in ("lockstep", "free"):
                    row = run_case(truth, timing, CASES[case], seed, args.method, args.server_args, args.exact, Path(tmp))
                    rows[case, timing].append(row)
                    print(f"seed {seed} {case} {timing}: {row['fused']} fused, {row['mpjpe']:.1f} mm",
                          file=sys.stderr, flush=True)
    print(f"cmu_131_01, {len(truth)} frames at 30 Hz ({len(truth) / FPS:.0f} s), 3 sensors, mvmocap-server "
          f"--method {args.method} {args.server_args}".rstrip() + f", {args.seeds} seed(s), "
          f"{'sensors without errors' if args.exact else 'fitted Kinect v2 errors'}, {time.monotonic() - started:.0f} s")
    print(f"{'case':<24}{'timing':<10}{'fused':>7}{'captures':>14}{'MPJPE mm':>10}{'x lockstep':>18}"
          f"{'latency p50':>13}{'p99 ms':>8}{'beyond tracker':>16}{'jitter mm/s^2':>15}")
    for case in cases:
        lock = np.array([r["mpjpe"] for r in rows[case, "lockstep"]])
        tracker_ms = max(s.get("latency_us", 0.0) for s in CASES[case]) / 1000.0
        for timing in ("lockstep", "free"):
            rs = rows[case, timing]
            mpjpe = np.array([r["mpjpe"] for r in rs])
            ratio = mpjpe / lock
            captures = "/".join(str(int(round(np.mean([r["captures"][k] for r in rs])))) for k in range(3))
            p50 = np.median([r["latency"][0] for r in rs])
            print(f"{case:<24}{timing:<10}{np.mean([r['fused'] for r in rs]):>7.0f}{captures:>14}{np.mean(mpjpe):>10.1f}"
                  f"{np.mean(ratio):>11.3f} ({np.max(ratio):.2f}){p50:>13.1f}"
                  f"{np.median([r['latency'][1] for r in rs]):>8.1f}{p50 - tracker_ms:>16.1f}"
                  f"{np.mean([r['jitter'] for r in rs]):>15.0f}")
    print("fused / captures: frames per run (mean over seeds); MPJPE against the truth at each fused frame's own "
          "timestamp; x lockstep: the mean over seeds of each seed's ratio to the same sensors in lockstep (the "
          "worst seed's in brackets); latency: the fused frame's arrival here behind the capture instant it shows "
          "(medians over seeds); beyond tracker: less the slowest sensor's tracker latency")
    return 0


if __name__ == "__main__":
    sys.exit(main())
