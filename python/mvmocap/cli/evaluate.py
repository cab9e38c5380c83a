"""mvmocap evaluate: fusion measured against ground truth (a scene) or without it (a recording)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.analysis import evaluate
from mvmocap.net.replay import load_tracks

from .common import CliError, add_command, existing, load_scene, model_of, print_rows, scene_profile

#: Skeleton files evaluated sensor by sensor (mvmocap.net.replay.load_tracks reads them).
SKELETON_FILES = (".skeleton", ".csv", ".json")
COLUMNS = ("mpjpe_mm", "leg_bone_error_mm", "bone_error_mm", "leg_bone_spread_mm", "jitter_mm_s2", "tracked_fraction",
           "frames")


def add_to(sub) -> None:
    p = add_command(sub, "evaluate", help="measure fusion against ground truth (a scene) or without it (a recording)",
                    description="A scene (.npz, as for `mvmocap fuse`): every fusion method and each sensor alone "
                                "against its truth: MPJPE, leg and all-bone length error against the profile, "
                                "jitter. A recording (.rec): no ground truth, so the fused body's and each "
                                "sensor's bone lengths against --profile (mean error and spread over time) and jitter. "
                                "Skeleton files (NTU .skeleton, CSV, the Azure Kinect offline processor's .json): "
                                "each sensor's the same way.",
                    example="mvmocap evaluate mvmocap-demo/demo.rec --profile mvmocap-demo/profile.json --json")
    p.add_argument("source", help="a scene .npz, a recording or a skeleton file")
    p.add_argument("--profile", help="body profile JSON (a scene's standing phase otherwise)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate, for the jitter")
    p.add_argument("--rig", help="a recording's rig: also the cross-sensor disagreement (mm) of the sensors' "
                                 "views of the fused person")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args) -> int:
    existing(source=args.source, profile=args.profile, rig=args.rig)
    path = Path(args.source)
    if path.suffix.lower() == ".npz":  # a scene: every method and each sensor against the truth
        scene = load_scene(path)
        model = model_of(scene)
        rows = evaluate.compare_methods(scene["positions"].astype(np.float64), scene["states"], model,
                                        scene_profile(scene, model, args.profile), truth=scene.get("truth"),
                                        fps=args.fps, sensor_positions=scene.get("sensor_positions"))
        report = {"ground_truth": "truth" in scene, "methods": rows}
    elif path.suffix.lower() in SKELETON_FILES:  # each sensor alone against the profile
        if not args.profile:
            raise CliError(f"evaluating {path.suffix} skeletons needs --profile FILE (there is no ground truth in them)")
        report = evaluate.tracks_report(load_tracks([path]), mm.BodyProfile.load(args.profile), args.fps)
    else:  # a recording: no ground truth; bone lengths against the profile, fused and per sensor
        if not args.profile:
            raise CliError("evaluating a recording needs --profile FILE (there is no ground truth in it)")
        rec = mm.read_recording(path)
        if rec.damage:
            print(f"warning: {path}: {rec.damage}; evaluating the {len(rec.frames)} whole records", file=sys.stderr)
        if not rec.frames:
            raise CliError(f"{path}: the recording holds no frames")
        report = evaluate.recording_report(rec, mm.BodyProfile.load(args.profile), args.fps,
                                           mm.Rig.load(args.rig) if args.rig else None)
    report = {"source": str(path), **report}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print_rows(f"{report['source']}: " + ("against the ground truth" if report["ground_truth"] else "no ground truth"),
               report["methods"], [(k, k) for k in COLUMNS], width=20, first=14, digits=2, corner="")
    if "disagreement_mm" in report:
        print(f"cross-sensor disagreement (sensors {', '.join(map(str, report['disagreement_sensors']))}): "
              f"{report['disagreement_mm']:.1f} mm")
    return 0
