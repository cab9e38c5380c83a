"""The whole rig from skeletons and depth clouds (mvmocap.calibrate_rig) on simulated scenes, against
the truth: each sensor's error from its skeletons and after ICP and the pose graph, and the time.

A scene is mvmocap demo's (a CMU walk, the sensors' skeleton errors fitted to real Kinect v2 takes,
a table hiding the legs from one sensor) with every sensor's depth view of the room
(mvmocap.depthsim: noise, flying pixels, the person in view), each cloud randomly thinned to
--points points, written as skeleton and .pcd files and calibrated through the files, as a user
would. --sensors 4 --arc 270 puts four sensors on a full circle: two pairs facing each other across
the person, which share little but the floor and the person.

--room furnished adds a lab's fittings to the demo's room (FURNISHED: a door frame, a radiator, a
bookcase, a whiteboard, a desk, a window sill, a chair, a ceiling beam, a lamp).

With --bias-per-m (a depth reading of z reported as z (1 + b): time-of-flight reads long, more so
far away) and --multipath-m (extra depth at concave room corners, fading over 30 cm), it measures
how much of either systematic error the rig inherits (mvmocap.depthsim.DepthErrors).

Run: .venv/bin/python bench/rig_clouds.py [--sensors 4] [--arc 270] [--points 60000] [--seeds 3]
     [--bias-per-m 0.005] [--multipath-m 0.01] [--room furnished]
Targets: every sensor within 1 cm and 0.5 deg of the truth; a 4-sensor rig from 60 k-point clouds
in under 60 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.io.ntu import write_ntu_skeleton
from mvmocap.io.tracks import SkeletonTrack
from mvmocap.sim import mocap
from mvmocap.workflows import demo


#: What a lab's walls carry besides the demo's furniture (`--room furnished`): a door frame, a
#: radiator, a bookcase, a whiteboard and a desk, a window sill, a chair, a ceiling beam and a lamp;
#: each against a wall or the ceiling, none between a sensor of the full circle and the person.
FURNISHED = [
    ((-3.0, 0.0, 0.40), (-2.92, 2.1, 0.50)), ((-3.0, 0.0, 1.40), (-2.92, 2.1, 1.50)),  # door frame
    ((-3.0, 2.0, 0.40), (-2.92, 2.1, 1.50)),
    ((-1.0, 0.15, 2.90), (0.2, 0.75, 3.0)),     # radiator
    ((0.8, 0.0, 2.65), (1.6, 1.8, 3.0)),        # bookcase
    ((2.97, 0.9, -0.8), (3.0, 2.1, 0.8)),       # whiteboard
    ((2.3, 0.0, 0.3), (3.0, 0.75, 1.6)),        # desk
    ((0.5, 0.9, -3.0), (2.0, 0.95, -2.8)),      # window sill
    ((-2.8, 0.0, 2.0), (-2.4, 0.9, 2.4)),       # chair
    ((-0.2, 2.8, -3.0), (0.2, 3.0, 3.0)),       # ceiling beam
    ((-1.5, 2.9, -0.5), (-1.0, 3.0, 0.5)),      # lamp
]


def views(truth, rig, table, seed: int, room: str, depth_errors=None) -> dict:
    """Every sensor's depth view: the demo's room, or with `room` "furnished" also `FURNISHED`."""
    if room == "demo":
        return demo.depth_views(truth, rig, table, seed, errors=depth_errors)
    furniture = [mm.depthsim.Box(table.lo, table.hi), *DEMO_FURNITURE,
                 *(mm.depthsim.Box(lo, hi) for lo, hi in FURNISHED)]
    person = mm.depthsim.person_capsules(truth[0])
    rng = np.random.default_rng(seed + 7919)
    return {s.sensor_id: mm.depthsim.view_points(mm.depthsim.Room(furniture=furniture), s.pose, rng, person=person,
                                                 depth_range=(0.5, 8.0), errors=depth_errors) for s in rig}


#: The demo's furniture along the walls (`mvmocap.workflows.demo.depth_views`), besides its table.
DEMO_FURNITURE = [mm.depthsim.Box(lo, hi) for lo, hi in [
    ((2.2, 0.0, -2.9), (2.9, 2.0, -1.9)), ((-1.5, 0.0, -2.95), (-0.3, 1.1, -2.6)),
    ((1.2, 0.0, 1.9), (1.5, 3.0, 2.2)), ((-2.9, 0.0, -2.5), (-2.1, 0.8, -0.9))]]


def write_scene(folder: Path, sensors: int, arc: float, seed: int, points: int, depth_errors=None, room: str = "demo"):
    """The scene's skeleton files (NTU layout, the camera number the sensor id) and clouds; returns
    (skeleton paths, {sensor: cloud path}, {sensor: true T_reference_sensor})."""
    truth, rig, table, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), sensors, seed, timing="lockstep",
                                                  arc_deg=arc)
    files = []
    for o in outputs:
        track = SkeletonTrack(np.round(np.arange(len(o.states)) * 1e6 / demo.FPS).astype(np.int64),
                              np.where(o.sent, 0, -1)[:, None], np.nan_to_num(o.positions)[:, None],
                              np.where(o.sent[:, None], o.states, 0)[:, None].astype(np.uint8), o.sensor.sensor_id)
        files.append(folder / f"S900C{o.sensor.sensor_id:03d}P001R001A001.skeleton")
        write_ntu_skeleton(files[-1], track)
    rng = np.random.default_rng(seed)
    clouds = {}
    for s, view in views(truth, rig, table, seed, room, depth_errors).items():
        keep = rng.choice(len(view), size=min(points, len(view)), replace=False) if points else slice(None)
        clouds[s] = folder / f"s{s}.pcd"
        mm.write_point_cloud(clouds[s], view[keep])
    return files, clouds, {s.sensor_id: rig[0].pose.inverse() @ s.pose for s in rig}


def errors(truth, pose) -> tuple[float, float]:
    e = truth.inverse() @ pose
    return (float(np.linalg.norm(e.translation)),
            float(np.degrees(np.arccos(np.clip((np.trace(e.rotation) - 1) / 2, -1, 1)))))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sensors", type=int, default=4)
    parser.add_argument("--arc", type=float, default=270.0, help="degrees (270 with 4 sensors: a full circle)")
    parser.add_argument("--points", type=int, default=60000, help="points per cloud (0: the whole 512 x 424 view)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--bias-per-m", type=float, default=0.0, help="systematic depth error, metres per metre")
    parser.add_argument("--multipath-m", type=float, default=0.0, help="extra depth at concave corners, metres")
    parser.add_argument("--room", choices=("demo", "furnished"), default="demo",
                        help="the demo's room, or with a lab's fittings on its walls and ceiling (FURNISHED)")
    args = parser.parse_args()
    depth_errors = mm.depthsim.DepthErrors(bias_per_m=args.bias_per_m, multipath_m=args.multipath_m)
    print(f"{args.sensors} sensors on a {args.arc:.0f} deg arc, {args.room} room, {args.points or 'all'} points per "
          "cloud, depth bias "
          f"{args.bias_per_m * 1000:.1f} mm/m, multipath {args.multipath_m * 1000:.0f} mm; error of each sensor against "
          "the truth: from skeletons -> after ICP and the pose graph")
    worst_m, worst_deg, times = 0.0, 0.0, []
    for seed in range(args.seeds):
        with tempfile.TemporaryDirectory() as tmp:
            files, clouds, truth = write_scene(Path(tmp), args.sensors, args.arc, seed, args.points, depth_errors,
                                               args.room)
            started = time.perf_counter()
            result = mm.calibrate_rig(files, clouds, out=Path(tmp) / "rig.json")
            times.append(time.perf_counter() - started)
        cells = []
        for s in sorted(truth)[1:]:
            before = errors(truth[s], result.skeletons.poses[s])
            after = errors(truth[s], result.rig.poses[s])
            status = result.refinement.report["sensors"][str(s)]["status"]
            worst_m, worst_deg = max(worst_m, after[0]), max(worst_deg, after[1])
            cells.append(f"{s}: {before[0] * 100:.1f} cm {before[1]:.2f} deg -> {after[0] * 100:.2f} cm "
                         f"{after[1]:.3f} deg{'' if status == 'refined' else ' (' + status + ')'}")
        pairs = [p for p in result.refinement.report["pairs"] if p["status"] == "registered"]
        print(f"seed {seed}: {times[-1]:.1f} s, {len(pairs)} pairs registered; " + "; ".join(cells))
    print(f"worst sensor after ICP: {worst_m * 100:.2f} cm, {worst_deg:.3f} deg (target 1 cm, 0.5 deg); "
          f"time per rig: median {np.median(times):.1f} s, worst {max(times):.1f} s (target 60 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
