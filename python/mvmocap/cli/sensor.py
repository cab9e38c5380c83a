"""mvmocap sensor: the native sensor-PC program (mvmocap-sensor), as it is."""

from __future__ import annotations

import os
import subprocess
import sys

from mvmocap.net.programs import native_binary

WRAPPER_HELP = """
`mvmocap sensor` runs this program with the same options; example:
  mvmocap sensor --source k4a --device 0 --to 192.168.1.10:9750 --sensor-id 1 --keys key1.txt
"""


def add_to(sub) -> None:
    p = sub.add_parser("sensor", add_help=False,
                       help="run the sensor-PC program (mvmocap-sensor): an Azure Kinect body tracker (Femto: untested) "
                            "to the server",
                       description="Runs mvmocap-sensor with the options given; `mvmocap sensor --help` lists them.")
    p.add_argument("sensor_args", nargs="...")
    p.set_defaults(run=lambda args: run_with(args.sensor_args))


def run_with(argv: list[str]) -> int:

    binary = native_binary("mvmocap-sensor")
    if {"-h", "--help", "--version"} & set(argv):
        sys.stdout.flush()
        code = subprocess.run([binary, *argv], check=False).returncode
        if code == 0 and "--version" not in argv:
            print(WRAPPER_HELP)
        return code
    # Replaced by the native program: signals reach it and its exit codes (documented) are the command's.
    os.execv(binary, [binary, *argv])
    return 0  # not reached
