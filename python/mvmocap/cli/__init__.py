"""The `mvmocap` command line: one module per command, each parsing its arguments and handing off
to the library (`mvmocap COMMAND --help`)."""

from __future__ import annotations

import argparse
import sys

import mvmocap as mm
from mvmocap._extras import MissingExtra

from . import (batch, calibrate, capture, demo, evaluate, export, fuse, keys, picture, profile, replay, sensor,
               serve, stats, view)
from .common import CliError

COMMANDS = (demo, fuse, profile, calibrate, capture, serve, sensor, replay, keys, evaluate, export, view, picture,
            batch, stats)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mvmocap",
        description="Multi-view motion capture: fuse several depth sensors' skeletons joint by joint.",
        epilog="Example: mvmocap fuse   (fuses the bundled sample scene with every method)")
    parser.add_argument("--version", action="version", version=f"mvmocap {mm.__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_to(sub)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["serve"]:  # everything after it, --help included, is the server's
        try:
            return serve.run_with(argv[1:])
        except (CliError, ValueError, OSError, RuntimeError, MissingExtra) as exc:
            print(f"mvmocap serve: error: {exc}", file=sys.stderr)
            return 2
    if argv[:1] == ["sensor"]:  # likewise the sensor program's
        try:
            return sensor.run_with(argv[1:])
        except OSError as exc:
            print(f"mvmocap sensor: error: {exc}", file=sys.stderr)
            return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print(f"mvmocap {args.command}: interrupted", file=sys.stderr)
        return 130
    except (CliError, ValueError, OSError, RuntimeError, MissingExtra) as exc:
        if args.debug:
            raise
        print(f"mvmocap {args.command}: error: {exc}", file=sys.stderr)
        return 2
