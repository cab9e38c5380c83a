"""Which body tracks of a recorded take are one person: association across sensors, offline.

The server associates frame by frame (``cpp/src/server/association.hpp``: the bodies of one
instant, closest pairs first, then matched to tracks that keep their id). A recorded take is known
whole, so here a sensor's body track (one body id over the take) is joined to another sensor's by
where their centres stay over all their common frames: a person is never split or swapped between
frames because two people passed close at one instant, and a track stays in one person from its
first frame to its last. The server cannot wait for the whole take, hence two rules.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..io.tracks import SkeletonTrack

__all__ = ["ASSOCIATION_GATE_M", "MIN_COMMON_FRAMES", "BodyTrack", "body_tracks", "associate"]

#: A body's track in one sensor and another's are one person when their centres' median distance
#: over their common frames stays under this (people hugging are ~0.4 m apart), in at least
#: MIN_COMMON_FRAMES frames.
ASSOCIATION_GATE_M = 0.35
MIN_COMMON_FRAMES = 5


class BodyTrack(NamedTuple):
    """One body id of one sensor over a take's timeline of F frames, in the world frame."""

    sensor: int
    positions: np.ndarray  # (F, N, 3) metres, NaN where NotTracked or absent
    states: np.ndarray     # (F, N) uint8
    seen: np.ndarray       # (F,) bool: a joint of it tracked in the frame
    centre: np.ndarray     # (F, 3) the mean of its joints, NaN where not seen


def body_tracks(tracks: dict[int, SkeletonTrack], index: dict[int, np.ndarray], poses: dict,
                frames: int) -> list[BodyTrack]:
    """Every body track of every sensor in the world frame. `index`: per sensor, its row at each of
    the `frames` frames of the timeline (-1: none; `io.tracks.timeline`); `poses`: T_world_sensor."""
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
            out.append(BodyTrack(sensor, world, st, seen, centre))
    return out


def associate(bodies: list[BodyTrack], gate_m: float = ASSOCIATION_GATE_M) -> list[list[int]]:
    """Groups of body tracks (indices into `bodies`) that are one person: linked nearest first when
    their centres' median distance stays within `gate_m`, never two tracks of one sensor seen at the
    same time. The groups seen in the most frames first."""
    links = []
    for i in range(len(bodies)):
        for j in range(i + 1, len(bodies)):
            if bodies[i].sensor == bodies[j].sensor:
                continue
            common = bodies[i].seen & bodies[j].seen
            if common.sum() >= MIN_COMMON_FRAMES:
                d = float(np.median(np.linalg.norm(bodies[i].centre[common] - bodies[j].centre[common], axis=-1)))
                if d < gate_m:
                    links.append((d, i, j))
    group = list(range(len(bodies)))
    members = {i: [i] for i in range(len(bodies))}
    for _, i, j in sorted(links):
        gi, gj = group[i], group[j]
        if gi == gj:
            continue
        clash = any(bodies[a].sensor == bodies[b].sensor and (bodies[a].seen & bodies[b].seen).any()
                    for a in members[gi] for b in members[gj])
        if not clash:
            for m in members[gj]:
                group[m] = gi
            members[gi] += members.pop(gj)
    persons = list(members.values())
    coverage = [np.logical_or.reduce([bodies[m].seen for m in p]).sum() for p in persons]
    return [p for _, p in sorted(zip(coverage, persons), key=lambda x: (-x[0], x[1]))]
