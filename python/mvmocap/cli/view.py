"""mvmocap view: a recording, or a running server live, in Rerun."""

from __future__ import annotations

import contextlib
import os
import time

import mvmocap as mm
from mvmocap import progress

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
    from mvmocap import viewer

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
                                progress=progress.bar("writing the .rrd", unit="frames"))
        print(f"wrote {args.save}: {count} fused frames (open it with: rerun {args.save})")
        if not args.web:
            return 0
    from mvmocap.extras import require
    from mvmocap.fileio import atomic_path

    rr = require("rerun", "mvmocap view")

    rig = mm.Rig.load(args.rig) if args.rig else None
    stream = rr.RecordingStream("mvmocap")
    with atomic_path(args.save) if live and args.save else contextlib.nullcontext() as tmp:
        sinks = []
        if live and args.save:
            sinks.append(rr.FileSink(str(tmp)))
        if args.web:  # only on this machine: the viewer shows what the sensors see
            server = rr.GrpcServerSink("127.0.0.1", args.grpc_port)
            sinks.append(server)
            grpc = server.uri
            rr.serve_web_viewer(web_port=args.port, open_browser=False, connect_to=grpc)
            from urllib.parse import quote

            where = f"http://127.0.0.1:{args.port}/?url={quote(grpc, safe='')}"
        if spawn:
            rr.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if sinks:
            stream.set_sinks(*sinks)
        if not live:
            count = viewer.log_recording(args.recording, rig, recording=stream,
                                         progress=progress.bar("logging", unit="frames"))
            stream.flush()
            print(f"serving {count} fused frames: open {where} ; Ctrl-C stops" if args.web
                  else f"{count} fused frames sent to the viewer", flush=True)
            try:
                while args.web:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
            return 0
        print(f"listening on {args.listen} for a server's --output (fused) and --raw-output (sensors)"
              + (f"; open {where}" if args.web else "") + (f"; writing {args.save}" if args.save else "")
              + "; Ctrl-C stops", flush=True)
        try:
            counts = viewer.log_live(sock, rig, recording=stream, frames=args.frames, seconds=args.seconds)
        finally:
            sock.close()
        stream.flush()
        if live and args.save:
            stream.disconnect()
    print(f"{counts['fused']} fused frames, {counts['sensor']} sensor frames"
          + "".join(f", {v} {k.replace('_', ' ')}" for k, v in counts.items() if k in ("bad", "unknown_sensor") and v)
          + (f"; wrote {args.save}" if args.save else ""))
    return 0
