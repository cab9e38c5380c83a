"""Measures of a fused (or single-sensor) skeleton sequence, with and without ground truth.

All take world-frame arrays in metres and return millimetres; NaN entries (joints nobody gave)
are left out of the means.
"""

from __future__ import annotations

import numpy as np

from . import _core

__all__ = ["LEG_BONES", "mpjpe_mm", "bone_error_mm", "jitter_mm_s2", "disagreement_mm", "compare_methods"]

#: The paper's Fig. 10 pair: the right thigh and shin.
LEG_BONES = (("HipRight", "KneeRight"), ("KneeRight", "AnkleRight"))


def mpjpe_mm(positions: np.ndarray, truth: np.ndarray, per_joint: bool = False):
    """Mean per-joint position error against the truth, (F, N, 3) each: overall, or (N,) per joint."""
    error = np.linalg.norm(positions - truth, axis=-1) * 1000.0
    with np.errstate(all="ignore"):
        return np.nanmean(error, axis=0) if per_joint else float(np.nanmean(error))


def bone_error_mm(positions: np.ndarray, model, profile, bones=None, per_bone: bool = False):
    """Mean |length - the profile's length| over frames for (parent, child) bones (names or
    indices; default: every bone), mm; per_bone: a dict bone -> (mean, spread over time)."""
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


def compare_methods(positions, states, model, profile=None, truth=None, methods=None, fps: float = 30.0,
                    sensor_positions=None, single_sensors: bool = True, fused: dict | None = None) -> dict:
    """Fuses (F, K, N, 3) / (F, K, N) with each method and measures the result: a dict
    name -> {"mpjpe_mm", "leg_bone_error_mm", "bone_error_mm", "jitter_mm_s2", "tracked_fraction"}
    (the ones the inputs allow), plus "sensor k" rows for each sensor alone. Methods that need
    what is not given (a profile, sensor positions) are left out. `fused`, if given, receives each
    row's (F, N, 3) positions."""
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
        if method in ("best_view", "robust"):
            if sensor_positions is None:
                continue
            kwargs["sensor_positions"] = sensor_positions
        if _core.method_needs_profile(method) and profile is None:
            continue
        fuser = _core.Fuser(model, profile if _core.method_needs_profile(method) else None, method, **kwargs)
        out = fuser.fuse_batch(positions, states)
        rows[method] = measure(method, out.positions, out.states)
    if single_sensors:
        for k in range(positions.shape[1]):
            p = np.where(states[:, k, :, None] > 0, positions[:, k], np.nan)
            rows[f"sensor {k}"] = measure(f"sensor {k}", p, states[:, k])
    return rows
