"""mvmocap calibrate: a sensor's pose in the rig, from point clouds (and picked pairs) or skeletons."""

from __future__ import annotations

import json
import sys

import numpy as np

import mvmocap as mm
from mvmocap.calibration.clouds import calibrate_clouds
from mvmocap.calibration.rig_clouds import RIG_MAX_DISTANCE_M, RIG_VOXEL_M, rig_icp_options
from mvmocap.calibration.rig_file import update_rig
from mvmocap.workflows.calibrate import calibrate_rig, parse_cloud_arguments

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
                                "repeats. With --clouds (each sensor's depth cloud), the skeleton fit is the initial "
                                "guess of ICP between every overlapping pair of clouds, and one pose graph (the "
                                "pairs weighted by their information, the skeleton guess by its uncertainty, the "
                                "floor) gives the whole rig; a sensor ICP would move beyond the guess's "
                                "uncertainty, or whose cloud overlaps too little, keeps its skeleton pose. Without "
                                "clouds, each sensor's expected error is reported. The rig file is written once, "
                                "at the end, and records how each sensor was calibrated. "
                                "Reports the residuals and the fitness and warns when the result looks wrong; "
                                "refuses when ICP cannot be trusted.",
                    example="mvmocap calibrate --reference-cloud s0.pcd --sensor-cloud s1.pcd --pairs pairs.json "
                            "--sensor-id 1 --out rig.json\n"
                            "mvmocap calibrate --skeletons S001C001P001R001A001.skeleton "
                            "S001C002P001R001A001.skeleton S001C003P001R001A001.skeleton --out rig.json\n"
                            "mvmocap calibrate --skeletons s0.rec s1.rec s2.rec --clouds 0=s0.pcd 1=s1.pcd 2=s2.pcd "
                            "--out rig.json")
    p.add_argument("--reference-cloud", help="the reference sensor's cloud (.pcd/.ply)")
    p.add_argument("--sensor-cloud", help="the other sensor's cloud")
    p.add_argument("--pairs", help="picked corresponding points (JSON or CSV, see docs/calibration.md)")
    p.add_argument("--skeletons", nargs="+", metavar="RECORDING",
                   help="skeleton recordings (.rec, .skeleton, .csv, Azure Kinect .json) of two sensors or more, "
                        "one take or several, the reference's first")
    p.add_argument("--clouds", nargs="+", metavar="ID=FILE",
                   help="with --skeletons: each sensor's depth cloud (.pcd/.ply, Kinect camera space; from "
                        "mvmocap-sensor --capture-cloud, mvmocap capture or a file), the reference's among them")
    p.add_argument("--reference-id", type=int, help="clouds: the reference sensor's id (default 0)")
    p.add_argument("--sensor-id", type=int, help="clouds: the calibrated sensor's id (default 1)")
    p.add_argument("--method", default="point_to_plane", choices=["point_to_plane", "point_to_point"])
    p.add_argument("--voxel-size", type=float, help=f"metres (default {ICP.voxel_size}; with --clouds "
                   f"{RIG_VOXEL_M})")
    p.add_argument("--max-distance", type=float, help="coarsest correspondence distance, metres (default "
                   f"{ICP.max_correspondence_distance}; with --clouds {RIG_MAX_DISTANCE_M})")
    p.add_argument("--min-fitness", type=float, default=ICP.min_fitness, help="refuse below this fitness")
    p.add_argument("--inlier-threshold", type=float, default=SKELETONS.inlier_threshold,
                   help="skeletons: RANSAC threshold, metres")
    p.add_argument("--min-overlap", type=float, help="--clouds: the least overlap of a pair to register it "
                   "(fraction of the smaller cloud's 10 cm cells; default 0.05)")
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
                              method=args.method,
                              voxel_size=ICP.voxel_size if args.voxel_size is None else args.voxel_size,
                              max_correspondence_distance=ICP.max_correspondence_distance if args.max_distance is None
                              else args.max_distance, min_fitness=args.min_fitness)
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
    if args.reference_cloud or args.sensor_cloud or args.pairs:
        raise CliError("--skeletons: give the sensors' clouds as --clouds ID=FILE ... (not --reference-cloud, "
                       "--sensor-cloud or --pairs)")
    if args.floor and not args.clouds:
        raise CliError("--floor: needs the reference sensor's cloud (--clouds ID=FILE)")
    try:
        clouds = parse_cloud_arguments(args.clouds)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    given = {"voxel_size": args.voxel_size, "max_correspondence_distance": args.max_distance}
    icp = rig_icp_options(method=args.method, min_fitness=args.min_fitness,
                          **{k: v for k, v in given.items() if v is not None})
    result = calibrate_rig(args.skeletons, clouds or None, out=args.out, floor=args.floor,
                           inlier_threshold=args.inlier_threshold, icp_options=icp, min_overlap=args.min_overlap)
    guess = result.skeletons
    rig = result.rig
    report = {**guess.report, "rig": args.out, "world": rig.world, "warnings": result.warnings}
    if result.refinement:
        report["clouds"] = result.refinement.report
    if guess.models:
        report["models"] = {str(s): m for s, m in guess.models.items()}
    t_world_ref = rig.poses[guess.reference]
    for sensor, row in report["sensors"].items():
        if int(sensor) not in rig.poses:
            continue
        t = t_world_ref.inverse() @ rig.poses[int(sensor)]
        row.update(rotation_deg=float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1)))),
                   translation_m=t.translation.tolist())
    if args.json:
        print(json.dumps(report, indent=2, default=float))
        return 0
    for sensor, row in guess.report["sensors"].items():
        if "rms_m" not in row:
            continue
        offsets = ", ".join(f"{o:+.1f}" for o in row["time_offset_ms"])
        t = guess.poses[int(sensor)]
        rotated = float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))
        print(f"sensor {sensor} in sensor {guess.reference}'s frame: rotated {rotated:.1f} deg, moved "
              f"{np.linalg.norm(t.translation):.3f} m from skeletons ({row['takes']} "
              f"take{'s' if row['takes'] > 1 else ''}, {row['used']} of {row['correspondences']} joint "
              f"correspondences agreeing, RMS {row['rms_m'] * 100:.1f} cm, its joints a median "
              f"{row['median_distance_m'] * 100:.1f} cm from the reference's; time offset {offsets} ms); expected "
              f"error {row['expected_error_m'] * 100:.1f} cm, {row['expected_error_deg']:.1f} deg")
    worst = sorted(guess.report["per_joint_median_mm"].items(), key=lambda kv: -kv[1])[:3]
    print("joints farthest apart (median): " + ", ".join(f"{name} {mm:.0f} mm" for name, mm in worst))
    if result.refinement:
        for sensor, row in result.refinement.report["sensors"].items():
            print(_cloud_line(sensor, row))
    if guess.models:
        print("sensor models (fitted on the joints they share; the rig names each): " +
              ", ".join(f"{s} {m}" for s, m in guess.models.items()))
    print(f"rig written to {args.out} (world: {rig.world})")
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0


def _cloud_line(sensor: str, row: dict) -> str:
    head = f"sensor {sensor} by ICP: "
    quality = (f"overlap {row['overlap']:.0%}, fitness {row['fitness']:.2f}, RMSE {row['rmse_m'] * 1000:.1f} mm"
               if row.get("fitness") is not None else
               (f"overlap {row['overlap']:.0%}" if "overlap" in row else "no cloud"))
    if row["status"] == "reference":
        return head + f"the reference ({quality})"
    if row["status"] == "refined":
        return head + (f"moved {row['moved_m'] * 100:.1f} cm and {row['moved_deg']:.2f} deg from the skeleton "
                       f"guess ({quality}; +-{row['sigma_m'] * 1000:.1f} mm, {row['sigma_deg']:.3f} deg)")
    return head + f"refused, keeps its skeleton pose: {row.get('reason', '')} ({quality})"
