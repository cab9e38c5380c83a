"""mvmocap calibrate: a sensor's pose in the rig, from point clouds (and picked pairs) or skeletons."""

from __future__ import annotations

import json
import sys

import numpy as np

import mvmocap as mm
from mvmocap import calibrate

from .common import CliError, add_command

ICP = mm.IcpOptions()  # the library's defaults
SKELETONS = mm.SkeletonCalibrationOptions()


def add_to(sub) -> None:
    p = add_command(sub, "calibrate", help="a sensor's pose in the rig: point clouds (+ picked pairs) refined by ICP, or skeletons",
                    description="Puts a sensor into the rig file (created if missing): from its cloud and the "
                                "reference sensor's, starting from hand-picked point pairs when given, refined by "
                                "PCL ICP; or, with --skeletons, from two recordings of the same person seen by both. "
                                "Reports the residuals and the fitness and warns when the result looks wrong; "
                                "refuses when ICP cannot be trusted.",
                    example="mvmocap calibrate --reference-cloud s0.pcd --sensor-cloud s1.pcd --pairs pairs.json "
                            "--sensor-id 1 --out rig.json\n"
                            "mvmocap calibrate --skeletons s0.rec s1.rec --sensor-id 1 --out rig.json")
    p.add_argument("--reference-cloud", help="the reference sensor's cloud (.pcd/.ply)")
    p.add_argument("--sensor-cloud", help="the other sensor's cloud")
    p.add_argument("--pairs", help="picked corresponding points (JSON or CSV, see docs/calibration.md)")
    p.add_argument("--skeletons", nargs="+", metavar="RECORDING",
                   help="two skeleton recordings (.rec/.skeleton/.csv): the reference sensor's, then the other's")
    p.add_argument("--reference-id", type=int, default=0, help="the reference sensor's id")
    p.add_argument("--sensor-id", type=int, default=1, help="the calibrated sensor's id")
    p.add_argument("--method", default="point_to_plane", choices=["point_to_plane", "point_to_point"])
    p.add_argument("--voxel-size", type=float, default=ICP.voxel_size, help="metres")
    p.add_argument("--max-distance", type=float, default=ICP.max_correspondence_distance,
                   help="coarsest correspondence distance, metres")
    p.add_argument("--min-fitness", type=float, default=ICP.min_fitness, help="refuse below this fitness")
    p.add_argument("--inlier-threshold", type=float, default=SKELETONS.inlier_threshold,
                   help="skeletons: RANSAC threshold, metres")
    p.add_argument("--floor", action="store_true", help="floor-aligned world (Y up, origin on the floor)")
    p.add_argument("--out", required=True, help="the rig file to write or update")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(run=run)


def run(args) -> int:
    if args.skeletons:
        if len(args.skeletons) != 2:
            raise CliError("--skeletons takes two recordings: the reference sensor's and the other's")
        result = calibrate.calibrate_skeleton_recordings(*args.skeletons, inlier_threshold=args.inlier_threshold)
    else:
        if not (args.reference_cloud and args.sensor_cloud):
            raise CliError("give --reference-cloud and --sensor-cloud (point clouds), or --skeletons A B")
        result = calibrate.calibrate_clouds(args.reference_cloud, args.sensor_cloud, args.pairs, args.floor,
                                            method=args.method, voxel_size=args.voxel_size,
                                            max_correspondence_distance=args.max_distance, min_fitness=args.min_fitness)
    t = result.T_reference_sensor
    rig = calibrate.update_rig(args.out, args.reference_id, args.sensor_id, t, result.floor_world)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))
    report = {"reference": args.reference_id, "sensor": args.sensor_id, **result.report, "rig": args.out,
              "world": rig.world, "rotation_deg": angle, "translation_m": t.translation.tolist(),
              "warnings": result.warnings}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    quality = (f"fitness {report['fitness']:.2f}, inlier RMSE {report['rmse_m'] * 1000:.1f} mm" if "fitness" in report
               else f"{report['used']} of {report['correspondences']} joint correspondences, "
                    f"RMS {report['rms_m'] * 100:.1f} cm")
    print(f"sensor {args.sensor_id} in sensor {args.reference_id}'s frame: rotated {angle:.1f} deg, "
          f"moved {np.linalg.norm(t.translation):.3f} m ({quality})")
    print(f"rig written to {args.out} (world: {rig.world})")
    for w in result.warnings:
        print(f"warning: the calibration looks wrong: {w}", file=sys.stderr)
    return 0
