"""A straightforward vectorised NumPy implementation of the confidence fusion.

It mirrors the C++ core's 'average', 'state', 'bone_length' and 'physical' methods formula by
formula (docs/method.md). It exists as an independent oracle for the tests and as the baseline
of ``bench/fusion.py``; use :class:`mvmocap.Fuser` for real work.
"""

from __future__ import annotations

import json

import numpy as np

from .. import _core
from .._core import BodyProfile, SkeletonModel

_MIN_IN_PLANE = 0.5


def _kernel(name: str, error: np.ndarray, scale: float) -> np.ndarray:
    x = error / scale
    if name == "inverse":
        return 1.0 / (1.0 + x)
    if name == "cauchy":
        return 1.0 / (1.0 + x * x)
    if name == "gaussian":
        return np.exp(-x * x)
    raise ValueError(f"unknown kernel {name!r}")


class _ModelData:
    """The parts of a skeleton model's JSON the formulas need, as index arrays."""

    def __init__(self, model: SkeletonModel):
        doc = json.loads(model.to_json())
        names = [j["name"] for j in doc["joints"]]
        idx = {n: i for i, n in enumerate(names)}
        self.parents = np.asarray(model.parents)
        order = [model.root]
        for j in order:
            order.extend(c for c in range(len(names)) if self.parents[c] == j)
        self.order = order
        self.frames = {name: (idx[f["up"][0]], idx[f["up"][1]], idx[f["right"][0]], idx[f["right"][1]])
                       for name, f in doc["frames"].items()}
        self.angles = []
        for a in doc["angles"]:
            self.angles.append({
                "joint": idx[a["joint"]],
                "kind": a["kind"],
                "joints": [idx[j] for j in a["joints"]],
                "frame": a.get("frame"),
                "axis": a.get("axis"),
                "sign": float(a.get("sign", 1)),
            })


def _frame(p, s, ids):
    up_from, up_to, right_from, right_to = ids
    valid = (s[..., up_from] > 0) & (s[..., up_to] > 0) & (s[..., right_from] > 0) & (s[..., right_to] > 0)
    up = p[..., up_to, :] - p[..., up_from, :]
    right = p[..., right_to, :] - p[..., right_from, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        up_norm = np.linalg.norm(up, axis=-1)
        up = up / up_norm[..., None]
        r = right - np.sum(right * up, axis=-1)[..., None] * up
        r_norm = np.linalg.norm(r, axis=-1)
        valid &= (up_norm > 1e-9) & (r_norm > 0.1 * np.linalg.norm(right, axis=-1)) & (r_norm > 1e-9)
        r = r / r_norm[..., None]
    forward = np.cross(up, r)
    return {"up": up, "right": r, "forward": forward}, valid


def joint_angles_rad(p: np.ndarray, s: np.ndarray, data: _ModelData) -> np.ndarray:
    """(..., N, 3), (..., N) -> (..., A) radians, NaN where undefined."""
    frames = {name: _frame(p, s, ids) for name, ids in data.frames.items()}
    out = np.full(p.shape[:-2] + (len(data.angles),), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i, a in enumerate(data.angles):
            js = a["joints"]
            ok = np.all([s[..., j] > 0 for j in js], axis=0)
            if a["kind"] == "elevation":
                axes, fvalid = frames[a["frame"]]
                d = p[..., js[1], :] - p[..., js[0], :]
                y = a["sign"] * np.sum(d * axes[a["axis"]], axis=-1)
                x = -np.sum(d * axes["up"], axis=-1)
                dd = np.sum(d * d, axis=-1)
                ok &= fvalid & (x * x + y * y >= _MIN_IN_PLANE**2 * dd) & (dd > 0)
                theta = np.arctan2(y, x)
            elif a["kind"] == "inclination":
                axes, fvalid = frames[a["frame"]]
                d = p[..., js[1], :] - p[..., js[0], :]
                y = a["sign"] * np.sum(d * axes[a["axis"]], axis=-1)
                dd = np.sum(d * d, axis=-1)
                ok &= fvalid & (dd > 0)
                theta = np.arctan2(y, np.sqrt(np.maximum(dd - y * y, 0.0)))
            else:
                u = p[..., js[1], :] - p[..., js[0], :]
                v = p[..., js[2], :] - p[..., js[1], :]
                uv = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
                cr = np.cross(u, v)
                sin_part = np.linalg.norm(cr, axis=-1)
                theta = np.arctan2(sin_part, np.sum(u * v, axis=-1))
                ok &= uv > 0
                if a["kind"] == "signed_hinge":
                    axes, fvalid = frames[a["frame"]]
                    straight = sin_part <= 1e-12 * uv
                    along = np.sum(cr * axes[a["axis"]], axis=-1) / sin_part
                    ok &= fvalid & (straight | (np.abs(along) >= _MIN_IN_PLANE))
                    theta = np.where(straight, theta, a["sign"] * np.copysign(theta, along))
            out[..., i] = np.where(ok, theta, np.nan)
    return out


def fuse_batch(model: SkeletonModel, profile: BodyProfile | None, method: str, positions: np.ndarray,
               states: np.ndarray, *, options=None, data: _ModelData | None = None):
    """positions (F, K, N, 3), states (F, K, N) -> (fused (F, N, 3), states (F, N), weights (F, K, N)).
    options: a ConfidenceOptions (the core's defaults when None)."""
    if method not in ("average", "state", "bone_length", "physical"):
        raise ValueError(f"method: the reference implements average, state, bone_length, physical, not {method!r}")
    o = options or _core.ConfidenceOptions()
    data = data or _ModelData(model)
    p = np.asarray(positions, dtype=np.float64)
    s = np.asarray(states).astype(np.int64)
    sw = np.asarray(o.state_weights, dtype=np.float64)
    if method == "average":
        w = (s > 0).astype(np.float64)
    else:
        w = sw[s]
    if method in ("bone_length", "physical"):
        lengths = profile.bone_lengths
        bone = np.ones(s.shape)
        for j in data.order[1:]:
            parent = data.parents[j]
            l = np.linalg.norm(p[..., j, :] - p[..., parent, :], axis=-1)
            own = _kernel(o.bone_kernel, np.abs(lengths[j] - l), o.bone_scale)
            use = (s[..., j] > 0) & (s[..., parent] > 0) & ~np.isnan(lengths[j])
            bone[..., j] = bone[..., parent] * np.where(use, own, 1.0)
        w = w * bone
    if method == "physical":
        ranges = profile.angle_ranges
        theta = joint_angles_rad(p, s, data)
        rom = np.ones(s.shape)
        for i, (a, name) in enumerate(zip(data.angles, model.angle_names)):
            lo, hi = np.radians(ranges[name][0]), np.radians(ranges[name][1])
            if hi - lo >= 2 * np.pi:
                continue
            t = theta[..., i]
            wrapped = lo + np.mod(t - lo, 2 * np.pi)
            above, below = wrapped - hi, lo + 2 * np.pi - wrapped
            term = np.where(above <= below,
                            _kernel(o.rom_kernel, np.degrees(above), o.rom_scale_above_deg),
                            _kernel(o.rom_kernel, np.degrees(below), o.rom_scale_below_deg))
            inside = np.isnan(t) | (wrapped <= hi)
            rom[..., a["joint"]] *= np.where(inside, 1.0, term)
        for j in data.order[1:]:
            rom[..., j] *= rom[..., data.parents[j]]
        w = w * rom
    w = np.where(s > 0, w, 0.0)
    total = w.sum(axis=-2)  # (F, N)
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.where(total[..., None, :] > 0, w / total[..., None, :], 0.0)
    fused = np.einsum("fkn,fknc->fnc", norm, np.where(s[..., None] > 0, p, 0.0))
    fused[total <= 0] = np.nan
    fused_states = np.where(total > 0, np.max(np.where(w > 0, s, 0), axis=-2), 0).astype(np.uint8)
    return fused, fused_states, norm
