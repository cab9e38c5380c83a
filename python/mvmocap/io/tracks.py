"""One sensor's skeleton frames as arrays (`SkeletonTrack`), what every reader returns, and what
is done with them: the model of their joints, several sensors on one timeline, one body picked.

A track's frames are padded to the most bodies seen in any frame (NaN positions, NotTracked
states and body id -1 where a frame has fewer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core

__all__ = ["SkeletonTrack", "model_of_joints", "in_model", "GROUPS", "plain_joint_name", "groups_of",
           "nearest_frames", "timeline", "single_body", "pad_bodies"]


@dataclass
class SkeletonTrack:
    """One sensor's skeleton frames: times_us (F,) int64, body_ids (F, B) int64 (-1: no body),
    positions (F, B, N, 3) metres in the sensor's camera space, states (F, B, N) uint8."""

    times_us: np.ndarray
    body_ids: np.ndarray
    positions: np.ndarray
    states: np.ndarray
    sensor_id: int = 0


def model_of_joints(joints: int, what: str = "the file"):
    """The built-in model with this many joints: Kinect v2 (25) or Azure Kinect (32); ValueError
    naming `what` otherwise."""
    if joints == 25:
        return _core.kinect_v2()
    if joints == 32:
        return _core.azure_kinect()
    raise ValueError(f"{what}: {joints} joints per body, neither Kinect v2 (25) nor Azure Kinect (32)")


def in_model(track: SkeletonTrack, from_model, to_model) -> SkeletonTrack:
    """The track in another skeleton model's joints (`mm.joint_mapping`): a joint `from_model`
    lacks is NotTracked (NaN positions)."""
    mapping = _core.joint_mapping(from_model, to_model)
    have = mapping >= 0
    f, b = track.states.shape[:2]
    positions = np.full((f, b, len(mapping), 3), np.nan)
    states = np.zeros((f, b, len(mapping)), np.uint8)
    positions[:, :, have] = track.positions[:, :, mapping[have]]
    states[:, :, have] = track.states[:, :, mapping[have]]
    return SkeletonTrack(track.times_us, track.body_ids, positions, states, track.sensor_id)


#: Joint groups of Kinect v2's 25 joints (others' models: by name, where they have them).
GROUPS = {
    "torso": ("SpineBase", "SpineMid", "Neck", "Head", "SpineShoulder", "HipLeft", "HipRight", "ShoulderLeft",
              "ShoulderRight"),
    "arms": ("ElbowLeft", "ElbowRight", "WristLeft", "WristRight"),
    "hands": ("HandLeft", "HandRight", "HandTipLeft", "HandTipRight", "ThumbLeft", "ThumbRight"),
    "knees": ("KneeLeft", "KneeRight"),
    "ankles": ("AnkleLeft", "AnkleRight"),
    "feet": ("FootLeft", "FootRight"),
}


def plain_joint_name(name: str) -> str:
    """A joint name compared without case, '_' and '-' (HAND_LEFT is HandLeft)."""
    return name.lower().replace("_", "").replace("-", "")


def groups_of(model) -> list[str]:
    """Each joint's group in `GROUPS`, by name (case and '_' ignored, so Azure Kinect's HAND_LEFT
    is a hand too); a joint of none: torso."""
    of = {plain_joint_name(j): g for g, members in GROUPS.items() for j in members}
    return [of.get(plain_joint_name(name), "torso") for name in model.joint_names]


def nearest_frames(times_us: np.ndarray, at_us: np.ndarray, tolerance_us: float) -> np.ndarray:
    """For each time in `at_us`, the index of the nearest of the sorted `times_us` within
    `tolerance_us`, or -1."""
    if len(times_us) == 0:
        return np.full(len(at_us), -1)
    j = np.searchsorted(times_us, at_us)
    lo, hi = np.clip(j - 1, 0, len(times_us) - 1), np.clip(j, 0, len(times_us) - 1)
    near = np.where(np.abs(times_us[lo] - at_us) <= np.abs(times_us[hi] - at_us), lo, hi)
    return np.where(np.abs(times_us[near] - at_us) <= tolerance_us, near, -1)


def timeline(tracks: dict) -> tuple[np.ndarray, dict]:
    """Several sensors' tracks ({sensor id: SkeletonTrack}, timestamps on one clock) on one
    timeline: the longest track's timestamps, and for every track the index of its frame at each
    of them (-1: none within 0.45 of the frame interval)."""
    ref = max(tracks.values(), key=lambda t: (len(t.times_us), -t.sensor_id))
    times = ref.times_us
    interval = float(np.median(np.diff(times))) if len(times) > 1 else 33333.0
    return times, {sensor: nearest_frames(t.times_us, times, 0.45 * interval) for sensor, t in tracks.items()}


def single_body(track: SkeletonTrack, rows: np.ndarray | None = None):
    """At the given frame indices (default: every frame; -1: none), the body where the sensor saw
    exactly one: positions (len(rows), N, 3) and states (len(rows), N), NotTracked (zeros)
    elsewhere."""
    rows = np.arange(len(track.times_us)) if rows is None else rows
    n = track.positions.shape[2]
    pos = np.zeros((len(rows), n, 3))
    st = np.zeros((len(rows), n), dtype=np.uint8)
    ok = rows >= 0
    one = np.zeros(len(rows), dtype=bool)
    one[ok] = (track.body_ids[rows[ok]] >= 0).sum(axis=1) == 1
    for i in np.nonzero(one)[0]:
        k = int(np.argmax(track.body_ids[rows[i]] >= 0))
        pos[i], st[i] = np.nan_to_num(track.positions[rows[i], k]), track.states[rows[i], k]
    return pos, st


def pad_bodies(frames: list[list[tuple[int, np.ndarray, np.ndarray]]], joints: int):
    b = max((len(f) for f in frames), default=0)
    ids = np.full((len(frames), b), -1, dtype=np.int64)
    pos = np.full((len(frames), b, joints, 3), np.nan)
    st = np.zeros((len(frames), b, joints), dtype=np.uint8)
    for i, bodies in enumerate(frames):
        for k, (body_id, p, s) in enumerate(bodies):
            ids[i, k], pos[i, k], st[i, k] = body_id, p, s
    return ids, pos, st
