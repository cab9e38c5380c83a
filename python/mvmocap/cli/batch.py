"""mvmocap batch: a whole data set re-fused with every method and measured, on Dask."""

from __future__ import annotations

import sys

from mvmocap import _progress
from mvmocap.workflows import batch

from .common import CliError, add_command, print_rows


def add_to(sub) -> None:
    p = add_command(sub, "batch", help="re-fuse and measure a whole data set (NTU RGB+D, or recordings) on Dask",
                    description="Fuses every sample under INPUT with each method and measures it without ground "
                                "truth (leg bone spread, distance to the Tracked views, joints fused, the views' "
                                "disagreement). Layout 'ntu': NTU RGB+D .skeleton files, a sample being the cameras "
                                "of one performance, each setup calibrated once from many of its samples; "
                                "'recordings': our .rec files, each with its rig (and profile) beside it, or else its "
                                "folder calibrated from its recordings' skeletons and, where the folder holds the "
                                "sensors' depth clouds (cloud-<sensor id>.pcd or .ply), from skeletons and clouds. "
                                "Writes "
                                "per sample an .npz and a .json, the rigs, a Parquet summary partitioned by setup, "
                                "report.md and measures.png into --out. Runs again where it stopped: samples already "
                                "done are skipped. Workers of a --scheduler need this mvmocap installed and INPUT "
                                "and --out at the same paths.",
                    example="mvmocap batch nturgbd_skeletons/ --out fused/ --method state physical robust\n"
                            "mvmocap batch recordings/ --layout recordings --out refused/ --scheduler "
                            "tcp://10.0.0.5:8786")
    p.add_argument("input", help="the data set's folder (searched recursively)")
    p.add_argument("--out", required=True, help="output folder (created; an earlier batch's outputs are reused)")
    p.add_argument("--layout", choices=("ntu", "recordings"), default="ntu", help="how INPUT is organised")
    p.add_argument("--method", nargs="+", metavar="M", help="fusion methods (default: all)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="worker processes of a local Dask cluster (default: the cores; "
                                                   "0: in this process, without Dask)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler to run on")
    p.add_argument("--calibrate-per", choices=("setup", "take"), default="setup",
                   help="calibrate each setup once from many samples, or each sample from itself "
                        "(recordings: those without a rig beside them)")
    p.add_argument("--calibration-samples", type=int, default=20, help="samples pooled per setup's calibration")
    p.add_argument("--limit", type=int, help="the first N samples only")
    p.add_argument("--retry-failed", action="store_true", help="fuse again the samples an earlier run recorded "
                                                             "as failed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args) -> int:

    if args.calibration_samples < 1:
        raise CliError("--calibration-samples: at least 1")
    table = batch.run(args.input, args.out, layout=args.layout, methods=args.method, workers=args.workers,
                      scheduler=args.scheduler, calibrate_per=args.calibrate_per, limit=args.limit,
                      retry_failed=args.retry_failed, calibration_samples=args.calibration_samples,
                      progress=_progress.bar("fusing", args.quiet, "samples"),
                      log=lambda line: print(line, file=sys.stderr))
    ok = table[table["status"] == "ok"]
    methods = args.method or [c[: -len("_leg_spread_mm")] for c in table.columns
                              if c.endswith("_leg_spread_mm") and not c.startswith("views")]
    rows = {"single views": {"leg": ok["views_leg_spread_mm"].median()}}
    for m in methods:
        rows[m] = {"leg": ok[f"{m}_leg_spread_mm"].median(), "dist": ok[f"{m}_distance_to_views_mm"].median(),
                   "cov": ok[f"{m}_coverage"].median()}
    print_rows(f"{len(table)} samples: {len(ok)} fused, {len(table) - len(ok)} failed (medians over the fused)",
               {k: {c: v for c, v in r.items() if v == v} for k, r in rows.items()},
               [("leg", "leg spread mm"), ("dist", "to views mm"), ("cov", "joints fused")], digits=2, first=14)
    for r in table[table["status"] == "failed"].itertuples():
        print(f"failed: {r.sample}: {r.reason}")
    print(f"outputs: {args.out}/summary (Parquet), {args.out}/report.md, {args.out}/samples/, {args.out}/rigs/")
    return 0 if len(ok) else 1
