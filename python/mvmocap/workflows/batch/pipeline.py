"""The batch's steps: the samples listed, the ones done before skipped, the setups calibrated, the
samples fused (one task each), the summary and report written."""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np

from ... import _core
from ..._extras import require
from ..._fileio import atomic_path, write_text_atomic
from ...fusion.takes import fuse_sample
from . import executors, report
from .samples import Sample, find_samples, read_tracks
from .setups import CALIBRATE_PER, calibrate_sample, calibrate_setup, rig_is_whole, rig_path

__all__ = ["process_sample", "run"]


def run(input, out, layout: str = "ntu", methods=None, client=None, workers: int | None = None,
        scheduler: str | None = None, calibrate_per: str = "setup", limit: int | None = None,
        retry_failed: bool = False, calibration_samples: int = 20,
        progress: Callable[[int, int, str], None] | None = None, log: Callable[[str], None] | None = None):
    """Fuses every sample under `input` with every method and measures it; writes the outputs into
    `out` (see `mvmocap.workflows.batch`) and returns the summary table (pandas), a row a sample.

    Where: `client` (a ``distributed.Client`` of your own), else `scheduler` (an address such as
    ``tcp://host:8786``), else a LocalCluster of `workers` processes (default: the cores);
    ``workers=0``: in this process, without Dask. Workers must see `input` and `out` at the same
    paths and have this mvmocap installed. `limit`: the first N samples only. The table's
    ``attrs`` say how many samples were fused now and how long each phase took (``seconds``:
    calibration, samples, summary)."""
    methods = _checked(methods, calibrate_per, workers, limit)
    log = log or (lambda _: None)
    out = Path(out)
    started = time.perf_counter()
    samples, by_setup = _listed(input, layout, limit)
    rows, todo = _done_before(samples, out, methods, retry_failed)
    log(f"{len(samples)} samples in {len(by_setup)} setups: {len(rows)} done before, {len(todo)} to fuse")
    per_setup = calibrate_per == "setup"
    executor, close = executors.start(client, workers, scheduler)
    try:
        t0 = time.perf_counter()
        failed_setups = _calibrate_setups(executor, todo, by_setup, out, calibration_samples, log) if per_setup else {}
        t1 = time.perf_counter()
        lost = _fuse_samples(executor, todo, rows, out, methods, per_setup, calibrate_per, failed_setups, progress)
        t2 = time.perf_counter()
    finally:
        close()
    t3 = time.perf_counter()
    counts = {"samples": len(samples), "done_before": len(samples) - len(todo), "fused_now": len(todo)}
    table = _summarise(samples, rows, out, methods, counts | {"lost": lost}, started)
    seconds = {"calibration": t1 - t0, "samples": t2 - t1, "summary": time.perf_counter() - t3}
    table.attrs.update(seconds=seconds, fused_now=counts["fused_now"], done_before=counts["done_before"])
    return table


def _checked(methods, calibrate_per: str, workers: int | None, limit: int | None) -> list[str]:
    """The methods to fuse with (default: all), once the arguments are checked."""
    methods = list(_core.methods()) if methods is None else list(methods)
    for m in methods:
        if m not in _core.methods():
            raise ValueError(f"method: unknown method {m!r} (known: {', '.join(_core.methods())})")
    if calibrate_per not in CALIBRATE_PER:
        raise ValueError(f"calibrate_per: 'setup' or 'take', not {calibrate_per!r}")
    if workers is not None and workers < 0:
        raise ValueError("workers: 0 (in process) or more")
    if limit is not None and limit < 1:
        raise ValueError("limit: at least 1")
    for module in ("pandas", "pyarrow"):
        require(module, "mvmocap batch")
    return methods


def _listed(input, layout: str, limit: int | None) -> tuple[list[Sample], dict[str, list[Sample]]]:
    """The samples to process (the first `limit`) and every sample by setup (a setup is calibrated
    from all of its samples, also those beyond the limit)."""
    samples = find_samples(input, layout)
    if not samples:
        raise ValueError(f"input: no {'.skeleton' if layout == 'ntu' else '.rec'} files under {input}")
    by_setup: dict[str, list[Sample]] = {}
    for s in samples:
        by_setup.setdefault(s.setup, []).append(s)
    return (samples[:limit] if limit else samples), by_setup


def _done_before(samples: list[Sample], out: Path, methods, retry_failed: bool) -> tuple[dict, list[Sample]]:
    """The rows of the samples whose outputs are there and whole, and the samples still to fuse."""
    out.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(out)
    rows, todo = {}, []
    for s in samples:
        row = _done_row(s, out, methods, retry_failed)
        if row is None:
            todo.append(s)
        else:
            rows[s.name] = row
    return rows, todo


def _calibrate_setups(executor, todo: list[Sample], by_setup: dict, out: Path, calibration_samples: int,
                      log) -> dict[str, str]:
    """Calibrates every setup that a sample to fuse needs and that has no whole rig yet, one task a
    setup. Returns the setups that failed, with why."""
    setups = sorted({s.setup for s in todo
                     if not s.problem and s.rig is None and not rig_is_whole(rig_path(out, s.setup))})
    calls = [(calibrate_setup, (setup, by_setup[setup], str(out), calibration_samples)) for setup in setups]
    failed = {}
    for args, fit, exc in executor.map_unordered(calls):
        if exc is not None:
            failed[args[0]] = f"setup {args[0]}: calibration failed: {exc}"
        else:
            fitted = [c for c, v in fit["cameras"].items() if "rms_m" in v]
            refined = [c for c, v in fit.get("clouds", {}).get("sensors", {}).items() if v.get("status") == "refined"]
            how = f"skeletons and clouds (refined by ICP: {', '.join(refined) or 'none'})" if "clouds" in fit else \
                "skeletons"
            log(f"{args[0]}: rig from {len(fit['samples'])} samples' {how}, cameras {', '.join(fitted) or 'none'} "
                f"into {fit['reference']}'s frame")
    return failed


def _fuse_samples(executor, todo: list[Sample], rows: dict, out: Path, methods, per_setup: bool, calibrate_per: str,
                  failed_setups: dict, progress) -> dict[str, str]:
    """Fuses the samples, one task each, their rows into `rows`. Returns the samples lost with their
    task (not their own fault, so tried again next time), with why."""
    calls = []
    for s in todo:
        if s.setup in failed_setups:
            s.problem = failed_setups[s.setup]
        rig = s.rig or (str(rig_path(out, s.setup)) if per_setup else None)
        calls.append((process_sample, (s, str(out), methods, rig, calibrate_per)))

    def written(args):
        try:
            return json.loads(args[0].output(out).with_suffix(".json").read_text())
        except (OSError, ValueError):
            return None

    lost: dict[str, str] = {}
    done = failed = 0
    t0 = time.perf_counter()
    for args, row, exc in executor.map_unordered(calls, written):
        sample = args[0]
        if exc is not None:
            row = _row_base(sample) | {"status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
            lost[sample.name] = row["reason"]
        rows[sample.name] = row
        done += 1
        failed += row["status"] == "failed"
        if progress:
            rate = done / max(time.perf_counter() - t0, 1e-9)
            progress(done, len(calls), f"{failed} failed, {rate:.1f} samples/s")
    return lost


def _summarise(samples: list[Sample], rows: dict, out: Path, methods, info: dict, started: float):
    """The summary table of the samples in their order, written with the report."""
    _remove_leftovers(out)  # a worker lost during this run may have left one too
    table = report.table([rows[s.name] for s in samples if s.name in rows], methods)
    report.write_summary(table, out / "summary")
    report.write_report(table, out, methods, info | {"seconds": time.perf_counter() - started})
    return table


def _row_base(sample: Sample) -> dict:
    return {"sample": sample.name, "setup": sample.setup, "performer": sample.performer,
            "replication": sample.replication, "action": sample.action,
            "cameras": None if sample.is_recording else ",".join(str(c) for c in sorted(sample.files))}


def process_sample(sample: Sample, out, methods, rig: str | None = None, calibrate_per: str = "setup") -> dict:
    """Fuses and measures one sample and writes its outputs (``.npz`` then ``.json``, each atomic).
    `rig`: the rig file to use (NTU per setup; recordings: the sample's own). A sample that cannot
    be fused is recorded as failed, with the reason. Returns its summary row."""
    started = time.perf_counter()
    base = sample.output(out)
    base.parent.mkdir(parents=True, exist_ok=True)
    row = _row_base(sample) | {"methods": list(methods)}
    try:
        tracks, model = read_tracks(sample)
        profile = _core.BodyProfile.load(sample.profile, model) if sample.profile else None
        if calibrate_per == "take" and sample.rig is None:
            rig = str(calibrate_sample(sample, tracks, out, model))
        the_rig = _core.Rig.load(str(sample.rig or rig))
        fits = {}
        calibration = Path(sample.rig or rig).with_suffix(".calibration.json")
        if calibration.is_file():
            fits = json.loads(calibration.read_text()).get("cameras", {})
        result = fuse_sample(tracks, the_rig.poses, model, methods, profile)
        used = [int(s) for s in result["arrays"]["sensors"]]
        residuals = [fits[str(s)]["rms_m"] * 1000.0 for s in used if "rms_m" in fits.get(str(s), {})]
        row |= result["measures"] | {"status": "ok", "reason": None,
                                     "sensors": ",".join(map(str, used)),
                                     "calibration_residual_mm": max(residuals) if residuals else None}
        with atomic_path(base.with_suffix(".npz")) as tmp:
            np.savez_compressed(tmp, model=np.array(model.name), **result["arrays"])
    except (ValueError, OSError, RuntimeError, _core.CalibrationError) as exc:
        row |= {"status": "failed", "reason": str(exc)}
    row["seconds"] = time.perf_counter() - started
    write_text_atomic(base.with_suffix(".json"), json.dumps(row))
    return row


def _done_row(sample: Sample, out, methods, retry_failed: bool) -> dict | None:
    """The sample's recorded row if its outputs are there and whole for these methods, else None."""
    base = sample.output(out)
    try:
        row = json.loads(base.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return None
    if row.get("status") == "failed":
        return None if retry_failed else row
    if not set(methods) <= set(row.get("methods", [])):
        return None
    try:
        with zipfile.ZipFile(base.with_suffix(".npz")) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return None
    want = {f"{kind}_{m}.npy" for m in methods for kind in ("positions", "states", "confidence")}
    return row if want <= names else None


def _remove_leftovers(out: Path) -> None:
    """The temporary files (fileio.atomic_path's) that a task killed mid-write left in samples/."""
    for tmp in (out / "samples").glob("*/.*"):
        if tmp.name.count(".") >= 3:
            tmp.unlink(missing_ok=True)
