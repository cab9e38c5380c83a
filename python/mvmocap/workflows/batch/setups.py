"""Calibrating the cameras of the samples: a setup's from many of its samples pooled, or one
sample's from its own frames; the rig and its report written under ``out/rigs/``. From skeletons,
or, where a recordings folder holds the sensors' depth clouds (``cloud-<sensor id>.pcd``), from
skeletons and clouds (`mvmocap.calibrate_rig`: the skeleton fit refined by ICP and a pose graph)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ... import _core
from ..._fileio import write_text_atomic
from ...calibration.skeleton_rig import fit_skeleton_rig
from ..calibrate import calibrate_rig, skeleton_rig_of_takes
from .samples import Sample, read_tracks

__all__ = ["CALIBRATE_PER", "calibrate_takes", "calibrate_takes_with_clouds", "calibrate_setup", "calibrate_sample",
           "rig_path", "rig_is_whole"]

#: What one rig serves: every sample of a setup, or each sample ("take") its own.
CALIBRATE_PER = ("setup", "take")


NOT_WITH_REFERENCE = "never seen together with the reference camera"


def calibrate_takes(takes: list[dict], reference: int, model=None) -> tuple[dict, dict]:
    """Every camera's pose in the reference's frame from the takes' skeletons (in `model`, default
    Kinect v2), jointly (`calibration.skeleton_rig.fit_skeleton_rig`): (poses, report); a camera
    that cannot be fitted has its reason in the report instead of a pose."""
    cameras = {c for t in takes for c in t} - {reference}
    usable = [t for t in takes if reference in t and len(t) >= 2]
    if not usable:
        return {reference: _core.Transform()}, {
            "reference": reference, "method": "skeletons",
            "cameras": {str(c): {"error": NOT_WITH_REFERENCE} for c in sorted(cameras)}}
    fit = fit_skeleton_rig(usable, reference=reference, model=model, skip_failed=True)
    report = {"reference": reference, "method": "skeletons", "cameras": fit.report["sensors"],
              "per_joint_median_mm": fit.report["per_joint_median_mm"], "warnings": fit.warnings}
    for c in sorted(cameras - set(fit.poses)):
        report["cameras"].setdefault(str(c), {"error": NOT_WITH_REFERENCE})
    return fit.poses, report


def calibrate_takes_with_clouds(takes: list[dict], reference: int, model, clouds: dict) -> tuple["_core.Rig", dict]:
    """The rig from the takes' skeletons (timestamps on one clock, in `model`) refined by ICP on the
    sensors' depth clouds ({sensor id: .pcd/.ply path}) and a pose graph (`mvmocap.calibrate_rig`),
    in the reference's frame: (rig with each sensor's calibration record, report). The report's
    ``cameras`` is the skeleton fit's, ``clouds`` the refinement's (per sensor: overlap, fitness,
    RMSE, the move from the skeleton guess, the graph's sigma, its status; per pair). ValueError
    naming the file for a bad cloud, or a missing one of the reference."""
    cameras = {c for t in takes for c in t}
    stray = sorted(set(clouds) - cameras)
    if stray:
        raise ValueError(f"{clouds[stray[0]]}: a cloud for sensor {stray[0]}, which none of the recordings has "
                         f"(their sensors: {', '.join(map(str, sorted(cameras)))})")
    if reference not in clouds:
        folder = Path(next(iter(clouds.values()))).parent
        raise ValueError(f"{folder / f'cloud-{reference}.pcd'}: missing: the reference sensor {reference}'s cloud "
                         "is needed (the others are registered against it)")
    usable = [t for t in takes if reference in t and len(t) >= 2]
    if not usable:
        raise ValueError(f"no recording has a sensor together with the reference sensor {reference}")
    guess = skeleton_rig_of_takes(usable, reference, model, skip_failed=True)
    report = {"reference": reference, "method": "skeletons+clouds", "cameras": guess.report["sensors"],
              "per_joint_median_mm": guess.report["per_joint_median_mm"]}
    for c in sorted(cameras - set(guess.poses)):
        report["cameras"].setdefault(str(c), {"error": NOT_WITH_REFERENCE})
    # A sensor the skeletons could not place has no guess for ICP to start from: it is left out.
    unplaced = {s: p for s, p in clouds.items() if s not in guess.poses}
    try:
        result = calibrate_rig(guess, {s: Path(p) for s, p in clouds.items() if s in guess.poses})
    except ValueError as exc:
        raise ValueError(str(exc).removeprefix("--clouds: ")) from None
    report.update(clouds={"files": {str(s): p for s, p in sorted(clouds.items())},
                          **({"unplaced": {str(s): p for s, p in unplaced.items()}} if unplaced else {}),
                          **result.refinement.report},
                  calibrations=result.report["calibrations"], warnings=result.warnings)
    return result.rig, report


def _save_rig(path: Path, poses: dict, report: dict, rig: "_core.Rig | None" = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path.with_suffix(".calibration.json"), json.dumps(report, indent=2))
    write_text_atomic(path, (rig or _core.Rig(poses, reference=report["reference"])).to_json())


def rig_path(out, setup: str) -> Path:
    """Where a setup's rig is written: ``out/rigs/<setup>.json``."""
    return Path(out) / "rigs" / f"{setup}.json"


def calibrate_setup(setup: str, samples: list[Sample], out, max_samples: int = 20) -> dict:
    """Calibrates one setup's cameras from up to `max_samples` of its samples (spread over them,
    those with two cameras or more), into the frame of the camera most of them have; writes
    ``rigs/<setup>.json`` and its report ``rigs/<setup>.calibration.json``. Returns the report.
    Recordings: those without a rig of their own, from skeletons and, when the folder has them,
    the sensors' clouds (`calibrate_takes_with_clouds`)."""
    if any(s.is_recording for s in samples):
        return _calibrate_recordings(setup, samples, out, max_samples)
    started = time.perf_counter()
    counts: dict[int, int] = {}
    for s in samples:
        for c in s.files:
            counts[c] = counts.get(c, 0) + 1
    if not counts:
        raise ValueError(f"setup {setup}: no samples")
    reference = min(counts, key=lambda c: (-counts[c], c))
    usable = [s for s in samples if not s.problem and len(s.files) >= 2 and reference in s.files]
    takes, used, skipped, _ = _read_spread(usable, max_samples)
    poses, report = calibrate_takes(takes, reference)
    report.update(setup=setup, samples=used, unreadable=skipped,
                  seconds=round(time.perf_counter() - started, 3))
    _save_rig(rig_path(out, setup), poses, report)
    return report


def _read_spread(samples: list[Sample], max_samples: int):
    """At most `max_samples` of `samples`, spread evenly, read: (takes, their names, {name: why not
    read}, the skeleton model). A sample whose skeletons are of another model than the first read
    one's is left out, with its reason."""
    spread = np.unique(np.linspace(0, len(samples) - 1, min(max_samples, len(samples))).astype(int)) if samples else []
    takes, used, skipped, model = [], [], {}, None
    for s in (samples[i] for i in spread):
        try:
            tracks, m = read_tracks(s)
        except (ValueError, OSError) as exc:
            skipped[s.name] = str(exc)
            continue
        if model is not None and m.name != model.name:
            skipped[s.name] = f"its skeletons are {m.name}, the setup's first recording's {model.name}"
            continue
        model = m
        takes.append(tracks)
        used.append(s.name)
    return takes, used, skipped, model


def _calibrate_recordings(setup: str, samples: list[Sample], out, max_samples: int) -> dict:
    started = time.perf_counter()
    own = [s for s in samples if s.rig is None and not s.problem]
    if not own:
        raise ValueError(f"setup {setup}: no recording without a rig of its own to calibrate from")
    takes, used, skipped, model = _read_spread(own, max_samples)
    if not takes:
        raise ValueError(f"setup {setup}: no readable recording ({'; '.join(skipped.values())})")
    counts: dict[int, int] = {}
    for t in takes:
        for c in t:
            counts[c] = counts.get(c, 0) + 1
    reference = min(counts, key=lambda c: (-counts[c], c))
    rig = None
    if own[0].clouds:
        rig, report = calibrate_takes_with_clouds(takes, reference, model, own[0].clouds)
        poses = rig.poses
    else:
        poses, report = calibrate_takes(takes, reference, model)
    report.update(setup=setup, samples=used, unreadable=skipped, seconds=round(time.perf_counter() - started, 3))
    _save_rig(rig_path(out, setup), poses, report, rig)
    return report


def calibrate_sample(sample: Sample, tracks: dict, out, model=None) -> Path:
    """Calibrates one sample's cameras from its own frames (and a recording's folder's clouds, when
    it has them) into its lowest camera's frame; writes ``rigs/<setup>/<sample>.json`` and its
    report. Returns the rig's path."""
    rig = None
    if sample.clouds:
        rig, report = calibrate_takes_with_clouds([tracks], min(tracks), model, sample.clouds)
        poses = rig.poses
    else:
        poses, report = calibrate_takes([tracks], min(tracks), model)
    report.update(setup=sample.setup, samples=[sample.name])
    path = Path(out) / "rigs" / sample.setup / f"{sample.name}.json"
    _save_rig(path, poses, report, rig)
    return path


def rig_is_whole(path: Path) -> bool:
    """Whether the rig at `path` and its report are there and readable."""
    try:
        _core.Rig.load(str(path))
        json.loads(path.with_suffix(".calibration.json").read_text())
        return True
    except (OSError, ValueError):
        return False
