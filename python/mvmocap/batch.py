"""Batch re-fusion of whole data sets: every sample fused with every method and measured, one task a
sample on Dask (``dask.distributed``), a LocalCluster by default or an existing cluster.

Layouts:

- ``ntu``: a folder (searched recursively) of NTU RGB+D ``S###C###P###R###A###.skeleton`` files.
  A sample is the files that differ only in the camera. Each setup's cameras are calibrated once,
  from the skeletons of many of its samples pooled (RANSAC), into its most common camera's frame,
  and that rig serves every sample of the setup (``calibrate_per="take"``: each sample calibrated
  from its own frames). A sample with a camera missing is fused from the cameras it has.
- ``recordings``: a folder tree of our ``.rec`` server recordings, each with its rig beside it
  (``<name>.rig.json`` or ``rig.json``) and optionally its profile (``<name>.profile.json`` or
  ``profile.json``). A sample is a recording; its setup, the folder it is in.

Per sample, the bodies the sensors saw are associated across them (a body's track in one sensor
joins another sensor's whose centre stays within 0.35 m of it), each person is fused with every
method, with the profile given or else one measured from all its views pooled, and measured
without ground truth: the leg bones' spread over time, the fused joints' distance to the Tracked
views, the fraction of joints fused; and per sample how far the views lie apart.

Outputs in ``out``: ``samples/<setup>/<sample>.npz`` (per method: positions (F, P, N, 3),
states (F, P, N), confidence (F, P, N)) and ``.json`` (its summary row), ``rigs/`` (per setup,
with the fit of every camera), ``summary/`` (a Parquet data set of the rows, partitioned by
setup), ``report.md`` and ``measures.png``. Every file is written atomically. A sample whose
outputs are there and whole is not fused again, so a killed batch restarts where it stopped; a
sample that fails is recorded with its reason (and not retried unless ``retry_failed``).
"""

from __future__ import annotations

import json
import os
import shutil
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import _core, evaluate
from .calibrate import fit_skeleton_rig
from .extras import require
from .fileio import atomic_path, write_text_atomic
from .formats import SkeletonTrack, model_of_joints, parse_name, read_ntu_skeleton, timeline
from .net import FUSED_SENSOR_ID, read_recording

__all__ = ["LAYOUTS", "Sample", "find_samples", "calibrate_setup", "fuse_sample", "process_sample", "run",
           "read_summary"]

LAYOUTS = ("ntu", "recordings")
CALIBRATE_PER = ("setup", "take")
#: A body's track in one sensor and another's are one person when their centres' median distance
#: over their common frames stays under this (people hugging are ~0.4 m apart), in at least
#: MIN_COMMON_FRAMES frames.
ASSOCIATION_GATE_M = 0.35
MIN_COMMON_FRAMES = 5
#: The Dask settings of the local cluster the batch starts (see docs/batch.md for a cluster of your own).
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "5s",
                 "distributed.admin.tick.interval": "1s"}


@dataclass
class Sample:
    """One unit of work: the files of one performance."""

    name: str
    setup: str
    files: dict = field(default_factory=dict)  # sensor id -> path (ntu: camera number; recordings: {0: .rec})
    performer: int | None = None
    replication: int | None = None
    action: int | None = None
    rig: str | None = None       # recordings: the rig beside it
    profile: str | None = None   # recordings: the profile beside it, if any
    problem: str | None = None   # why it cannot be fused, found while listing

    @property
    def is_recording(self) -> bool:
        return Path(self.files.get(0, "")).suffix == ".rec"

    def output(self, out) -> Path:
        """Its outputs without the suffix: ``out/samples/<setup>/<name>``."""
        return Path(out) / "samples" / self.setup / self.name


def rig_beside(recording) -> Path | None:
    """A recording's rig: ``<name>.rig.json`` or ``rig.json`` beside it, or None."""
    path = Path(recording)
    return next((p for p in (path.with_suffix(".rig.json"), path.parent / "rig.json") if p.is_file()), None)


def find_samples(input, layout: str = "ntu") -> list[Sample]:
    """The samples under `input`, sorted by setup and name. A file that belongs to no sample
    (an NTU file whose name is not S###C###P###R###A###) is a sample with a `problem`."""
    root = Path(input)
    if layout not in LAYOUTS:
        raise ValueError(f"layout: one of {', '.join(LAYOUTS)}, not {layout!r}")
    if not root.is_dir():
        raise ValueError(f"input: not a folder: {root}")
    samples: dict[str, Sample] = {}
    if layout == "ntu":
        for path in sorted(root.rglob("*.skeleton")):
            n = parse_name(path)
            if n is None:
                samples[path.stem] = Sample(path.stem, "unknown", {0: str(path)},
                                            problem=f"{path.name}: not an NTU name (S###C###P###R###A###.skeleton)")
                continue
            s = samples.setdefault(n.sample, Sample(n.sample, f"S{n.setup:03d}", {}, n.performer, n.replication,
                                                    n.action))
            if n.camera in s.files:
                s.problem = f"camera C{n.camera:03d} twice: {s.files[n.camera]} and {path}"
            s.files[n.camera] = str(path)
    else:
        for path in sorted(root.rglob("*.rec")):
            folder = path.parent.relative_to(root).as_posix()
            setup = root.name if folder == "." else folder.replace("/", "-")
            name = path.relative_to(root).with_suffix("").as_posix().replace("/", "-")
            rig = rig_beside(path)
            profile = next((p for p in (path.with_suffix(".profile.json"), path.parent / "profile.json")
                            if p.is_file()), None)
            samples[name] = Sample(name, setup, {0: str(path)}, rig=str(rig) if rig else None,
                                   profile=str(profile) if profile else None,
                                   problem=None if rig else f"{path.name}: no rig beside it ({path.stem}.rig.json "
                                                            "or rig.json)")
    return sorted(samples.values(), key=lambda s: (s.setup, s.name))


# ---------------------------------------------------------------------------------------------
# Reading a sample: each sensor's frames on one timeline


def _read_tracks(sample: Sample) -> tuple[dict[int, SkeletonTrack], "_core.SkeletonModel"]:
    """The sample's sensors' tracks in their camera spaces, timestamps on one clock."""
    if sample.problem:
        raise ValueError(sample.problem)
    if not sample.is_recording:
        return {c: read_ntu_skeleton(p, sensor_id=c) for c, p in sorted(sample.files.items())}, _core.kinect_v2()

    rec = read_recording(sample.files[0])
    tracks = {}
    for sensor in sorted(set(rec.sensor_ids.tolist()) - {FUSED_SENSOR_ID}):
        times, ids, pos, st = rec.stack(sensor)
        own = rec.sensor_ids == sensor
        # The sensor's clock onto the server's, as the server estimates the offset (its minimum delay).
        offset = int(np.min(rec.received_us[own] - times))
        tracks[sensor] = SkeletonTrack(times + offset, ids, pos, st, sensor)
    if not tracks:
        raise ValueError(f"{sample.files[0]}: no sensor frames in the recording")
    return tracks, model_of_joints(next(iter(tracks.values())).positions.shape[2], str(sample.files[0]))


# ---------------------------------------------------------------------------------------------
# Calibration


def _calibrate(takes: list[dict], reference: int) -> tuple[dict, dict]:
    """Every camera's pose in the reference's frame from the takes' skeletons, jointly
    (`calibrate.fit_skeleton_rig`): (poses, report); a camera that cannot be fitted has its reason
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
            tracks, _ = _read_tracks(s)
        except (ValueError, OSError) as exc:
            skipped[s.name] = str(exc)
            continue
        takes.append(tracks)
        used.append(s.name)
    poses, report = _calibrate(takes, reference)
    report.update(setup=setup, samples=used, unreadable=skipped,
                  seconds=round(time.perf_counter() - started, 3))
    _save_rig(rig_path(out, setup), poses, report)
    return report


def _rig_is_whole(path: Path) -> bool:
    try:
        _core.Rig.load(str(path))
        json.loads(path.with_suffix(".calibration.json").read_text())
        return True
    except (OSError, ValueError):
        return False


# ---------------------------------------------------------------------------------------------
# One sample


def _bodies(tracks: dict[int, SkeletonTrack], index: dict[int, np.ndarray], poses: dict, frames: int):
    """Every body track of every sensor in the world frame: (sensor, positions (F, N, 3),
    states (F, N), present (F,), centre (F, 3))."""
    out = []
    for sensor, t in tracks.items():
        rows = index[sensor]
        ok = rows >= 0
        ids = np.full((frames, t.body_ids.shape[1]), -1, dtype=np.int64)
        ids[ok] = t.body_ids[rows[ok]]
        for body in np.unique(ids[ids >= 0]):
            slot = np.argmax(ids == body, axis=1)
            present = (ids == body).any(axis=1)
            src = np.where(present, rows, 0)
            st = np.where(present[:, None], t.states[src, slot], 0).astype(np.uint8)
            cam = np.nan_to_num(t.positions[src, slot])
            world = poses[sensor].apply(cam.reshape(-1, 3)).reshape(cam.shape)
            world[st == 0] = np.nan
            seen = (st > 0).any(axis=1)
            centre = np.full((frames, 3), np.nan)
            centre[seen] = np.nanmean(world[seen], axis=1)
            out.append((sensor, world, st, seen, centre))
    return out


def _associate(bodies: list) -> list[list[int]]:
    """Groups of body tracks that are one person: linked nearest first when their centres stay
    within the gate, never two tracks of one sensor seen at the same time. Largest first."""
    links = []
    for i in range(len(bodies)):
        for j in range(i + 1, len(bodies)):
            if bodies[i][0] == bodies[j][0]:
                continue
            common = bodies[i][3] & bodies[j][3]
            if common.sum() >= MIN_COMMON_FRAMES:
                d = float(np.median(np.linalg.norm(bodies[i][4][common] - bodies[j][4][common], axis=-1)))
                if d < ASSOCIATION_GATE_M:
                    links.append((d, i, j))
    group = list(range(len(bodies)))
    members = {i: [i] for i in range(len(bodies))}
    for _, i, j in sorted(links):
        gi, gj = group[i], group[j]
        if gi == gj:
            continue
        clash = any(bodies[a][0] == bodies[b][0] and (bodies[a][3] & bodies[b][3]).any()
                    for a in members[gi] for b in members[gj])
        if not clash:
            for m in members[gj]:
                group[m] = gi
            members[gi] += members.pop(gj)
    persons = list(members.values())
    coverage = [np.logical_or.reduce([bodies[m][3] for m in p]).sum() for p in persons]
    return [p for _, p in sorted(zip(coverage, persons), key=lambda x: (-x[0], x[1]))]


def fuse_sample(tracks: dict[int, SkeletonTrack], poses: dict, model, methods, profile=None,
                rigid: bool = False) -> dict:
    """Fuses one sample: `tracks` (sensor id -> its frames in camera space) into the world with
    `poses` (sensor id -> T_world_sensor; sensors without a pose are left out), bodies associated
    into persons, each fused with every method (with `rigid`, bone-consistent output). Returns the arrays (per method positions, states,
    confidence; times_us, sensors, person_sensors) and the measures (a summary row's fields)."""
    tracks = {s: t for s, t in tracks.items() if s in poses}
    if not tracks:
        raise ValueError("none of the sample's sensors is in the rig")
    times, index = timeline(tracks)
    frames, sensors = len(times), sorted(tracks)
    bodies = _bodies(tracks, index, poses, frames)
    if not bodies:
        raise ValueError("no body in any sensor's frames")
    persons = _associate(bodies)
    if len(sensors) >= 2 and all(len({bodies[m][0] for m in p}) < 2 for p in persons):
        raise ValueError(f"no body seen by two sensors at once (sensors {', '.join(map(str, sensors))}: "
                         f"their bodies lie more than {ASSOCIATION_GATE_M} m apart; check the rig)")
    n = model.num_joints
    k_of = {s: k for k, s in enumerate(sensors)}
    sensor_positions = np.array([poses[s].translation for s in sensors])
    arrays: dict[str, np.ndarray] = {"times_us": times, "sensors": np.array(sensors),
                                     "person_sensors": np.zeros((len(persons), len(sensors)), dtype=bool)}
    for m in methods:
        arrays[f"positions_{m}"] = np.full((frames, len(persons), n, 3), np.nan, dtype=np.float32)
        arrays[f"states_{m}"] = np.zeros((frames, len(persons), n), dtype=np.uint8)
        arrays[f"confidence_{m}"] = np.zeros((frames, len(persons), n), dtype=np.float32)
    totals: dict[str, list] = {}

    def add(key, value, weight):
        if np.isfinite(value):
            totals.setdefault(key, []).append((value, weight))

    fusion_seconds = 0.0
    for p, person in enumerate(persons):
        views = np.zeros((frames, len(sensors), n, 3))
        states = np.zeros((frames, len(sensors), n), dtype=np.uint8)
        for m in person:
            sensor, world, st, seen, _ = bodies[m]
            k = k_of[sensor]
            views[seen, k], states[seen, k] = np.nan_to_num(world[seen]), st[seen]
            arrays["person_sensors"][p, k] = True
        weight = int((states > 0).any(axis=(1, 2)).sum())
        nan_views = np.where(states[..., None] > 0, views, np.nan)
        add("view_disagreement_mm", evaluate.disagreement_mm(views, states), weight)
        for k in range(len(sensors)):
            if (states[:, k] > 0).any():
                add("views_leg_spread_mm", evaluate.bone_spread_mm(nan_views[:, k], model), weight)
        own = profile
        if own is None and (rigid or any(_core.method_needs_profile(m) for m in methods)):
            own = _core.BodyProfile.from_views(views, states, model, allow_partial=True)
        for m in methods:
            kwargs = {"sensor_positions": sensor_positions} if m == "best_view" else {}
            fuser = _core.Fuser(model, own if rigid or _core.method_needs_profile(m) else None, m, rigid=rigid, **kwargs)
            t0 = time.perf_counter()
            r = fuser.fuse_batch(views, states, outputs=["positions", "states", "confidence"])
            fusion_seconds += time.perf_counter() - t0
            arrays[f"positions_{m}"][:, p] = r.positions
            arrays[f"states_{m}"][:, p] = r.states
            arrays[f"confidence_{m}"][:, p] = r.confidence
            add(f"{m}_leg_spread_mm", evaluate.bone_spread_mm(r.positions, model), weight)
            add(f"{m}_distance_to_views_mm", evaluate.distance_to_views_mm(r.positions, views, states), weight)
            add(f"{m}_coverage", evaluate.coverage(r.states, states), weight)
    measures = {key: float(np.average([v for v, _ in vw], weights=[max(w, 1) for _, w in vw]))
                for key, vw in totals.items()}
    measures.update(frames=frames, persons=len(persons), sensors_used=len(sensors),
                    fusion_seconds=fusion_seconds)
    return {"arrays": arrays, "measures": measures}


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
        tracks, model = _read_tracks(sample)
        profile = _core.BodyProfile.load(sample.profile, model) if sample.profile else None
        if calibrate_per == "take" and sample.rig is None:
            poses, report = _calibrate([tracks], min(tracks))
            report.update(setup=sample.setup, samples=[sample.name])
            rig = str(Path(out) / "rigs" / sample.setup / f"{sample.name}.json")
            _save_rig(Path(rig), poses, report)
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


# ---------------------------------------------------------------------------------------------
# The batch


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _InProcess:
    """Runs the tasks here, one after the other: the baseline, and the batch without Dask."""

    workers = 1

    def map_unordered(self, calls, written=None):
        for fn, args in calls:
            try:
                yield args, fn(*args), None
            except Exception as exc:  # noqa: BLE001 - reported as the sample's failure
                yield args, None, exc


class _OnDask:
    """Runs the tasks on a Dask client, a bounded number in flight (memory stays bounded however
    many samples there are)."""

    def __init__(self, client):
        self.client = client
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def map_unordered(self, calls, written=None):
        """`written(args)`: the result as the task wrote it to disk, or None; read there rather than
        fetched from the worker (a round trip a task less)."""
        from distributed import as_completed

        calls = iter(calls)
        args_of = {}
        done = as_completed()

        def submit():
            for fn, args in calls:
                fut = self.client.submit(fn, *args, pure=False)
                args_of[fut.key] = args
                done.add(fut)
                return True
            return False

        for _ in range(4 * self.workers + 4):
            if not submit():
                break
        for fut in done:
            args = args_of.pop(fut.key)
            try:
                result = written(args) if written and fut.status == "finished" else None
                yield args, fut.result() if result is None else result, None
            except Exception as exc:  # noqa: BLE001 - a worker lost too often, or the task itself
                yield args, None, exc
            fut.release()
            submit()


def _executor(client=None, workers: int | None = None, scheduler: str | None = None):
    """(executor, cleanup)."""
    if client is not None:
        return _OnDask(client), lambda: None
    if workers == 0 and scheduler is None:
        return _InProcess(), lambda: None
    distributed = require("distributed", "mvmocap batch on Dask")
    if scheduler is not None:
        try:
            c = distributed.Client(scheduler, timeout="10s")
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"scheduler: cannot use {scheduler!r} ({exc})") from exc
        return _OnDask(c), c.close
    import dask

    # No dashboard, so no use for the workers' statistical profiler, which samples the running task
    # every 10 ms; coarser system monitoring. Together about 5 % more samples per second here.
    with dask.config.set(QUIET_WORKERS):
        cluster = distributed.LocalCluster(n_workers=workers or _cores(), threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    c = distributed.Client(cluster)

    def close():
        c.close()
        cluster.close()

    return _OnDask(c), close


def _remove_leftovers(out: Path) -> None:
    """The temporary files (fileio.atomic_path's) that a task killed mid-write left in samples/."""
    for tmp in (out / "samples").glob("*/.*"):
        if tmp.name.count(".") >= 3:
            tmp.unlink(missing_ok=True)


def run(input, out, layout: str = "ntu", methods=None, client=None, workers: int | None = None,
        scheduler: str | None = None, calibrate_per: str = "setup", limit: int | None = None,
        retry_failed: bool = False, calibration_samples: int = 20,
        progress: Callable[[int, int, str], None] | None = None, log: Callable[[str], None] | None = None):
    """Fuses every sample under `input` with every method and measures it; writes the outputs into
    `out` (see the module's documentation) and returns the summary table (pandas), a row a sample.

    Where: `client` (a ``distributed.Client`` of your own), else `scheduler` (an address such as
    ``tcp://host:8786``), else a LocalCluster of `workers` processes (default: the cores);
    ``workers=0``: in this process, without Dask. Workers must see `input` and `out` at the same
    paths and have this mvmocap installed. `limit`: the first N samples only. The table's
    ``attrs`` say how many samples were fused now and how long each phase took (``seconds``:
    calibration, samples, summary)."""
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
    log = log or (lambda _: None)
    out = Path(out)
    samples = find_samples(input, layout)
    if not samples:
        raise ValueError(f"input: no {'.skeleton' if layout == 'ntu' else '.rec'} files under {input}")
    by_setup: dict[str, list[Sample]] = {}
    for s in samples:
        by_setup.setdefault(s.setup, []).append(s)
    samples = samples[:limit] if limit else samples
    out.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(out)
    started = time.perf_counter()
    rows, todo = {}, []
    for s in samples:
        row = _done_row(s, out, methods, retry_failed)
        if row is None:
            todo.append(s)
        else:
            rows[s.name] = row
    before = len(rows)
    log(f"{len(samples)} samples in {len(by_setup)} setups: {before} done before, {len(todo)} to fuse")
    executor, close = _executor(client, workers, scheduler)
    lost: dict[str, str] = {}
    seconds = {}
    try:
        t0 = time.perf_counter()
        setups_failed: dict[str, str] = {}
        if layout == "ntu" and calibrate_per == "setup":
            setups = sorted({s.setup for s in todo if not s.problem and not _rig_is_whole(rig_path(out, s.setup))})
            calls = [(calibrate_setup, (setup, by_setup[setup], str(out), calibration_samples)) for setup in setups]
            for args, report, exc in executor.map_unordered(calls):
                if exc is not None:
                    setups_failed[args[0]] = f"setup {args[0]}: calibration failed: {exc}"
                else:
                    fitted = [c for c, v in report["cameras"].items() if "rms_m" in v]
                    log(f"{args[0]}: rig from {len(report['samples'])} samples, cameras {', '.join(fitted) or 'none'} "
                        f"into {report['reference']}'s frame")
        seconds["calibration"] = time.perf_counter() - t0
        calls = []
        for s in todo:
            rig = s.rig or (str(rig_path(out, s.setup)) if layout == "ntu" and calibrate_per == "setup" else None)
            if s.setup in setups_failed:
                s.problem = setups_failed[s.setup]
            calls.append((process_sample, (s, str(out), methods, rig, calibrate_per)))

        def written(args):
            try:
                return json.loads(args[0].output(out).with_suffix(".json").read_text())
            except (OSError, ValueError):
                return None

        done_now = failed = 0
        t0 = time.perf_counter()
        for args, row, exc in executor.map_unordered(calls, written):
            sample = args[0]
            if exc is not None:  # not the sample's fault (a worker lost too often): tried again next time
                row = _row_base(sample) | {"status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
                lost[sample.name] = row["reason"]
            rows[sample.name] = row
            done_now += 1
            failed += row["status"] == "failed"
            if progress:
                rate = done_now / max(time.perf_counter() - t0, 1e-9)
                progress(done_now, len(calls), f"{failed} failed, {rate:.1f} samples/s")
        seconds["samples"] = time.perf_counter() - t0
    finally:
        close()
    _remove_leftovers(out)  # a worker lost during this run may have left one too
    t0 = time.perf_counter()
    table = _table([rows[s.name] for s in samples if s.name in rows], methods)
    _write_summary(table, out / "summary")
    _write_report(table, out, methods, {"samples": len(samples), "done_before": before, "fused_now": len(todo),
                                        "seconds": time.perf_counter() - started, "lost": lost})
    seconds["summary"] = time.perf_counter() - t0
    table.attrs.update(seconds=seconds, fused_now=len(todo), done_before=before)
    return table


def _table(rows: list[dict], methods):
    pd = require("pandas", "the batch's summary table")

    columns = ["sample", "setup", "performer", "replication", "action", "status", "reason", "cameras", "sensors",
               "sensors_used", "persons", "frames", "calibration_residual_mm", "view_disagreement_mm",
               "views_leg_spread_mm"]
    columns += [f"{m}_{k}" for m in methods for k in ("leg_spread_mm", "distance_to_views_mm", "coverage")]
    columns += ["fusion_seconds", "seconds"]
    table = pd.DataFrame([{c: r.get(c) for c in columns} for r in rows], columns=columns)
    for c in ("performer", "replication", "action", "sensors_used", "persons", "frames"):
        table[c] = table[c].astype("Int64")
    for c in columns[columns.index("calibration_residual_mm"):]:
        table[c] = table[c].astype("float64")
    return table


def _write_summary(table, path: Path) -> None:
    """The rows as a Parquet data set partitioned by setup, replaced whole (written beside, then
    swapped in)."""
    pa = require("pyarrow", "the batch's Parquet summary")
    ds = require("pyarrow.dataset", "the batch's Parquet summary")
    tmp = path.with_name(f".{path.name}.new")
    shutil.rmtree(tmp, ignore_errors=True)
    ds.write_dataset(pa.Table.from_pandas(table, preserve_index=False), tmp, format="parquet",
                     partitioning=ds.partitioning(pa.schema([("setup", pa.string())]), flavor="hive"))
    old = path.with_name(f".{path.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def read_summary(out):
    """The summary table a batch wrote into `out` (pandas)."""
    pd = require("pandas", "reading a batch's summary")
    table = pd.read_parquet(Path(out) / "summary")
    table["setup"] = table["setup"].astype(str)
    return table.sort_values(["setup", "sample"]).reset_index(drop=True)


def _write_report(table, out: Path, methods, info: dict) -> None:
    ok = table[table["status"] == "ok"]
    failed = table[table["status"] == "failed"]
    lines = [f"# Batch report: {out}", "",
             f"- samples: {info['samples']} ({len(ok)} fused, {len(failed)} failed); {info['done_before']} were "
             f"done before this run, {info['fused_now']} tried now, in {info['seconds']:.1f} s",
             f"- setups: {table['setup'].nunique()}; frames fused: {int(ok['frames'].sum()) if len(ok) else 0}; "
             f"fusion time: {ok['fusion_seconds'].sum():.2f} s of {ok['seconds'].sum():.2f} s of work",
             "", "## Measures per method (median over the fused samples)", "",
             "| method | leg bone spread mm | distance to the Tracked views mm | joints fused |",
             "|---|---|---|---|",
             f"| single views | {ok['views_leg_spread_mm'].median():.1f} | | |"]
    for m in methods:
        lines.append(f"| {m} | {ok[f'{m}_leg_spread_mm'].median():.1f} | "
                     f"{ok[f'{m}_distance_to_views_mm'].median():.1f} | {ok[f'{m}_coverage'].median():.3f} |")
    lines += ["", f"Views' disagreement (median): {ok['view_disagreement_mm'].median():.1f} mm; calibration "
              f"residual (median of the samples' worst camera): {ok['calibration_residual_mm'].median():.1f} mm."]
    if len(failed):
        lines += ["", "## Failed samples", "", "| sample | reason |", "|---|---|"]
        lines += [f"| {r.sample} | {str(r.reason).replace('|', '/')} |" for r in failed.itertuples()]
    write_text_atomic(out / "report.md", "\n".join(lines) + "\n")
    _plot(ok, out / "measures.png", methods)


def _plot(ok, path: Path, methods) -> None:
    if not len(ok):
        return
    require("matplotlib", "the batch report's plot").use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, title in ((axes[0], "leg_spread_mm", "leg bone spread over time (mm)"),
                           (axes[1], "distance_to_views_mm", "distance to the Tracked views (mm)")):
        data = [ok[f"{m}_{key}"].dropna().to_numpy() for m in methods]
        labels = list(methods)
        if key == "leg_spread_mm":
            data, labels = [ok["views_leg_spread_mm"].dropna().to_numpy()] + data, ["views"] + labels
        ax.boxplot(data, tick_labels=labels)
        ax.set_title(title)
        ax.tick_params(axis="x", rotation=45)
    fig.suptitle(f"{len(ok)} samples")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
