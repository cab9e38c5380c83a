"""A recorded take fused whole: its sensors' tracks into the world frame, their bodies associated
into persons, each person fused with every method and measured without ground truth."""

from __future__ import annotations

import time

import numpy as np

from .. import _core
from ..analysis import evaluate
from ..io.tracks import SkeletonTrack, timeline
from .association import ASSOCIATION_GATE_M, BodyTrack, associate, body_tracks

__all__ = ["fuse_sample"]


def fuse_sample(tracks: dict[int, SkeletonTrack], poses: dict, model, methods, profile=None,
                rigid: bool = False) -> dict:
    """Fuses one sample (a take): `tracks` (sensor id -> its frames in camera space) into the world
    with `poses` (sensor id -> T_world_sensor; sensors without a pose are left out), bodies
    associated into persons (`association.associate`), each fused with every method (with `rigid`,
    bone-consistent output), with `profile` or else one measured from all its views pooled.
    Returns {"arrays": per method positions (F, P, N, 3), states (F, P, N), confidence (F, P, N);
    times_us (F,), sensors (K,), person_sensors (P, K)} and {"measures": a summary row's fields:
    the leg bones' spread over time, the fused joints' distance to the Tracked views, the fraction
    of joints fused, how far the views lie apart}, each averaged over the persons by their frames."""
    tracks = {s: t for s, t in tracks.items() if s in poses}
    if not tracks:
        raise ValueError("none of the sample's sensors is in the rig")
    times, index = timeline(tracks)
    frames, sensors = len(times), sorted(tracks)
    bodies = body_tracks(tracks, index, poses, frames)
    if not bodies:
        raise ValueError("no body in any sensor's frames")
    persons = associate(bodies)
    if len(sensors) >= 2 and all(len({bodies[m].sensor for m in p}) < 2 for p in persons):
        raise ValueError(f"no body seen by two sensors at once (sensors {', '.join(map(str, sensors))}: "
                         f"their bodies lie more than {ASSOCIATION_GATE_M} m apart; check the rig)")
    sensor_positions = np.array([poses[s].translation for s in sensors])
    arrays = _empty_arrays(times, sensors, len(persons), model.num_joints, methods)
    measures = _Measures()
    fusion_seconds = 0.0
    for p, person in enumerate(persons):
        views, states = _views(bodies, person, sensors, frames, model.num_joints)
        arrays["person_sensors"][p] = np.isin(sensors, [bodies[m].sensor for m in person])
        weight = int((states > 0).any(axis=(1, 2)).sum())
        measures.of_views(views, states, model, weight)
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
            measures.of_fused(m, r, views, states, model, weight)
    return {"arrays": arrays, "measures": measures.averaged() | {
        "frames": frames, "persons": len(persons), "sensors_used": len(sensors), "fusion_seconds": fusion_seconds}}


def _empty_arrays(times, sensors, persons: int, n: int, methods) -> dict[str, np.ndarray]:
    frames = len(times)
    arrays: dict[str, np.ndarray] = {"times_us": times, "sensors": np.array(sensors),
                                     "person_sensors": np.zeros((persons, len(sensors)), dtype=bool)}
    for m in methods:
        arrays[f"positions_{m}"] = np.full((frames, persons, n, 3), np.nan, dtype=np.float32)
        arrays[f"states_{m}"] = np.zeros((frames, persons, n), dtype=np.uint8)
        arrays[f"confidence_{m}"] = np.zeros((frames, persons, n), dtype=np.float32)
    return arrays


def _views(bodies: list[BodyTrack], person: list[int], sensors: list[int], frames: int, n: int):
    """One person's views as the fusion takes them: positions (F, K, N, 3), states (F, K, N)."""
    k_of = {s: k for k, s in enumerate(sensors)}
    views = np.zeros((frames, len(sensors), n, 3))
    states = np.zeros((frames, len(sensors), n), dtype=np.uint8)
    for m in person:
        b = bodies[m]
        k = k_of[b.sensor]
        views[b.seen, k], states[b.seen, k] = np.nan_to_num(b.positions[b.seen]), b.states[b.seen]
    return views, states


class _Measures:
    """The measures of a sample's persons, each a mean over them weighted by their frames."""

    def __init__(self):
        self.totals: dict[str, list] = {}

    def add(self, key, value, weight):
        if np.isfinite(value):
            self.totals.setdefault(key, []).append((value, weight))

    def of_views(self, views, states, model, weight):
        nan_views = np.where(states[..., None] > 0, views, np.nan)
        self.add("view_disagreement_mm", evaluate.disagreement_mm(views, states), weight)
        for k in range(views.shape[1]):
            if (states[:, k] > 0).any():
                self.add("views_leg_spread_mm", evaluate.bone_spread_mm(nan_views[:, k], model), weight)

    def of_fused(self, method, result, views, states, model, weight):
        self.add(f"{method}_leg_spread_mm", evaluate.bone_spread_mm(result.positions, model), weight)
        self.add(f"{method}_distance_to_views_mm", evaluate.distance_to_views_mm(result.positions, views, states),
                 weight)
        self.add(f"{method}_coverage", evaluate.coverage(result.states, states), weight)

    def averaged(self) -> dict:
        return {key: float(np.average([v for v, _ in vw], weights=[max(w, 1) for _, w in vw]))
                for key, vw in self.totals.items()}
