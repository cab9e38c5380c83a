"""mvmocap demo: the whole system on a bundled motion capture clip."""

from __future__ import annotations

import json
import sys

from mvmocap.workflows import demo

from .common import add_command


def add_to(sub) -> None:
    p = add_command(sub, "demo", help="the whole system on a bundled mocap clip: virtual sensors, calibration, server, comparison",
                    description="Builds a scene of virtual Kinect v2 sensors around a CMU motion capture clip (a "
                                "table hides the legs from one of them), measures the body profile from the "
                                "standing start, calibrates the sensors from their skeletons and refines them by ICP on simulated "
                                "depth views of the room (the paper's two steps), starts the native "
                                "server, streams the sensors to it over UDP on 127.0.0.1, and compares every "
                                "fusion method and each sensor alone with the truth. Writes the rig, the profile, "
                                "the recording, the plots and result.json into --out.",
                    example="mvmocap demo --sensors 4 --seed 2 --out demo-out")
    p.add_argument("--clip", help="a CMU BVH clip (default: the bundled walk, cmu_131_01)")
    p.add_argument("--sensors", type=int, default=3, help="virtual sensors")
    p.add_argument("--seed", type=int, default=0, help="for the sensors' noise, failures and clocks")
    p.add_argument("--out", default="mvmocap-demo", help="output folder")
    p.add_argument("--speed", type=float, default=1.0, help="streaming speed, x real time")
    p.add_argument("--frames", type=int, help="use only the clip's first N frames (30 Hz)")
    p.add_argument("--profile-from", choices=["still", "one", "all"], default="still",
                   help="measure the profile from every sensor's frames in which the person stands still, pooled; "
                        "'one': from the standing start as sensor 0 sees it (the paper's way); 'all': from the "
                        "standing start as every sensor sees it, pooled")
    p.add_argument("--timing", choices=["free", "lockstep"], default="free",
                   help="the virtual sensors capture on their own clocks (a random phase each; the default) or all "
                        "at the clip's frame instants")
    p.add_argument("--no-clouds", dest="clouds", action="store_false",
                   help="calibrate from the skeletons alone (no simulated depth views, no ICP)")
    p.add_argument("--json", action="store_true", help="print one JSON object (the table goes to stderr)")
    p.set_defaults(run=run)


def run(args) -> int:

    result = demo.run(args.clip, args.sensors, args.seed, args.out, quiet=args.json, speed=args.speed,
                      frames=args.frames, profile_from=args.profile_from, timing=args.timing,
                      clouds=args.clouds)
    if args.json:
        demo.print_table(result, sys.stderr)
        print(json.dumps({k: result[k] for k in ("methods", "frames", "runtime_s", "calibration", "outputs")}, indent=2))
    else:
        demo.print_table(result)
    return 0
