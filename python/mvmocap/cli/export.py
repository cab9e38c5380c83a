"""mvmocap export: a recording's fused motion as CSV, TRC, C3D or BVH."""

from __future__ import annotations

from pathlib import Path

import mvmocap as mm
from mvmocap.io.export import export

from .common import CliError, add_command, existing

FORMATS = ("csv", "trc", "c3d", "bvh")


def add_to(sub) -> None:
    p = add_command(sub, "export", help="write a recording's fused motion as CSV, TRC (OpenSim), C3D or BVH",
                    description="One person's fused frames of a recording (mvmocap-server --record) as a file for "
                                "other tools: csv (frame, time_s, per joint x y z state confidence; metres), trc "
                                "(OpenSim markers, mm, Y up), c3d (virtual markers at the joints, mm, Z up) or bvh "
                                "(an animated skeleton, cm, Y up, bone lengths from --profile or the recording's "
                                "medians). Written whole or not at all.",
                    example="mvmocap export mvmocap-demo/demo.rec --format trc --out walk.trc")
    p.add_argument("recording", help="a recording with fused frames")
    p.add_argument("--format", choices=FORMATS, help="default: from the --out extension")
    p.add_argument("--profile", help="body profile JSON: the BVH skeleton's bone lengths")
    p.add_argument("--out", required=True, help="the file to write")
    p.add_argument("--body", type=int, help="the fused body (track) id; default: the one in the most frames")
    p.set_defaults(run=run)


def run(args) -> int:

    existing(recording=args.recording, profile=args.profile)
    fmt = args.format or Path(args.out).suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise CliError(f"--out {args.out}: give --format, or a name ending in .csv, .trc, .c3d or .bvh")
    profile = mm.BodyProfile.load(args.profile, mm.kinect_v2()) if args.profile else None
    track = export(Path(args.recording), fmt, args.out, body_id=args.body, profile=profile)
    print(f"wrote {args.out}: body {track.body_id}, {track.frames} frames at {track.rate_hz:.1f} Hz ({fmt})")
    return 0
