"""Calibration workflows behind `mvmocap capture` and `mvmocap calibrate`: clouds from devices or
depth images, picked point pairs, skeleton recordings, and rig files."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from . import _core
from .formats import groups_of, in_model, model_of_joints, parse_name, single_body
from .replay import load_tracks

__all__ = ["Calibration", "RigCalibration", "calibrate_clouds", "calibrate_skeleton_rig", "fit_skeleton_rig",
           "takes_of_files", "capture_cloud", "read_depth_image", "read_pairs", "update_rig"]


def parse_intrinsics(text: str | None):
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or values[0] <= 0 or values[1] <= 0:
        raise ValueError(f"--intrinsics: expected fx,fy,cx,cy in pixels (fx, fy > 0), got {text!r}")
    return tuple(values)


def read_depth_image(path) -> np.ndarray:
    """A 16-bit depth image (PNG or TIFF, millimetres) as (H, W) uint16."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"depth image not found: {path}")
    try:
        with Image.open(path) as im:
            depth = np.array(im)
    except OSError as exc:
        raise ValueError(f"{path}: not a readable image ({exc})") from exc
    if depth.ndim != 2 or depth.dtype not in (np.uint16, np.int32, np.uint32, np.int16):
        raise ValueError(f"{path}: expected a single-channel 16-bit depth image in millimetres, got "
                         f"{depth.dtype} {depth.shape}")
    if depth.min() < 0 or depth.max() > 65535:
        raise ValueError(f"{path}: depth values outside 0..65535 mm")
    return depth.astype(np.uint16)


def capture_cloud(device: str, frames: int, intrinsics=None, median: bool = True, record: str | None = None,
                  min_depth: float = 0.5, max_depth: float = 4.5, convention: str = "kinect",
                  progress=None) -> tuple[np.ndarray, dict]:
    """Reads `frames` depth frames from an OpenNI2 device (URI, .oni path or "Dummy"), combines
    them (per-pixel median) and converts them to a cloud. Returns (points, info)."""
    if frames < 1:
        raise ValueError("--frames: must be >= 1")
    camera = _core.DepthCamera(device)
    k = intrinsics or camera.intrinsics
    if k is None:
        raise ValueError(f"device {device!r} reports no field of view: give --intrinsics fx,fy,cx,cy")
    if record:
        camera.start_recording(record)
    images = []
    for i in range(frames):
        images.append(camera.read()[0])
        if progress:
            progress(i + 1, frames)
    if record:
        camera.stop_recording()
    stack = np.stack(images)
    depth = _core.median_depth(stack) if median and frames > 1 else stack[-1]
    points = _core.depth_to_points(depth, k, min_depth, max_depth, convention)
    return points, {"device": device, "frames": frames, "size": [camera.width, camera.height],
                    "intrinsics": list(k), "points": int(len(points))}


def read_pairs(path) -> tuple[np.ndarray, np.ndarray]:
    """Hand-picked corresponding points: JSON {"pairs": [{"reference": [x,y,z], "sensor": [x,y,z]}, ...]}
    or CSV with columns ref_x,ref_y,ref_z,sensor_x,sensor_y,sensor_z. Returns (reference, sensor)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"pairs file not found: {path}")
    rows = []
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(path.read_text())
            rows = [list(p["reference"]) + list(p["sensor"]) for p in doc["pairs"]]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: expected {{\"pairs\": [{{\"reference\": [x,y,z], \"sensor\": [x,y,z]}}, ...]}}"
                             f" ({exc})") from exc
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            want = ["ref_x", "ref_y", "ref_z", "sensor_x", "sensor_y", "sensor_z"]
            if reader.fieldnames is None or any(c not in reader.fieldnames for c in want):
                raise ValueError(f"{path}: the CSV needs the columns {','.join(want)}")
            try:
                rows = [[float(r[c]) for c in want] for r in reader]
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from exc
    a = np.array(rows, dtype=float).reshape(-1, 6)
    if len(a) < 3:
        raise ValueError(f"{path}: {len(a)} pairs; a rigid fit needs at least 3")
    return a[:, :3], a[:, 3:]


def update_rig(path, reference: int, sensor: int, t_ref_sensor, floor_world=None, models=None) -> "_core.Rig":
    """Adds (or replaces) `sensor` in the rig at `path` (created if missing) with the reference's
    frame as world, or the floor-aligned world when `floor_world` (T_world_reference) is given;
    `models` ({sensor id: model name}) sets those sensors' models."""
    path = Path(path)
    poses, world, sources, known = {}, "reference", {}, {}
    if path.is_file():
        old = _core.Rig.load(str(path))
        if old.reference not in (-1, reference):
            raise ValueError(f"{path}: its reference sensor is {old.reference}, not {reference}")
        poses, world, sources, known = dict(old.poses), old.world, dict(old.sources), dict(old.models)
    t_world_ref = poses.get(reference, _core.Transform())
    if floor_world is not None:
        # A new floor-aligned world: every pose already in the rig moves with it.
        change = floor_world @ t_world_ref.inverse()
        poses = {k: change @ v for k, v in poses.items()}
        t_world_ref, world = floor_world, "floor"
    poses[reference] = t_world_ref
    poses[sensor] = t_world_ref @ t_ref_sensor
    known.update({s: m for s, m in (models or {}).items() if s in poses})
    rig = _core.Rig(poses, world=world, reference=reference, sources=sources, models=known)
    rig.save(str(path))
    return rig


# When a calibration is written but looks wrong (warnings; the C++ core refuses outright what it
# cannot trust): beyond Kinect v2's joint noise, a minority of agreeing joints, little overlap,
# or an ICP that wandered far from the picked pairs' fit.
MAX_SKELETON_RMS_M = 0.06
MIN_SKELETON_INLIER_FRACTION = 0.5
MIN_CLOUD_FITNESS = 0.5
MAX_ICP_MOVE_FROM_PAIRS_M = 0.2


@dataclass
class Calibration:
    """One sensor's pose against the reference sensor, with how it was found and how good it looks."""

    T_reference_sensor: "_core.Transform"
    report: dict
    warnings: list = field(default_factory=list)
    floor_world: "_core.Transform | None" = None  # T_world_reference of a floor-aligned world


@dataclass
class RigCalibration:
    """Every sensor's pose in the first sensor's frame, from skeletons."""

    reference: int
    poses: dict            # sensor id -> T_reference_sensor (.rms: its fit's)
    report: dict
    warnings: list = field(default_factory=list)
    models: dict = field(default_factory=dict)  # sensor id -> its model's name, when the sensors mix models


#: How much a Tracked joint counts in the skeleton fit, by group (mvmocap.formats.GROUPS): 1/spread
#: of the real spread between calibrated Kinect v2 views (`mvmocap stats`, NTU RGB+D S001, with the
#: earlier camera-by-camera fit: torso 36, arms 35, knees 77, ankles 73, hands 98, feet 131 mm), the
#: torso's 1. (With this fit the feet come out at 74 mm; weights from those figures move the real
#: takes' transfer by under 2 mm. 1/spread^2, the inverse variance, fitted the simulator's rigs
#: worse: limbs also give the fit its leverage.)
RELIABILITY = {"torso": 1.0, "arms": 1.0, "knees": 0.47, "ankles": 0.49, "hands": 0.37, "feet": 0.27}
#: The residual (metres) at which a correspondence's weight halves (Cauchy): Kinect's views of
#: one joint lie a few centimetres apart; a mistracked or swapped limb, decimetres.
ROBUST_SCALE_M = 0.05
#: Sensor noise grows with distance: relative, per metre beyond 3 m (as `mvmocap.sim.KINECT_V2`).
NOISE_PER_M = 0.15


def _single_body_views(track):
    """A track's body where it sees exactly one: times (F,), positions (F, N, 3), states (F, N)."""
    return (track.times_us.astype(np.float64),) + single_body(track)


def _interpolated(times, pos, st, at):
    """Positions and states at the times `at`, linear between the two frames around each (no more
    than 1.5 frame intervals apart); a joint is Tracked there when both frames track it."""
    m, n = len(at), pos.shape[1]
    out, states = np.zeros((m, n, 3)), np.zeros((m, n), dtype=np.uint8)
    if len(times) < 2:
        return out, states
    interval = float(np.median(np.diff(times)))
    j = np.clip(np.searchsorted(times, at, side="right"), 1, len(times) - 1)
    lo, hi = j - 1, j
    span = times[hi] - times[lo]
    a = (at - times[lo]) / np.where(span > 0, span, 1.0)
    ok = (a >= -1e-9) & (a <= 1 + 1e-9) & (span > 0) & (span <= 1.5 * interval)
    out = pos[lo] * (1 - a)[:, None, None] + pos[hi] * a[:, None, None]
    states = np.where(ok[:, None], np.minimum(st[lo], st[hi]), 0).astype(np.uint8)
    return out, states


def _reliability(model, n: int) -> np.ndarray:
    if len(model.joint_names) != n:
        return np.ones(n)
    return np.array([RELIABILITY[g] for g in groups_of(model)])


def _distance_weight(cam: np.ndarray) -> np.ndarray:
    """1 / the relative noise variance of joints at their distances from their sensor, (..., 3) -> (...)."""
    return 1.0 / np.clip(1.0 + NOISE_PER_M * (np.linalg.norm(cam, axis=-1) - 3.0), 0.3, None) ** 2


def _smoothed(times, pos: np.ndarray, st: np.ndarray):
    """A binomial low-pass over five frames (a joint Tracked in all five, else not Tracked), to find
    the time offset with less noise."""
    kernel = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
    out, ok = np.zeros_like(pos), np.zeros(st.shape, dtype=bool)
    if len(pos) >= 5:
        ok[2:-2] = np.all([st[k:len(pos) - 4 + k] == 2 for k in range(5)], axis=0)
        out[2:-2] = sum(w * pos[k:len(pos) - 4 + k] for k, w in enumerate(kernel))
    return times, out, np.where(ok, 2, 0).astype(np.uint8)


class _Pairing:
    """The reference's frames of one take and another sensor's joints at those times, shifted; and
    both low-passed, for finding the shift."""

    def __init__(self, ref_track, track):
        self.times, self.a, self.sa = _single_body_views(ref_track)
        self.own = _single_body_views(track)
        self.ref_smooth, self.own_smooth = _smoothed(self.times, self.a, self.sa), _smoothed(*self.own)

    def at(self, offset_us: float):
        return _interpolated(*self.own, self.times + offset_us)


def _correspondences(pairings, offsets, reliability):
    """Pooled Tracked correspondences (reference point, sensor point, weight, joint index)."""
    a_all, b_all, w_all, j_all = [], [], [], []
    for p, offset in zip(pairings, offsets):
        b, sb = p.at(offset)
        both = (p.sa == 2) & (sb == 2)
        if not both.any():
            continue
        w = reliability[None, :] * 2.0 / (1.0 / _distance_weight(p.a) + 1.0 / _distance_weight(b))
        a_all.append(p.a[both])
        b_all.append(b[both])
        w_all.append(w[both])
        j_all.append(np.nonzero(both)[1])
    if not a_all:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=int)
    return np.concatenate(a_all), np.concatenate(b_all), np.concatenate(w_all), np.concatenate(j_all)


def _cauchy(d: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + (d / ROBUST_SCALE_M) ** 2)


def _refit(t, a, b, w, rounds: int = 4):
    """Weighted least squares from `t`, re-weighting each round by the residuals (Cauchy)."""
    for _ in range(rounds):
        d = np.linalg.norm(t.apply(b) - a, axis=-1)
        t = _core.rigid_transform(b, a, w * _cauchy(d))
    return t


def _offset_cost(t, pairing, offset, reliability, span) -> float:
    """The robust cost of the sensor's joints shifted by `offset` against the reference's, both
    low-passed and interpolated at four phases of every frame interval within `span` (the same
    times for every offset: comparing at the reference's own frames would favour half-frame
    shifts, whose interpolation averages away part of the noise)."""
    times = pairing.times
    interval = float(np.median(np.diff(times)))
    at = (times[:, None] + interval * np.arange(4)[None, :] / 4).ravel()
    at = at[(at >= span[0]) & (at <= span[1])]
    a, sa = _interpolated(*pairing.ref_smooth, at)
    b, sb = _interpolated(*pairing.own_smooth, at + offset)
    both = (sa == 2) & (sb == 2)
    w = (reliability[None, :] * _distance_weight(a))[both]
    a, b = a[both], b[both]
    if len(a) < 10:
        return float("inf")
    d = np.linalg.norm(t.apply(b) - a, axis=-1)
    return float(np.sum(w * np.log1p((d / ROBUST_SCALE_M) ** 2)) / np.sum(w))


def _best_offset(t, pairing, reliability, max_offset_us: float, min_gain: float):
    """The time shift of the sensor against the reference (microseconds, sub-frame) that brings its
    joints nearest the reference's, and the relative drop of the cost against no shift. The shift
    is 0 unless the cost has a clear minimum there: at least `min_gain` below no shift, rising by
    half that within two frames on either side, and two frames inside the range searched (a
    person standing still, or slow, leaves it unobservable)."""
    if len(pairing.times) < 2 or len(pairing.own[0]) < 2:
        return 0.0, 0.0
    interval = float(np.median(np.diff(pairing.times)))
    step = interval / 4
    grid = np.arange(-max_offset_us, max_offset_us + 1e-6, step)
    own = pairing.own[0]
    span = (max(pairing.times[0], own[0] + max_offset_us), min(pairing.times[-1], own[-1] - max_offset_us))
    costs = np.array([_offset_cost(t, pairing, o, reliability, span) for o in grid])
    zero = _offset_cost(t, pairing, 0.0, reliability, span)
    if not np.isfinite(costs).any() or not (np.isfinite(zero) and zero > 0):
        return 0.0, 0.0
    i = int(np.nanargmin(costs))
    best = grid[i]
    if 0 < i < len(grid) - 1 and np.all(np.isfinite(costs[i - 1:i + 2])):
        c0, c1, c2 = costs[i - 1:i + 2]
        curvature = c0 - 2 * c1 + c2
        if curvature > 0:
            best += 0.5 * (c0 - c2) / curvature * step
    gain = 1.0 - _offset_cost(t, pairing, best, reliability, span) / zero
    near = 8  # two frames, in quarter-frame steps
    clear = (near <= i < len(grid) - near and gain >= min_gain and
             min(costs[i - near], costs[i + near]) >= costs[i] * (1.0 + min_gain / 2))
    return (float(best) if clear else 0.0), float(gain)


def fit_skeleton_rig(takes, reference: int | None = None, model=None, inlier_threshold: float | None = None,
                     max_offset_ms: float = 200.0, min_offset_gain: float = 0.02, jointly: bool = True,
                     skip_failed: bool = False) -> RigCalibration:
    """Every sensor of one or more takes ({sensor id: SkeletonTrack} each: the same people, the
    sensors unmoved between takes) in the reference sensor's frame (default: the sensor in most
    takes, the lowest id among them), from the skeletons they saw at once, jointly:

    1. each sensor against the reference on their pooled simultaneous frames: RANSAC on the joints
       both track (`calibrate_from_skeletons`), then weighted least squares;
    2. per take, the sensor's time offset against the reference, sub-frame, within
       +-`max_offset_ms`, from the joints' trajectories (its frames interpolated at the reference's
       times shifted); kept at 0 unless the cost has a clear minimum at least `min_offset_gain`
       below no shift (a person standing still leaves it unobservable);
    3. weights: Tracked joints only, by reliability (torso over limbs, `RELIABILITY`), by distance
       from the sensors, and down-weighted by their residual (Cauchy, `ROBUST_SCALE_M`);
    4. with three sensors or more, each sensor refitted to the others' consensus (every other
       sensor's joints, shifted by its offset, in the reference frame): all views constrain all.

    The report gives per sensor the frames, correspondences, the offset per take (ms), the fit's
    RMS and the median distance of its Tracked joints from the reference's; and per joint the median
    residual over the sensors. A sensor that cannot be fitted raises ValueError naming it, or with
    `skip_failed` is left out of the poses with its reason in the report."""
    takes = [dict(t) for t in takes if len(t) >= 2]
    if not takes:
        raise ValueError("skeletons: no take with two sensors or more")
    counts: dict[int, int] = {}
    for t in takes:
        for sensor in t:
            counts[sensor] = counts.get(sensor, 0) + 1
    reference = min(counts, key=lambda c: (-counts[c], c)) if reference is None else reference
    if reference not in counts:
        raise ValueError(f"skeletons: the reference sensor {reference} is in none of the takes")
    model = model or _core.kinect_v2()
    n = next(iter(takes[0].values())).positions.shape[2]
    names = model.joint_names if len(model.joint_names) == n else [str(j) for j in range(n)]
    reliability = _reliability(model, n)
    options = {} if inlier_threshold is None else {"inlier_threshold": inlier_threshold}
    max_offset_us = max_offset_ms * 1000.0
    sensors = sorted(set(counts) - {reference})
    # Per sensor, per take it shares with the reference: its pairing and its time offset (us).
    pairings = {s: {k: _Pairing(t[reference], t[s]) for k, t in enumerate(takes) if reference in t and s in t}
                for s in sensors}
    offsets: dict[int, dict[int, float]] = {s: {k: 0.0 for k in pairings[s]} for s in sensors}
    gains: dict[int, dict[int, float]] = {s: {k: 0.0 for k in pairings[s]} for s in sensors}
    poses = {reference: _core.Transform()}
    failed = {}
    for s in list(sensors):
        try:
            if not pairings[s]:
                raise ValueError(f"sensor {s} is never in a take with the reference sensor {reference}")
            ps = list(pairings[s].values())
            frames = [(p.a, p.sa) + p.at(0.0) for p in ps]
            a, sa, b, sb = (np.concatenate([f[i] for f in frames]) for i in range(4))
            if not ((sa == 2) & (sb == 2)).any():
                raise ValueError(f"sensor {s} shares no simultaneous frames with a body with sensor {reference}")
            t = _core.calibrate_from_skeletons(np.nan_to_num(a), sa, np.nan_to_num(b), sb, **options)
        except ValueError as exc:
            if not skip_failed:
                raise
            failed[s] = {"error": str(exc)}
            sensors.remove(s)
            continue
        for _ in range(2):  # the offsets with the pose fixed, then the pose with the offsets fixed
            for k, p in pairings[s].items():
                offsets[s][k], gains[s][k] = _best_offset(t, p, reliability, max_offset_us, min_offset_gain)
            t = _refit(t, *_correspondences(ps, list(offsets[s].values()), reliability)[:3])
        poses[s] = t
    if jointly and len(sensors) >= 2:  # each sensor against the consensus of all the others
        for _ in range(2):
            for s in sensors:
                a_all, b_all, w_all = [], [], []
                for k, p in pairings[s].items():
                    b, sb = p.at(offsets[s][k])
                    views, weights = [p.a], [np.where(p.sa == 2, _distance_weight(p.a), 0.0)]
                    for o in sensors:
                        if o != s and k in pairings[o]:
                            ob, osb = pairings[o][k].at(offsets[o][k])
                            views.append(poses[o].apply(ob.reshape(-1, 3)).reshape(ob.shape))
                            weights.append(np.where(osb == 2, _distance_weight(ob), 0.0))
                    wsum = np.sum(weights, axis=0)
                    target = np.einsum("kfn,kfnc->fnc", np.array(weights), np.array(views)) / \
                        np.where(wsum > 0, wsum, 1.0)[..., None]
                    ok = (wsum > 0) & (sb == 2)
                    a_all.append(target[ok])
                    b_all.append(b[ok])
                    w_all.append((reliability[None, :] * _distance_weight(b))[ok])
                poses[s] = _refit(poses[s], np.concatenate(a_all), np.concatenate(b_all), np.concatenate(w_all), 2)
    report: dict = {"method": "skeletons", "reference": reference, "takes": len(takes),
                    "sensors": {str(s): why for s, why in failed.items()}}
    per_joint: list[list] = [[] for _ in range(n)]
    warnings = []
    for s in sensors:
        ps = list(pairings[s].values())
        a, b, w, joints = _correspondences(ps, list(offsets[s].values()), reliability)
        t = poses[s]
        d = np.linalg.norm(t.apply(b) - a, axis=-1)
        for j in range(n):
            per_joint[j] += d[joints == j].tolist()
        used = d < 2 * ROBUST_SCALE_M
        report["sensors"][str(s)] = {
            "frames": int(sum(len(p.times) for p in ps)), "takes": len(ps), "correspondences": int(len(d)),
            "used": int(used.sum()), "rms_m": float(t.rms),
            "median_distance_m": float(np.median(d)) if len(d) else float("nan"),
            "time_offset_ms": [round(o / 1000.0, 2) for o in offsets[s].values()],
            "time_offset_gain": [round(g, 4) for g in gains[s].values()]}
        if t.rms > MAX_SKELETON_RMS_M:
            warnings.append(f"sensor {s}: the residual ({t.rms * 100:.1f} cm) is larger than Kinect noise explains")
        if used.sum() < MIN_SKELETON_INLIER_FRACTION * len(d):
            warnings.append(f"sensor {s}: only {int(used.sum())} of {len(d)} correspondences agree")
    report["per_joint_median_mm"] = {names[j]: float(np.median(v) * 1000) for j, v in enumerate(per_joint) if v}
    return RigCalibration(reference, poses, report, warnings)


def takes_of_files(paths) -> list[dict]:
    """Skeleton files as takes ({sensor id: SkeletonTrack}), each sensor's id from its file as
    `mvmocap replay` numbers them. NTU files are grouped by their sample name (the files that differ
    only in the camera); other files (.rec, .csv, Azure Kinect .json, unnamed .skeleton) join one
    take in the order given until a file brings a sensor the take already has, which starts the
    next take."""
    ntu: dict[str, list] = {}
    takes: list[dict] = []
    current: dict = {}
    for index, path in enumerate(map(Path, paths)):
        n = parse_name(path) if path.suffix.lower() == ".skeleton" else None
        if n is not None:
            ntu.setdefault(n.sample, []).append(path)
            continue
        tracks = load_tracks([path])
        if path.suffix.lower() in (".skeleton", ".json"):  # no id in the file: its place in the list
            tracks[0].sensor_id = index
        if current and set(current) & {t.sensor_id for t in tracks}:
            takes.append(current)
            current = {}
        current.update({t.sensor_id: t for t in tracks})
    if current:
        takes.append(current)
    return [{t.sensor_id: t for t in load_tracks(files)} for files in ntu.values()] + takes


def calibrate_skeleton_rig(paths, inlier_threshold: float | None = None, model=None) -> RigCalibration:
    """Every sensor of skeleton recordings (.rec, .skeleton, .csv, Azure Kinect .json; one take or
    several of one rig) put into the first file's sensor's frame (`fit_skeleton_rig`). Each sensor's
    id comes from its file, as `mvmocap replay` numbers them (an NTU camera number, a recording's
    sensor ids, a CSV's sensor_id column; else the file's place in the list). Sensors of different
    models (Kinect v2 and Azure Kinect) are fitted on the joints both have (`mm.joint_mapping`), in
    the first sensor's model; the result's `models` then names each sensor's."""
    takes = takes_of_files(paths)
    sensors = {s for t in takes for s in t}
    if len(sensors) < 2:
        raise ValueError("--skeletons: the recordings hold one sensor; a rig needs two or more")
    models = {}
    for take in takes:
        for sensor, track in take.items():
            own = model_of_joints(track.positions.shape[2], f"--skeletons: sensor {sensor}")
            if models.setdefault(sensor, own).name != own.name:
                raise ValueError(f"--skeletons: sensor {sensor} is {models[sensor].name} in one take and {own.name} "
                                 "in another")
    first = next(iter(takes[0]))
    if model is None:
        model = models[first]
    takes = [{s: t if models[s].name == model.name else in_model(t, models[s], model) for s, t in take.items()}
             for take in takes]
    result = fit_skeleton_rig(takes, reference=first, model=model, inlier_threshold=inlier_threshold)
    if len({m.name for m in models.values()}) > 1:
        result.models = {s: m.name for s, m in sorted(models.items())}
    return result


def calibrate_clouds(reference_cloud, sensor_cloud, pairs=None, floor: bool = False, **icp_options) -> Calibration:
    """The sensor's pose from its depth cloud and the reference sensor's (files), refined by ICP from
    the picked point pairs' fit (a file) when given; with `floor`, also a floor-aligned world.
    `icp_options`: mvmocap.icp's (method, voxel_size, max_correspondence_distance, min_fitness)."""
    ref, sen = _core.read_point_cloud(reference_cloud), _core.read_point_cloud(sensor_cloud)
    report, init = {}, None
    if pairs:
        ref_points, sen_points = read_pairs(pairs)
        init = _core.rigid_transform(sen_points, ref_points)
        report["pairs"] = {"count": int(len(ref_points)), "rms_m": float(init.rms)}
    result = _core.icp(sen, ref, init=init, **icp_options)
    t = result.T_target_source
    report.update(method=f"icp {icp_options.get('method', 'point_to_plane')}", fitness=result.fitness,
                  rmse_m=result.rmse, iterations=result.iterations)
    warnings = []
    if result.fitness < MIN_CLOUD_FITNESS:
        warnings.append(f"only {result.fitness:.0%} of the sensor's points found a match: check the overlap")
    if init is not None:
        moved = np.linalg.norm((init.inverse() @ t).translation)
        if moved > MAX_ICP_MOVE_FROM_PAIRS_M:
            warnings.append(f"ICP moved {moved:.2f} m away from the picked pairs' fit: check the pairs")
    floor_world = None
    if floor:
        normal, offset, inliers = _core.find_floor(ref)
        floor_world = _core.floor_aligned_world(normal, offset)
        report["floor"] = {"sensor_height_m": float(offset), "inliers": int(inliers)}
    return Calibration(t, report, warnings, floor_world)
