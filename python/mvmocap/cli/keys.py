"""mvmocap keys: a key file of random per-sensor keys for signed datagrams."""

from __future__ import annotations

from pathlib import Path

import mvmocap as mm

from .common import add_command


def add_to(sub) -> None:
    p = add_command(sub, "keys", help="make a key file of random per-sensor keys for authenticated datagrams",
                    description="Writes a key file (one line '<sensor id> <key as hex>', mode 0600) with a new "
                                "random HMAC-SHA256 key for each sensor. Give the same file to `mvmocap-server "
                                "--keys` and each sensor PC its own line (mm.SensorClient(..., key=...), "
                                "`mvmocap replay --keys`).",
                    example="mvmocap keys --sensors 0 1 2 --out keys.txt")
    p.add_argument("--sensors", type=int, nargs="+", required=True, help="sensor ids")
    p.add_argument("--out", required=True, help="the key file to write")
    p.add_argument("--bytes", type=int, default=32, help="key size (16..64)")
    p.add_argument("--force", action="store_true", help="replace an existing key file")
    p.set_defaults(run=run)


def run(args) -> int:
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ValueError(f"--out: {out} exists (its keys would be lost); --force replaces it")
    if len(set(args.sensors)) != len(args.sensors):
        raise ValueError("--sensors: a sensor id is given twice")
    mm.write_key_file(str(out), {s: mm.generate_key(args.bytes) for s in args.sensors})
    print(f"wrote {len(args.sensors)} keys to {out} (mode 0600; keep it secret)")
    return 0
