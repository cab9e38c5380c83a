"""Measures of a fused (or single-sensor) skeleton sequence, with and without ground truth.

All take world-frame arrays in metres and return millimetres; NaN entries (joints nobody gave)
are left out of the means.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..io.tracks import model_of_joints, single_body

__all__ = ["LEG_BONES", "BOTH_LEGS", "mpjpe_mm", "bone_error_mm", "jitter_mm_s2", "disagreement_mm", "bone_spread_mm",
           "distance_to_views_mm", "coverage", "recording_views", "compare_methods", "recording_report",
           "tracks_report", "profile_in"]

#: The paper's Fig. 10 pair: the right thigh and shin.
LEG_BONES = (("HipRight", "KneeRight"), ("KneeRight", "AnkleRight"))
#: Both thighs and shins: the real-data measure of how steady the fused bones are.
BOTH_LEGS = (("HipLeft", "KneeLeft"), ("KneeLeft", "AnkleLeft")) + LEG_BONES


def mpjpe_mm(positions: np.ndarray, truth: np.ndarray, per_joint: bool = False):
    """Mean per-joint position error against the truth, (F, N, 3) each: overall, or (N,) per joint."""
    error = np.linalg.norm(positions - truth, axis=-1) * 1000.0
    with np.errstate(all="ignore"):
        return np.nanmean(error, axis=0) if per_joint else float(np.nanmean(error))


def bone_error_mm(positions: np.ndarray, model, profile, bones=None, per_bone: bool = False):
    """Mean |length - the profile's length| over frames for (parent, child) bones (names or
    indices; default: every bone), mm; per_bone: a dict bone -> (mean, spread over time)."""
    if positions.shape[-2] != model.num_joints:
        raise ValueError(f"positions: {positions.shape[-2]} joints per body, but the model '{model.name}' has "
                         f"{model.num_joints}")
    if profile.model.name != model.name:
        raise ValueError(f"profile: a profile of '{profile.model.name}' for positions of '{model.name}' "
                         "(mvmocap.evaluate.profile_in maps one into the other)")
    bones = model.bones if bones is None else [
        (model.index(a) if isinstance(a, str) else a, model.index(b) if isinstance(b, str) else b) for a, b in bones]
    out = {}
    for parent, child in bones:
        lengths = np.linalg.norm(positions[:, child] - positions[:, parent], axis=-1)
        e = np.abs(lengths - profile.bone_lengths[child]) * 1000.0
        ok = np.isfinite(e)
        out[(model.joint_names[parent], model.joint_names[child])] = (
            float(e[ok].mean()) if ok.any() else float("nan"), float(lengths[ok].std() * 1000.0) if ok.any() else float("nan"))
    if per_bone:
        return out
    means = [m for m, _ in out.values() if np.isfinite(m)]
    return float(np.mean(means)) if means else float("nan")


def jitter_mm_s2(positions: np.ndarray, fps: float) -> float:
    """Mean magnitude of the second difference of every joint's track, times fps^2: mm/s^2."""
    accel = np.linalg.norm(positions[2:] - 2 * positions[1:-1] + positions[:-2], axis=-1) * fps**2 * 1000.0
    with np.errstate(all="ignore"):
        return float(np.nanmean(accel))


def disagreement_mm(positions: np.ndarray, states: np.ndarray) -> float:
    """Without ground truth: mean distance between the sensors' estimates of a joint (K >= 2 of
    them tracking it), (F, K, N, 3) world frame and (F, K, N)."""
    k = positions.shape[1]
    total, count = 0.0, 0
    for a in range(k):
        for b in range(a + 1, k):
            both = (states[:, a] > 0) & (states[:, b] > 0)
            d = np.linalg.norm(positions[:, a] - positions[:, b], axis=-1)[both]
            total += d.sum()
            count += d.size
    return float(total / count * 1000.0) if count else float("nan")


def bone_spread_mm(positions: np.ndarray, model, bones=BOTH_LEGS) -> float:
    """Without ground truth or profile: the standard deviation over time of each bone's length,
    averaged over the (parent, child) bones (default: both legs), mm. (F, N, 3), NaN where a joint
    is missing; a bone seen in fewer than two frames is left out."""
    spreads = []
    for a, b in bones:
        lengths = np.linalg.norm(positions[:, model.index(b)] - positions[:, model.index(a)], axis=-1)
        lengths = lengths[np.isfinite(lengths)]
        if len(lengths) >= 2:
            spreads.append(lengths.std() * 1000.0)
    return float(np.mean(spreads)) if spreads else float("nan")


def distance_to_views_mm(fused: np.ndarray, positions: np.ndarray, states: np.ndarray) -> float:
    """The fused joints' mean distance to the sensors' Tracked estimates of them, mm: how far the
    fusion moved away from what was seen (smoothing the motion away raises it). fused (F, N, 3),
    views (F, K, N, 3) and (F, K, N) in the same frame."""
    d = np.linalg.norm(positions - fused[:, None], axis=-1)
    ok = (states == 2) & np.isfinite(d)
    return float(d[ok].mean() * 1000.0) if ok.any() else float("nan")


def coverage(fused_states: np.ndarray, states: np.ndarray) -> float:
    """The fraction of joints fused (not NotTracked) in the frames in which some sensor saw the
    body: fused (F, N), views (F, K, N)."""
    seen = (states > 0).any(axis=(1, 2))
    return float(np.mean(fused_states[seen] > 0)) if seen.any() else float("nan")


def recording_views(rec, rig, tolerance_ms: float | None = None):
    """The sensors' views of the fused person in a server recording, in the world frame, frame by
    frame: (F, K, N, 3) positions, (F, K, N) states and the K sensor ids, F the fused frames.

    A sensor's capture time on the server's clock is its timestamp plus the minimum over the
    recording of (received - timestamp), as the server estimates it (over the whole file here, not
    a sliding window: fine while the clocks drift by less than the tolerance). For every fused
    frame, each sensor's frame captured closest to it, within `tolerance_ms` (default: 0.45 of the
    median fused frame interval, so that a frame can only match its own instant), enters, moved by
    the rig's pose; of several bodies, the one whose centre is nearest the fused body 0's. A sensor
    that has no frame there, or is not in the rig, enters as NotTracked; one of another skeleton
    model than the fused frames (the rig's, or its joint count's) on the joints both name alike."""
    fused = [f for f in rec.frames if f.sensor_id == _core.FUSED_SENSOR_ID]
    sensors = sorted({f.sensor_id for f in rec.frames if f.sensor_id != _core.FUSED_SENSOR_ID and f.sensor_id in rig.poses})
    if not fused or not sensors:
        raise ValueError("recording: needs fused frames and frames of at least one sensor in the rig")
    n = fused[0].positions.shape[1]
    times = np.array([f.timestamp_us for f in fused], dtype=np.int64)
    positions = np.full((len(fused), len(sensors), n, 3), np.nan)
    states = np.zeros((len(fused), len(sensors), n), dtype=np.uint8)
    if tolerance_ms is not None:
        half = tolerance_ms * 1000.0
    else:
        half = 0.45 * float(np.median(np.diff(times))) if len(times) > 1 else 6000.0
    poses = rig.poses
    fused_model = _sensor_model(rec, _core.FUSED_SENSOR_ID, rig)
    for k, sensor in enumerate(sensors):
        own = [(r, f) for r, f in zip(rec.received_us, rec.frames) if f.sensor_id == sensor]
        offset = min(int(r) - f.timestamp_us for r, f in own)
        # A sensor of another model than the fused frames' enters on the joints they share (by name).
        mapping = _core.joint_mapping(_sensor_model(rec, sensor, rig), fused_model)
        shared = mapping >= 0
        for received, f in own:
            fp, fs = f.positions, f.states
            if fp.shape[0] == 0:
                continue
            if fp.shape[1] != n:
                fp, fs = np.full((len(fp), n, 3), np.nan), np.zeros((len(fs), n), np.uint8)
                fp[:, shared], fs[:, shared] = f.positions[:, mapping[shared]], f.states[:, mapping[shared]]
            i = int(np.searchsorted(times, f.timestamp_us + offset))
            near = [j for j in (i - 1, i) if 0 <= j < len(times) and abs(times[j] - f.timestamp_us - offset) <= half]
            if not near:
                continue
            j = min(near, key=lambda j: abs(times[j] - f.timestamp_us - offset))
            target = fused[j]
            if target.positions.shape[0] == 0:
                continue
            world = poses[sensor].apply(fp.reshape(-1, 3)).reshape(fp.shape)
            centre = np.nanmean(np.where(target.states[0][:, None] > 0, target.positions[0], np.nan), axis=0)
            tracked = fs > 0
            centres = np.array([np.nanmean(np.where(tracked[b][:, None], world[b], np.nan), axis=0) if tracked[b].any()
                                else np.full(3, np.inf) for b in range(len(world))])
            b = int(np.argmin(np.linalg.norm(centres - centre, axis=1)))
            positions[j, k] = world[b]
            states[j, k] = fs[b]
    return positions, states, sensors


def compare_methods(positions, states, model, profile=None, truth=None, methods=None, fps: float = 30.0,
                    sensor_positions=None, single_sensors: bool = True, fused: dict | None = None,
                    skipped: dict | None = None, rigid: bool = False) -> dict:
    """Fuses (F, K, N, 3) / (F, K, N) with each method and measures the result: a dict
    name -> {"mpjpe_mm", "leg_bone_error_mm", "bone_error_mm", "jitter_mm_s2", "tracked_fraction"}
    (the ones the inputs allow), plus "sensor k" rows for each sensor alone. Methods that need
    what is not given (a profile, sensor positions) are left out; `skipped`, if given, receives
    why (method -> reason). `fused`, if given, receives each row's (F, N, 3) positions. With
    `rigid` (and a profile), each method also fused with rigid=True, as "<method> rigid" rows."""
    methods = list(_core.methods()) if methods is None else list(methods)
    leg = LEG_BONES if model.name == "kinect_v2" else None
    rows = {}

    def measure(name, fused_positions, fused_states):
        if fused is not None:
            fused[name] = fused_positions
        row = {"tracked_fraction": float(np.mean(fused_states > 0)),
               "jitter_mm_s2": jitter_mm_s2(fused_positions, fps)}
        if truth is not None:
            row["mpjpe_mm"] = mpjpe_mm(fused_positions, truth)
        if profile is not None:
            row["bone_error_mm"] = bone_error_mm(fused_positions, model, profile)
            if leg:
                row["leg_bone_error_mm"] = bone_error_mm(fused_positions, model, profile, leg)
        return row

    for method in methods:
        kwargs = {}
        if method == "best_view":
            if sensor_positions is None:
                if skipped is not None:
                    skipped[method] = "no sensor positions"
                continue
            kwargs["sensor_positions"] = sensor_positions
        if _core.method_needs_profile(method) and profile is None:
            if skipped is not None:
                skipped[method] = "no body profile"
            continue
        fuser = _core.Fuser(model, profile if _core.method_needs_profile(method) else None, method, **kwargs)
        out = fuser.fuse_batch(positions, states)
        rows[method] = measure(method, out.positions, out.states)
        if rigid and profile is not None:
            out = _core.Fuser(model, profile, method, rigid=True, **kwargs).fuse_batch(positions, states)
            rows[f"{method} rigid"] = measure(f"{method} rigid", out.positions, out.states)
    if single_sensors:
        for k in range(positions.shape[1]):
            p = np.where(states[:, k, :, None] > 0, positions[:, k], np.nan)
            rows[f"sensor {k}"] = measure(f"sensor {k}", p, states[:, k])
    return rows


def _bones_row(positions: np.ndarray, model, profile, fps: float) -> dict:
    """One body's frames (F, N, 3) against the profile: bone errors, the leg bones' spread, jitter."""
    bones = bone_error_mm(positions, model, profile, per_bone=True).values()
    legs = bone_error_mm(positions, model, profile, LEG_BONES, per_bone=True).values()  # by name: any model
    with np.errstate(all="ignore"):
        return {"frames": int(len(positions)),
                "bone_error_mm": float(np.nanmean([m for m, _ in bones])),
                "leg_bone_error_mm": float(np.nanmean([m for m, _ in legs])),
                "leg_bone_spread_mm": float(np.nanmean([sd for _, sd in legs])),
                "jitter_mm_s2": jitter_mm_s2(positions, fps)}


def profile_in(profile, model):
    """The profile in another skeleton model: each of `model`'s bones takes the length of the
    profile's bone between the joints of the same names (`mm.joint_mapping`), NaN where the
    profile's model has no such bone. The profile itself when its model is `model`."""
    if profile.model.name == model.name:
        return profile
    mapping = _core.joint_mapping(profile.model, model)  # model's joint -> the profile model's, or -1
    theirs = set(profile.model.bones)
    lengths = np.full(model.num_joints, np.nan)
    for parent, child in model.bones:
        if mapping[parent] >= 0 and (int(mapping[parent]), int(mapping[child])) in theirs:
            lengths[child] = profile.bone_lengths[mapping[child]]
    return _core.BodyProfile(model, lengths)


def _sensor_model(rec, sensor: int, rig=None):
    """A sensor's (or the fused frames') skeleton model in a recording: the rig's, where it names
    one, else the built-in model of its frames' joint count (ValueError naming the sensor)."""
    name = "the fused frames" if sensor == _core.FUSED_SENSOR_ID else f"sensor {sensor}"
    if rig is not None and sensor in rig.models:
        return _core.SkeletonModel.named(rig.models[sensor])
    joints = next(f.positions.shape[1] for f in rec.frames if f.sensor_id == sensor)
    return model_of_joints(joints, f"recording, {name}")


def recording_report(rec, profile, fps: float = 30.0, rig=None) -> dict:
    """A recording measured without ground truth: the fused body's and each sensor's bone lengths
    against the profile (mean error, the leg bones' spread over time) and jitter, per row ("fused",
    "sensor k"); with the rig, also how far the sensors' views of the fused person lie apart (mm).
    Each row in its own skeleton model (its joint count, or the rig's model), the profile mapped
    into it by joint names; a sensor that never saw a body gets a row of NaNs."""
    rows = {}
    for sensor in sorted(set(rec.sensor_ids.tolist())):
        _, _, positions, _ = rec.stack(sensor)
        name = "fused" if sensor == _core.FUSED_SENSOR_ID else f"sensor {sensor}"
        model = _sensor_model(rec, sensor, rig)
        if positions.shape[1]:
            rows[name] = {"model": model.name, **_bones_row(positions[:, 0], model, profile_in(profile, model), fps)}
        else:
            nan = float("nan")
            rows[name] = {"model": model.name, "frames": int(len(positions)), "bone_error_mm": nan,
                          "leg_bone_error_mm": nan, "leg_bone_spread_mm": nan, "jitter_mm_s2": nan,
                          "note": "never saw a body"}
    report = {"ground_truth": False, "methods": rows}
    if rig is not None:
        views, view_states, sensors = recording_views(rec, rig)
        report["disagreement_mm"] = disagreement_mm(views, view_states)
        report["disagreement_sensors"] = sensors
    return report


def tracks_report(tracks, profile, fps: float = 30.0) -> dict:
    """Skeleton files' sensors (SkeletonTracks: NTU, CSV, Azure Kinect JSON) measured as
    `recording_report` measures a recording's, each sensor's body where it sees exactly one."""
    rows = {}
    for t in tracks:
        pos, st = single_body(t)
        model = model_of_joints(pos.shape[1], f"sensor {t.sensor_id}")
        rows[f"sensor {t.sensor_id}"] = {"model": model.name, **_bones_row(np.where(st[..., None] > 0, pos, np.nan),
                                                                          model, profile_in(profile, model), fps)}
    return {"ground_truth": False, "methods": rows}
