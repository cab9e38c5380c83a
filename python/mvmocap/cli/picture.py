"""mvmocap picture: chosen frames of a recording drawn into a PNG."""

from __future__ import annotations

from mvmocap.viz.picture import frames_png

from .common import add_command, existing


def add_to(sub) -> None:
    p = add_command(sub, "picture", help="a PNG of chosen frames of a recording: every sensor's view and the fused skeleton",
                    description="Draws fused frames of a recording side by side (matplotlib, for reports): each "
                                "sensor's view of the person in the world frame in its own colour (grouped by "
                                "capture time as the server does), the fused skeleton in black, the sensors' "
                                "positions and view directions from the rig. Solid bones: Tracked; faint: Inferred.",
                    example="mvmocap picture mvmocap-demo/demo.rec --rig mvmocap-demo/rig.json --frames 0 60 -1 "
                            "--out frames.png")
    p.add_argument("recording", help="a recording with sensor and fused frames")
    p.add_argument("--rig", required=True, help="the recording's rig")
    p.add_argument("--frames", type=int, nargs="+", default=[0, -1], help="fused frame indices (negative: from the end)")
    p.add_argument("--out", required=True, help="the PNG to write")
    p.set_defaults(run=run)


def run(args) -> int:

    existing(recording=args.recording, rig=args.rig)
    drawn = frames_png(args.recording, args.rig, args.frames, args.out)
    print(f"wrote {args.out}: " + "; ".join(f"fused frame {k} with sensors {', '.join(map(str, s)) or 'none'}"
                                            for k, s in drawn.items()))
    return 0
