"""ICP on a full-resolution synthetic view pair: ours (PCL inside) against Open3D's registration_icp.

Two virtual Kinect v2 views (512 x 424 = 217,088 points each, every pixel a reading: depth up to
8 m, as the sensor reports) of a furnished room (mvmocap.sim.depth), with depth noise that grows
with distance; the initial guess is the true pose off by 10 degrees and 10 cm. Both get the same
clouds and the same guess; Open3D (an optional benchmark dependency: pip install open3d) runs
point-to-plane on the full clouds (its normals, 20 neighbours, timed with it) and, for a like-for-
like row, on the same 1 cm voxel grid. Prints median seconds over the repeats, the ratio, and the
error of each result against the ground truth.

Run: .venv/bin/python bench/icp.py [--repeats 3] [--noise | --no-noise]
Target: our time / Open3D time <= 1.0 at equal or better error.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

import mvmocap as mm
from mvmocap.sim import depth as depthsim


def rotation_about(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    th = np.radians(deg)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k


def errors(truth, estimate):
    e = truth.inverse() @ estimate
    angle = float(np.degrees(np.arccos(np.clip((np.trace(e.rotation) - 1) / 2, -1, 1))))
    return angle, float(np.linalg.norm(e.translation) * 1000)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Example: .venv/bin/python bench/icp.py --repeats 3")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True, help="depth noise")
    args = parser.parse_args()
    room = depthsim.default_room()
    ta = depthsim.look_at((-1.0, 1.8, 2.5), (1.5, 0.5, -2.0))
    tb = depthsim.look_at((1.5, 1.7, 2.5), (1.8, 0.6, -2.2))
    rng = np.random.default_rng(0)
    a = depthsim.view_points(room, ta, rng, noise=args.noise, depth_range=(0.3, 8.0))
    b = depthsim.view_points(room, tb, rng, noise=args.noise, depth_range=(0.3, 8.0))
    truth = ta.inverse() @ tb
    init = truth @ mm.Transform(rotation_about((1, 2, 0.5), 10.0), [0.06, -0.05, 0.06])
    print(f"view pair: {len(b):,} and {len(a):,} points, initial error {errors(truth, init)[0]:.1f} deg "
          f"{errors(truth, init)[1]:.0f} mm, noise {'on' if args.noise else 'off'}, {args.repeats} repeats")

    rows = []
    times, result = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        result = mm.icp(b, a, init=init)
        times.append(time.perf_counter() - t0)
    rows.append(("mvmocap.icp point-to-plane", statistics.median(times), *errors(truth, result.T_target_source),
                 result.fitness))
    try:
        import open3d as o3d
    except ImportError:
        print("open3d is not installed (pip install open3d): only our row")
        o3d = None
    if o3d is not None:
        reg = o3d.pipelines.registration
        for label, voxel in (("Open3D full clouds", 0.0), ("Open3D on a 1 cm grid", 0.01)):
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b))
                tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))
                if voxel:
                    src, tgt = src.voxel_down_sample(voxel), tgt.voxel_down_sample(voxel)
                tgt.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(20))
                r = reg.registration_icp(src, tgt, 0.1, init.matrix, reg.TransformationEstimationPointToPlane(),
                                         reg.ICPConvergenceCriteria(max_iteration=50))
                times.append(time.perf_counter() - t0)
            rows.append((label + " point-to-plane", statistics.median(times),
                         *errors(truth, mm.Transform(r.transformation)), r.fitness))
    print(f"{'':<40}{'median s':>9}{'vs Open3D':>10}{'err deg':>9}{'err mm':>8}{'fitness':>9}")
    reference = rows[1][1] if len(rows) > 1 else None
    for name, secs, deg, mm_, fit in rows:
        ratio = f"{secs / reference:>9.2f}x" if reference else f"{'-':>10}"
        print(f"{name:<40}{secs:>9.2f}{ratio}{deg:>9.3f}{mm_:>8.1f}{fit:>9.2f}")
    print("(ratio: time / Open3D's on the full clouds; fitness: each tool's own at its final distance)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
