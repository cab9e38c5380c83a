"""mvmocap view: a recording, or a running server live, in Rerun."""

from __future__ import annotations

import os

import mvmocap as mm
from mvmocap import _progress
from mvmocap.viz import viewer

from .common import CliError, add_command, existing


def add_to(sub) -> None:
    p = add_command(sub, "view", help="a recording or a running server in Rerun: every sensor's view and the fused skeletons",
                    description="Shows a recording, or live what a running server sends (--listen), in Rerun "
                                "(the 'viewer' extra: pip install 'mvmocap[viewer]'): each sensor's view in the "
                                "world frame in its own colour (joint size by tracking state), the fused skeletons "
                                "(joint colour by fused confidence, red to green), the sensors' poses and view "
                                "directions from the rig; time lines `time` and `frame` for play, pause and scrub. "
                                "Opens Rerun's native viewer where there is a display; --save writes an .rrd (open "
                                "it with `rerun FILE`); --web serves Rerun's web viewer. Live: start the server with "
                                "--output udp://HOST:PORT (fused frames) and, for the sensors' views, --raw-output "
                                "udp://HOST:PORT, both to the address given to --listen.",
                    example="mvmocap view mvmocap-demo/demo.rec --rig mvmocap-demo/rig.json --save demo.rrd\n"
                            "mvmocap-server --rig rig.json --output udp://127.0.0.1:9760 --raw-output udp://127.0.0.1:9760 &\n"
                            "mvmocap view --listen 127.0.0.1:9760 --rig rig.json --web")
    p.add_argument("recording", nargs="?", help="a recording with sensor and fused frames")
    p.add_argument("--listen", metavar="HOST:PORT", help="live: receive a running server's --output/--raw-output here")
    p.add_argument("--rig", help="the rig (needed for a recording; live, without it sensors' frames are the world)")
    p.add_argument("--save", metavar="OUT.rrd", help="write a Rerun recording file")
    p.add_argument("--web", action="store_true", help="serve Rerun's web viewer until Ctrl-C")
    p.add_argument("--frames", type=int, help="live: stop after this many fused frames")
    p.add_argument("--seconds", type=float, help="live: stop after this long")
    p.add_argument("--port", type=int, default=9090, help="the web viewer's HTTP port")
    p.add_argument("--grpc-port", type=int, default=9876, help="the port the web viewer gets the data from")
    p.set_defaults(run=run)


def run(args) -> int:

    live = args.listen is not None
    if live == (args.recording is not None):
        raise CliError("give a RECORDING to view, or --listen HOST:PORT for a running server's stream, not both")
    if not live and not args.rig:
        raise CliError("--rig: a recording is viewed with its rig (the one its server ran with)")
    if not live and (args.frames is not None or args.seconds is not None):
        raise CliError("--frames and --seconds are for --listen (a recording is logged whole)")
    existing(recording=args.recording, rig=args.rig)
    sock = viewer.listen_socket(args.listen) if live else None
    spawn = not args.save and not args.web
    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CliError("no display for Rerun's viewer: say --save OUT.rrd (open it later with `rerun OUT.rrd`) or "
                       "--web (a viewer in the browser)")
    if args.save and not live:
        count = viewer.save_rrd(args.recording, args.rig, args.save,
                                progress=_progress.bar("writing the .rrd", unit="frames"))
        print(f"wrote {args.save}: {count} fused frames (open it with: rerun {args.save})")
        if not args.web:
            return 0
    rig = mm.Rig.load(args.rig) if args.rig else None
    counts = viewer.show(args.recording, rig, sock=sock, save=args.save if live else None, web=args.web,
                         spawn=spawn, frames=args.frames, seconds=args.seconds, port=args.port,
                         grpc_port=args.grpc_port, listen=args.listen)
    if counts is None:  # a recording, served
        return 0
    print(f"{counts['fused']} fused frames, {counts['sensor']} sensor frames"
          + "".join(f", {v} {k.replace('_', ' ')}" for k, v in counts.items() if k in ("bad", "unknown_sensor") and v)
          + (f"; wrote {args.save}" if args.save else ""))
    return 0
