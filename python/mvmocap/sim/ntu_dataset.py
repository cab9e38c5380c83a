"""A synthetic data set in the NTU RGB+D layout, written by the simulator.

NTU RGB+D names every file ``S###C###P###R###A###.skeleton`` (`mvmocap.io.NtuName`): setup, camera,
performer, replication, action. The cameras C001-C003 of one sample recorded the same performance at once
from -45, 0 and +45 degrees (C001 in the middle); a setup fixes their heights and distances.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.ntu import NtuName, write_ntu_skeleton
from ..io.tracks import SkeletonTrack
from . import mocap
from .sensors import ring_of_sensors, simulate

__all__ = ["synthetic_rig", "synthetic_take", "write_synthetic"]

# The synthetic performances: (bundled CMU clip, first frame at 30 Hz) per action.
_ACTIONS = (("cmu_131_01", 40), ("cmu_131_03", 60), ("cmu_131_01", 120), ("cmu_131_03", 150))


def _truth(action: int, performer: int, frames: int, start: int | None = None) -> np.ndarray:
    clip, first = _ACTIONS[(action - 1) % len(_ACTIONS)]
    start = first if start is None else start
    bvh = mocap.read_bvh(mocap.bundled_clip(clip))
    step = max(1, int(round(1.0 / (bvh.frame_time * 30.0))))
    truth = mocap.cmu_to_kinect(bvh)[::step]
    start = min(start, max(0, len(truth) - frames))
    truth = truth[start:start + frames]
    if len(truth) < frames:
        raise ValueError(f"frames: the synthetic actions are at most {len(truth)} frames long")
    root = truth[:, 0].mean(axis=0)
    scale = 0.9 + 0.08 * ((performer - 1) % 4)  # performers of different sizes
    return (truth - [root[0], 0.0, root[2]]) * scale


def synthetic_rig(setup: int, seed: int = 0) -> list:
    """A setup's three virtual cameras (C002, C001, C003 from left to right on a 90 degree arc, the
    person facing C001), at the setup's own distance and height."""
    rng = np.random.default_rng([seed, setup])
    return ring_of_sensors(3, radius=2.6 + 0.4 * rng.random(), height=0.8 + 0.5 * rng.random(),
                               yaw_deg=180.0, arc_deg=90.0, seed=seed + setup)


def synthetic_take(rig, action: int, performer: int, frames: int = 100, seed: int = 0,
                   body_id: int = 72057594037927936, start: int | None = None, timing: str = "free") -> dict:
    """One performance (a bundled CMU clip, scaled to the performer; `start`: from this frame at
    30 Hz instead of the action's own) as the rig's cameras report it: {camera: SkeletonTrack} on
    NTU's 30 Hz frame clock (frames paired by index, as NTU's are, whatever each camera's capture
    phase: `timing`, `mvmocap.sim.simulate`), dropped frames without a body."""
    outputs = simulate(_truth(action, performer, frames, start), rig, seed=seed, timing=timing)
    tracks = {}
    for o, camera in zip(outputs, (2, 1, 3)):
        kept = o.sent
        ids = np.where(kept, body_id + camera, -1)[:, None]
        states = np.where(kept[:, None], o.states, 0).astype(np.uint8)
        tracks[camera] = SkeletonTrack(np.arange(frames) * 33333, ids, o.positions[:, None], states[:, None], camera)
    return tracks


def write_synthetic(out, setups: int = 2, performers: int = 2, actions: int = 2, replications: int = 1,
                    frames: int = 100, missing_every: int = 5, malformed: bool = True, seed: int = 0,
                    timing: str = "free") -> list[Path]:
    """Writes a data set in the NTU layout from the simulator's virtual Kinect v2 sensors: every
    combination of setup, performer, replication and action, three cameras each (`synthetic_rig`),
    the bundled CMU clips as the performances. Every `missing_every`-th sample lacks one camera's
    file (0: none); with `malformed`, the last file written is cut off mid-frame; `timing`: the
    cameras' (`synthetic_take`). Returns the files written, in order."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    index = 0
    for s in range(1, setups + 1):
        rig = synthetic_rig(s, seed)
        for p in range(1, performers + 1):
            for r in range(1, replications + 1):
                for a in range(1, actions + 1):
                    tracks = synthetic_take(rig, a, p, frames, seed=seed * 7919 + index,
                                            body_id=72057594037927936 + 1000 * (index + 1), timing=timing)
                    index += 1
                    skip = (index % missing_every == 0) if missing_every else False
                    for camera, track in tracks.items():
                        if skip and camera == 1 + index % 3:
                            continue
                        path = out / NtuName(s, camera, p, r, a).file_name()
                        write_ntu_skeleton(path, track)
                        written.append(path)
    if malformed and written:
        text = written[-1].read_text().split("\n")
        written[-1].write_text("\n".join(text[: len(text) // 2]) + "\n1.0 2.0\n")
    return written
