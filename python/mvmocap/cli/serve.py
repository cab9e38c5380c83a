"""mvmocap serve: the native server (mvmocap-server), optionally relayed to LSL and OSC."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from mvmocap.net.programs import server_binary
from mvmocap.net.sensor import parse_endpoint
from mvmocap.net.server import Server
from mvmocap.net.streams import LslOutlet, OscSender, relay

from .common import CliError

STREAM_HELP = """
mvmocap serve adds (relayed by this Python process, which then runs the server as a child):
  --lsl NAME                the fused skeleton as a Lab Streaming Layer outlet NAME (pylsl)
  --osc HOST:PORT           the fused skeleton as OSC messages to HOST:PORT (python-osc)
                            (channel layout and addresses: docs/protocol.md, "Live streams")
example:
  mvmocap serve --rig rig.json --method physical --profile me.json --lsl mvmocap --osc 127.0.0.1:9000
"""


def add_to(sub) -> None:
    p = sub.add_parser("serve", add_help=False, help="run the native fusion server (mvmocap-server) with these options",
                       description="Runs mvmocap-server with the options given; `mvmocap serve --help` lists them.")
    p.add_argument("server_args", nargs="...")
    p.set_defaults(run=lambda args: run_with(args.server_args))


def take_stream_flags(argv: list[str]) -> tuple[list[str], str | None, str | None]:
    """(the server's flags, --lsl's NAME, --osc's HOST:PORT)."""
    rest, lsl, osc = [], None, None
    i = 0
    while i < len(argv):
        flag = argv[i]
        name, eq, value = flag.partition("=")
        if name in ("--lsl", "--osc"):
            if not eq:
                if i + 1 >= len(argv) or argv[i + 1].startswith("--"):
                    raise CliError(f"{name} needs a value")
                value = argv[i + 1]
                i += 1
            if name == "--lsl":
                lsl = value
            else:
                osc = value
        else:
            rest.append(flag)
        i += 1
    return rest, lsl, osc


def run_with(argv: list[str]) -> int:

    rest, lsl, osc = take_stream_flags(list(argv))
    binary = server_binary()
    if "-h" in rest or "--help" in rest:
        subprocess.run([binary, "--help"], check=False)
        print(STREAM_HELP)
        return 0
    if lsl is None and osc is None:
        os.execv(binary, [binary, *rest])  # the native server as it is
    outlets = []
    if lsl is not None:
        outlets.append(LslOutlet(lsl))
    if osc is not None:
        outlets.append(OscSender(*parse_endpoint(osc, "--osc")))
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))  # stop the child too
    server = Server(listen="0.0.0.0:9750", binary=True, extra=rest, echo=True, start=False)
    server.start()
    what = ", ".join(([f"LSL outlet '{lsl}'"] if lsl is not None else []) + ([f"OSC to {osc}"] if osc else []))
    print(f"mvmocap serve: relaying the fused frames to {what}; Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        while server.running:  # frames() ends after 0.5 s without one
            relay(server.frames(timeout=0.5), outlets)
    except KeyboardInterrupt:
        pass
    finally:
        code = server.stop()
        server.close()
    return code
