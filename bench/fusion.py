"""Fusion throughput: fuse_batch on 100,000 frames x 3 sensors x 25 joints, method 'physical'.

Side by side in one run, on identical input: the C++ core alone (native benchmark binary), the
same core through Python (mvmocap.Fuser.fuse_batch), and a straightforward vectorised NumPy
implementation of the same method (mvmocap.reference). Prints medians of the repeats and ratios.

Run: .venv/bin/python bench/fusion.py [--frames 100000] [--repeats 5]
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
from mvmocap import reference, synthetic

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
    cycle = synthetic.walking(300)  # repeat one gait cycle set instead of recomputing FK per frame
    truth = cycle[np.arange(frames) % len(cycle)]
    positions = truth[:, None] + rng.normal(0, 0.02, size=(frames, sensors, 25, 3))
    states = np.full((frames, sensors, 25), 2, dtype=np.uint8)
    states[rng.random(states.shape) < 0.1] = 1
    states[rng.random(states.shape) < 0.02] = 0
    positions[:, -1, 18:20] += [0.0, -0.08, 0.0]
    return positions, states


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Example: .venv/bin/python bench/fusion.py --frames 100000 --sensors 3")
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--sensors", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--method", default="physical", choices=["average", "state", "bone_length", "physical"])
    args = parser.parse_args()

    model = mm.kinect_v2()
    positions, states = make_input(args.frames, args.sensors, seed=1)
    profile = mm.BodyProfile.measure(synthetic.walking(60), np.full((60, 25), 2), model)
    fuser = mm.Fuser(model, profile, args.method)

    with tempfile.TemporaryDirectory() as tmp:
        data, prof = Path(tmp) / "input.bin", Path(tmp) / "profile.json"
        with open(data, "wb") as f:
            np.array(positions.shape[:3], dtype=np.int32).tofile(f)
            np.ascontiguousarray(positions).tofile(f)
            np.ascontiguousarray(states).tofile(f)
        profile.save(str(prof))
        native = ensure_native()
        result = subprocess.run([str(native), str(data), str(prof), args.method, str(args.repeats)],
                                check=True, capture_output=True, text=True)
        native_seconds = json.loads(result.stdout)["seconds"]

    py_seconds, np_seconds = [], []
    data_cache = reference._ModelData(model)
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        ours = fuser.fuse_batch(positions, states)
        py_seconds.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = reference.fuse_batch(model, profile, args.method, positions, states, data=data_cache)
        np_seconds.append(time.perf_counter() - t0)
    agree = float(np.nanmax(np.abs(ours.positions - ref[0])))

    rows = [("C++ core (native)", native_seconds), ("C++ through Python", py_seconds), ("NumPy vectorised", np_seconds)]
    numpy_rate = args.frames / statistics.median(np_seconds)
    print(f"fuse_batch, method '{args.method}': {args.frames} frames x {args.sensors} sensors x 25 joints, "
          f"{args.repeats} repeats, median; max |ours - NumPy| = {agree:.1e} m")
    print(f"{'implementation':<22}{'median s':>10}{'skeletons/s':>14}{'vs NumPy':>10}")
    for name, secs in rows:
        med = statistics.median(secs)
        print(f"{name:<22}{med:>10.3f}{args.frames / med:>14,.0f}{args.frames / med / numpy_rate:>9.1f}x")
    print(f"(one thread each; {os.cpu_count()} cores on this machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
