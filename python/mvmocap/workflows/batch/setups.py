"""Calibrating the cameras of the samples: an NTU setup's from many of its samples pooled, or one
sample's from its own frames; the rig and its report written under ``out/rigs/``."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ... import _core
from ..._fileio import write_text_atomic
from ...calibration.skeleton_rig import fit_skeleton_rig
from .samples import Sample, read_tracks

__all__ = ["CALIBRATE_PER", "calibrate_takes", "calibrate_setup", "calibrate_sample", "rig_path", "rig_is_whole"]

#: What one rig serves: every sample of a setup, or each sample ("take") its own.
CALIBRATE_PER = ("setup", "take")


def calibrate_takes(takes: list[dict], reference: int) -> tuple[dict, dict]:
    """Every camera's pose in the reference's frame from the takes' skeletons, jointly
    (`calibration.skeleton_rig.fit_skeleton_rig`): (poses, report); a camera that cannot be fitted has its reason
    in the report instead of a pose."""
    cameras = {c for t in takes for c in t} - {reference}
    usable = [t for t in takes if reference in t and len(t) >= 2]
    if not usable:
        return {reference: _core.Transform()}, {
            "reference": reference, "cameras": {str(c): {"error": "never seen together with the reference camera"}
                                                for c in sorted(cameras)}}
    fit = fit_skeleton_rig(usable, reference=reference, skip_failed=True)
    report = {"reference": reference, "cameras": fit.report["sensors"],
              "per_joint_median_mm": fit.report["per_joint_median_mm"], "warnings": fit.warnings}
    for c in sorted(cameras - set(fit.poses)):
        report["cameras"].setdefault(str(c), {"error": "never seen together with the reference camera"})
    return fit.poses, report


def _save_rig(path: Path, poses: dict, report: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path.with_suffix(".calibration.json"), json.dumps(report, indent=2))
    write_text_atomic(path, _core.Rig(poses, reference=report["reference"]).to_json())


def rig_path(out, setup: str) -> Path:
    """Where a setup's rig is written: ``out/rigs/<setup>.json``."""
    return Path(out) / "rigs" / f"{setup}.json"


def calibrate_setup(setup: str, samples: list[Sample], out, max_samples: int = 20) -> dict:
    """Calibrates one NTU setup's cameras from up to `max_samples` of its samples (spread over them,
    those with two cameras or more), into the frame of the camera most of them have; writes
    ``rigs/<setup>.json`` and its report ``rigs/<setup>.calibration.json``. Returns the report."""
    started = time.perf_counter()
    counts: dict[int, int] = {}
    for s in samples:
        for c in s.files:
            counts[c] = counts.get(c, 0) + 1
    if not counts:
        raise ValueError(f"setup {setup}: no samples")
    reference = min(counts, key=lambda c: (-counts[c], c))
    usable = [s for s in samples if not s.problem and len(s.files) >= 2 and reference in s.files]
    spread = np.unique(np.linspace(0, len(usable) - 1, min(max_samples, len(usable))).astype(int)) if usable else []
    takes, used, skipped = [], [], {}
    for s in (usable[i] for i in spread):
        try:
            tracks, _ = read_tracks(s)
        except (ValueError, OSError) as exc:
            skipped[s.name] = str(exc)
            continue
        takes.append(tracks)
        used.append(s.name)
    poses, report = calibrate_takes(takes, reference)
    report.update(setup=setup, samples=used, unreadable=skipped,
                  seconds=round(time.perf_counter() - started, 3))
    _save_rig(rig_path(out, setup), poses, report)
    return report


def calibrate_sample(sample: Sample, tracks: dict, out) -> Path:
    """Calibrates one sample's cameras from its own frames into its lowest camera's frame; writes
    ``rigs/<setup>/<sample>.json`` and its report. Returns the rig's path."""
    poses, report = calibrate_takes([tracks], min(tracks))
    report.update(setup=sample.setup, samples=[sample.name])
    rig = Path(out) / "rigs" / sample.setup / f"{sample.name}.json"
    _save_rig(rig, poses, report)
    return rig


def rig_is_whole(path: Path) -> bool:
    """Whether the rig at `path` and its report are there and readable."""
    try:
        _core.Rig.load(str(path))
        json.loads(path.with_suffix(".calibration.json").read_text())
        return True
    except (OSError, ValueError):
        return False
