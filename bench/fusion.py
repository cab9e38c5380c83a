"""Fusion throughput: fuse_batch on 100,000 frames x 3 sensors x 25 joints, methods 'state' and 'physical'.

Side by side in one run, on identical input: the C++ core alone (native benchmark binary), the
same core through Python (mvmocap.Fuser.fuse_batch) with every output, with the default outputs,
and with the positions alone written into reused arrays (out=), and a straightforward vectorised
NumPy implementation of the same method (mvmocap.analysis.reference). Prints medians of the repeats and
ratios to NumPy (taken round by round: every implementation runs once in each round).

Run: .venv/bin/python bench/fusion.py [--frames 100000] [--repeats 5] [--methods state,physical]
(builds the native binary into build/cpp first if it is not there)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.analysis import reference
from mvmocap.sim import poses

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "build" / "cpp" / "mvmocap-bench-fusion"


def ensure_native() -> Path:
    if not NATIVE.exists():
        subprocess.run(["cmake", "-S", str(ROOT), "-B", str(NATIVE.parent), "-G", "Ninja",
                        "-DCMAKE_BUILD_TYPE=Release", "-DMVMOCAP_BUILD_BENCH=ON"], check=True,
                       stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", str(NATIVE.parent), "--target", "mvmocap-bench-fusion"], check=True,
                   stdout=subprocess.DEVNULL)
    return NATIVE


def make_input(frames: int, sensors: int, seed: int):
    """A walking person, three noisy views, some joints Inferred or lost, one sensor with long shins."""
    rng = np.random.default_rng(seed)
    cycle = poses.walking(300)  # repeat one gait cycle set instead of recomputing FK per frame
    truth = cycle[np.arange(frames) % len(cycle)]
    positions = truth[:, None] + rng.normal(0, 0.02, size=(frames, sensors, 25, 3))
    states = np.full((frames, sensors, 25), 2, dtype=np.uint8)
    states[rng.random(states.shape) < 0.1] = 1
    states[rng.random(states.shape) < 0.02] = 0
    positions[:, -1, 18:20] += [0.0, -0.08, 0.0]
    return positions, states


def time_native(positions, states, profile, method: str, repeats: int) -> list[float]:
    with tempfile.TemporaryDirectory() as tmp:
        data, prof = Path(tmp) / "input.bin", Path(tmp) / "profile.json"
        with open(data, "wb") as f:
            np.array(positions.shape[:3], dtype=np.int32).tofile(f)
            np.ascontiguousarray(positions).tofile(f)
            np.ascontiguousarray(states).tofile(f)
        profile.save(str(prof))
        result = subprocess.run([str(ensure_native()), str(data), str(prof), method, str(repeats)],
                                check=True, capture_output=True, text=True)
    return json.loads(result.stdout)["seconds"]


def timed_once(call) -> tuple[float, object]:
    t0 = time.perf_counter()
    result = call()
    return time.perf_counter() - t0, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="Example: .venv/bin/python bench/fusion.py --frames 100000 --methods state,physical")
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--sensors", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--methods", default="state,physical",
                        help="comma-separated, of average, state, bone_length, physical")
    args = parser.parse_args()
    methods = [m.strip() for m in args.methods.split(",")]
    for m in methods:
        if m not in ("average", "state", "bone_length", "physical"):
            parser.error(f"--methods: {m!r} has no NumPy reference (average, state, bone_length, physical)")

    model = mm.kinect_v2()
    positions, states = make_input(args.frames, args.sensors, seed=1)
    profile = mm.BodyProfile.measure(poses.walking(60), np.full((60, 25), 2), model)
    data_cache = reference._ModelData(model)
    print(f"fuse_batch: {args.frames} frames x {args.sensors} sensors x 25 joints, {args.repeats} rounds (each "
          f"implementation once a round), medians; one thread each ({os.cpu_count()} cores on this machine)")
    print(f"{'method':<12}{'implementation':<34}{'median s':>10}{'skeletons/s':>14}{'vs NumPy':>10}")
    for method in methods:
        fuser = mm.Fuser(model, profile, method)
        every = ["positions", "states", "weights", "confidence"]
        reused = fuser.fuse_batch(positions, states, outputs=["positions"])
        calls = {
            "Python, every output": lambda: fuser.fuse_batch(positions, states, outputs=every),
            "Python, positions and states": lambda: fuser.fuse_batch(positions, states),
            "Python, positions into out=": lambda: fuser.fuse_batch(positions, states, outputs=["positions"], out=reused),
            "NumPy vectorised": lambda: reference.fuse_batch(model, profile, method, positions, states, data=data_cache),
        }
        # Round by round, each implementation once, so that they all see the machine as it is then;
        # the ratio to NumPy is taken in each round, and its median reported.
        seconds = {"C++ core (native)": [], **{name: [] for name in calls}}
        for _ in range(args.repeats):
            seconds["C++ core (native)"] += time_native(positions, states, profile, method, 1)
            for name, call in calls.items():
                spent, result = timed_once(call)
                seconds[name].append(spent)
        agree = float(np.nanmax(np.abs(reused.positions - result[0])))
        numpy_s = seconds["NumPy vectorised"]
        for name, secs in seconds.items():
            ratio = statistics.median(n / s for n, s in zip(numpy_s, secs))
            med = statistics.median(secs)
            print(f"{method:<12}{name:<34}{med:>10.3f}{args.frames / med:>14,.0f}{ratio:>9.1f}x")
        print(f"{method:<12}max |ours - NumPy| = {agree:.1e} m")
    # The floor: one pass of NumPy over the same input (every position and state read once).
    read = statistics.median(timed_once(lambda: (positions.sum(), states.sum()))[0] for _ in range(args.repeats))
    print(f"memory: one NumPy read of the {(positions.nbytes + states.nbytes) / 1e6:.0f} MB input takes "
          f"{read * 1e3:.1f} ms (median of {args.repeats})")
    print("targets: state through Python (positions into out=) >= 10x NumPy; physical through Python >= 800,000/s;"
          " physical native >= 1,000,000/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
