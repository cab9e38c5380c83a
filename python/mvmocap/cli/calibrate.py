"""mvmocap calibrate: a sensor's pose in the rig, from point clouds (and picked pairs) or skeletons."""

from __future__ import annotations

import json
import sys

import numpy as np

import mvmocap as mm
from mvmocap.calibration.clouds import calibrate_clouds
from mvmocap.calibration.rig_file import update_rig
from mvmocap.workflows.calibrate import calibrate_skeleton_rig

from .common import CliError, add_command

ICP = mm.IcpOptions()  # the library's defaults
SKELETONS = mm.SkeletonCalibrationOptions()


def add_to(sub) -> None:
    p = add_command(sub, "calibrate", help="a sensor's pose in the rig: point clouds (+ picked pairs) refined by ICP, or skeletons",
                    description="Puts a sensor into the rig file (created if missing): from its cloud and the "
                                "reference sensor's, starting from hand-picked point pairs when given, refined by "
                                "PCL ICP. Or, with --skeletons, every sensor of recordings of one person seen by "
                                "them at once, into the first sensor's frame, jointly, with each sensor's time "
                                "offset found and removed; each sensor's id is its file's (an NTU camera number, a "
                                "recording's sensor ids), as mvmocap replay numbers them. Several takes of one rig "
                                "are pooled: NTU files by their sample name, other files a take until a sensor "
                                "repeats. "
                                "Reports the residuals and the fitness and warns when the result looks wrong; "
                                "refuses when ICP cannot be trusted.",
                    example="mvmocap calibrate --reference-cloud s0.pcd --sensor-cloud s1.pcd --pairs pairs.json "
                            "--sensor-id 1 --out rig.json\n"
                            "mvmocap calibrate --skeletons S001C001P001R001A001.skeleton "
                            "S001C002P001R001A001.skeleton S001C003P001R001A001.skeleton --out rig.json")
    p.add_argument("--reference-cloud", help="the reference sensor's cloud (.pcd/.ply)")
    p.add_argument("--sensor-cloud", help="the other sensor's cloud")
    p.add_argument("--pairs", help="picked corresponding points (JSON or CSV, see docs/calibration.md)")
    p.add_argument("--skeletons", nargs="+", metavar="RECORDING",
                   help="skeleton recordings (.rec, .skeleton, .csv, Azure Kinect .json) of two sensors or more, "
                        "one take or several, the reference's first")
    p.add_argument("--reference-id", type=int, help="clouds: the reference sensor's id (default 0)")
    p.add_argument("--sensor-id", type=int, help="clouds: the calibrated sensor's id (default 1)")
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
        return run_skeletons(args)
    if not (args.reference_cloud and args.sensor_cloud):
        raise CliError("give --reference-cloud and --sensor-cloud (point clouds), or --skeletons A B [C ...]")
    reference = 0 if args.reference_id is None else args.reference_id
    sensor = 1 if args.sensor_id is None else args.sensor_id
    result = calibrate_clouds(args.reference_cloud, args.sensor_cloud, args.pairs, args.floor,
                                        method=args.method, voxel_size=args.voxel_size,
                                        max_correspondence_distance=args.max_distance, min_fitness=args.min_fitness)
    t = result.T_reference_sensor
    rig = update_rig(args.out, reference, sensor, t, result.floor_world)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))
    report = {"reference": reference, "sensor": sensor, **result.report, "rig": args.out,
              "world": rig.world, "rotation_deg": angle, "translation_m": t.translation.tolist(),
              "warnings": result.warnings}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"sensor {sensor} in sensor {reference}'s frame: rotated {angle:.1f} deg, "
          f"moved {np.linalg.norm(t.translation):.3f} m (fitness {report['fitness']:.2f}, inlier RMSE "
          f"{report['rmse_m'] * 1000:.1f} mm)")
    print(f"rig written to {args.out} (world: {rig.world})")
    for w in result.warnings:
        print(f"warning: the calibration looks wrong: {w}", file=sys.stderr)
    return 0


def run_skeletons(args) -> int:
    if args.reference_id is not None or args.sensor_id is not None:
        raise CliError("--skeletons: each sensor's id comes from its file (as mvmocap replay numbers them); "
                       "--reference-id and --sensor-id are for clouds")
    if args.floor or args.reference_cloud or args.sensor_cloud or args.pairs:
        raise CliError("--skeletons: calibrates from skeletons alone (no clouds, pairs or --floor)")
    result = calibrate_skeleton_rig(args.skeletons, inlier_threshold=args.inlier_threshold)
    for sensor, t in result.poses.items():
        if sensor != result.reference:
            rig = update_rig(args.out, result.reference, sensor, t, models=result.models)
    report = {**result.report, "rig": args.out, "world": rig.world, "warnings": result.warnings}
    if result.models:
        report["models"] = {str(s): m for s, m in result.models.items()}
    for sensor, row in report["sensors"].items():
        t = result.poses[int(sensor)]
        row.update(rotation_deg=float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1)))),
                   translation_m=t.translation.tolist())
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for sensor, row in report["sensors"].items():
        offsets = ", ".join(f"{o:+.1f}" for o in row["time_offset_ms"])
        print(f"sensor {sensor} in sensor {result.reference}'s frame: rotated {row['rotation_deg']:.1f} deg, moved "
              f"{np.linalg.norm(row['translation_m']):.3f} m ({row['takes']} take{'s' if row['takes'] > 1 else ''}, "
              f"{row['used']} of {row['correspondences']} joint correspondences agreeing, RMS "
              f"{row['rms_m'] * 100:.1f} cm, its joints a median {row['median_distance_m'] * 100:.1f} cm from the "
              f"reference's; time offset {offsets} ms)")
    worst = sorted(report["per_joint_median_mm"].items(), key=lambda kv: -kv[1])[:3]
    print("joints farthest apart (median): " + ", ".join(f"{name} {mm:.0f} mm" for name, mm in worst))
    if result.models:
        print("sensor models (fitted on the joints they share; the rig names each): " +
              ", ".join(f"{s} {m}" for s, m in result.models.items()))
    print(f"rig written to {args.out} (world: {rig.world})")
    for w in result.warnings:
        print(f"warning: the calibration looks wrong: {w}", file=sys.stderr)
    return 0
