"""mvmocap replay: recorded skeletons streamed to a server, one client per sensor."""

from __future__ import annotations

import sys

import mvmocap as mm
from mvmocap import _progress
from mvmocap.net.replay import load_tracks, replay
from mvmocap.net.sensor import parse_endpoint

from .common import add_command


def add_to(sub) -> None:
    p = add_command(sub, "replay", help="stream recorded skeletons to a server as one client per sensor",
                    description="Streams skeleton files to a server in real time (or scaled by --speed), one UDP "
                                "client per sensor: mvmocap recordings (.rec; every sensor in it), NTU RGB+D "
                                ".skeleton files (one sensor each, numbered by their camera Cxxx), CSV "
                                "(sensor_id,timestamp_us,body_id, then <joint>_x,_y,_z,_state per joint) and the "
                                "Azure Kinect Body Tracking offline processor's .json (32 joints, one sensor each, "
                                "numbered by its place in the list; the server needs --model azure_kinect).",
                    example="mvmocap replay S001C001P001R001A001.skeleton S001C002P001R001A001.skeleton "
                            "--to 127.0.0.1:9750")
    p.add_argument("files", nargs="+", help="recordings, .skeleton, .csv or Azure Kinect .json files")
    p.add_argument("--to", default="127.0.0.1:9750", help="the server, HOST:PORT")
    p.add_argument("--speed", type=float, default=1.0, help="x real time")
    p.add_argument("--loop", type=int, default=1, help="play it this many times")
    p.add_argument("--keep-timestamps", action="store_true", help="send the recorded timestamps, not this clock's")
    p.add_argument("--model", default="kinect_v2", help="skeleton model of CSV files (name or JSON file)")
    p.add_argument("--keys", help="key file (mvmocap keys): sign each sensor's datagrams with its key")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args) -> int:

    host, port = parse_endpoint(args.to, "--to")
    tracks = load_tracks(args.files, mm.SkeletonModel.named(args.model))
    frames = sum(len(t.times_us) for t in tracks)
    duration = max(float(t.times_us[-1] - t.times_us[0]) for t in tracks) / 1e6 / args.speed * args.loop
    print(f"replaying {len(tracks)} sensors ({', '.join(str(t.sensor_id) for t in tracks)}), {frames} frames, "
          f"to {host}:{port} at {args.speed:g}x: about {duration:.1f} s", file=sys.stderr)
    keys = mm.read_key_file(args.keys) if args.keys else None
    sent = replay(tracks, host, port, speed=args.speed, loops=args.loop, keep_timestamps=args.keep_timestamps,
                  progress=_progress.bar("replaying", args.quiet, "datagrams"), keys=keys)
    print(f"sent {sent} datagrams")
    return 0
