"""mvmocap fuse: every fusion method on a scene, compared."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap._fileio import atomic_path
from mvmocap.analysis import evaluate

from .common import SCENE_FORMAT, CliError, add_command, bundled_scene, load_scene, model_of, print_rows, scene_profile


def add_to(sub) -> None:
    p = add_command(sub, "fuse", help="fuse a recorded multi-sensor scene with each method and compare them",
                    description=f"Fuses every frame of {SCENE_FORMAT}; prints, per method, MPJPE against the truth "
                                "and the bone-length error against the profile.",
                    example="mvmocap fuse --methods state,physical --json")
    p.add_argument("scene", nargs="?", help="scene .npz (default: the bundled sample scene)")
    p.add_argument("--methods", default="all", help="comma-separated fusion methods, or 'all'")
    p.add_argument("--profile", help="body profile JSON (default: measured from the scene's standing phase)")
    p.add_argument("--rigid", action="store_true", help="also each method with bone-consistent output (the "
                                                        "profile's bone lengths kept), as '<method> rigid' rows")
    p.add_argument("--save", metavar="FILE.npz", help="write the fused skeletons here")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args) -> int:
    path = Path(args.scene) if args.scene else bundled_scene()
    scene = load_scene(path)
    model = model_of(scene)
    methods = mm.methods() if args.methods == "all" else [m.strip() for m in args.methods.split(",")]
    for m in methods:
        if m not in mm.methods():
            raise CliError(f"--methods: unknown method '{m}' (known: {', '.join(mm.methods())})")
    fused, skipped = {}, {}
    rows = evaluate.compare_methods(scene["positions"].astype(np.float64), scene["states"], model,
                                    scene_profile(scene, model, args.profile), truth=scene.get("truth"),
                                    methods=methods, sensor_positions=scene.get("sensor_positions"),
                                    single_sensors=False, fused=fused, skipped=skipped, rigid=args.rigid)
    for method, why in skipped.items():
        print(f"skipping {method}: {path.name} gives {why}" + (" (give --profile)" if "profile" in why else ""),
              file=sys.stderr)
    report = {"scene": str(path) if args.scene else "bundled sample scene", "frames": int(scene["positions"].shape[0]),
              "sensors": int(scene["positions"].shape[1]), "methods": rows}
    if args.save:

        save = args.save if args.save.endswith(".npz") else args.save + ".npz"  # as numpy names it
        with atomic_path(save) as tmp:
            np.savez_compressed(tmp, **{f"fused_{m.replace(' ', '_')}": p for m, p in fused.items()})
        report["saved"] = save
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print_rows(f"{report['scene']}: {report['frames']} frames x {report['sensors']} sensors", rows,
               [("mpjpe_mm", "MPJPE mm"), ("leg_bone_error_mm", "leg bone err mm"),
                ("bone_error_mm", "all bones err mm"), ("tracked_fraction", "tracked")], first=16)
    if "saved" in report:
        print(f"fused skeletons written to {report['saved']}")
    return 0
