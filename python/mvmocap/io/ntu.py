"""NTU RGB+D ``.skeleton`` files (Kinect v2 SDK body frames as text) and their names.

NTU RGB+D names every file ``S###C###P###R###A###.skeleton``: setup, camera, performer,
replication, action.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._fileio import atomic_path
from .tracks import SkeletonTrack, pad_bodies

__all__ = ["NtuName", "parse_name", "read_ntu_skeleton", "write_ntu_skeleton"]

_NAME = re.compile(r"^S(\d{3})C(\d{3})P(\d{3})R(\d{3})A(\d{3})$")


@dataclass(frozen=True)
class NtuName:
    setup: int
    camera: int
    performer: int
    replication: int
    action: int

    @property
    def sample(self) -> str:
        """The name without the camera: what the files of one performance share."""
        return f"S{self.setup:03d}P{self.performer:03d}R{self.replication:03d}A{self.action:03d}"

    def file_name(self) -> str:
        return (f"S{self.setup:03d}C{self.camera:03d}P{self.performer:03d}R{self.replication:03d}"
                f"A{self.action:03d}.skeleton")


def parse_name(path) -> NtuName | None:
    """The parts of an NTU file name (``S001C002P003R001A027.skeleton``), or None if it is not one."""
    m = _NAME.match(Path(path).name.split(".")[0])
    return NtuName(*(int(g) for g in m.groups())) if m else None


def read_ntu_skeleton(path, fps: float = 30.0, sensor_id: int = 0) -> SkeletonTrack:
    """Reads an NTU RGB+D ``.skeleton`` file (25 joints, Kinect v2 JointType order).
    ValueError naming the line where the file is not in that format."""
    path = Path(path)
    lines = path.read_text().split("\n")
    frames = _ntu_frames_fast(lines)
    if frames is None:  # not in the exact layout the fast reader expects: read it line by line
        frames = _ntu_frames_checked(path, lines)
    ids, pos, st = pad_bodies(frames, 25)
    times = np.round(np.arange(len(frames)) * 1e6 / fps).astype(np.int64)
    return SkeletonTrack(times, ids, pos, st, sensor_id)


def _ntu_body(p: np.ndarray, s: np.ndarray) -> str | None:
    """What is wrong with bodies' joints (positions (..., 25, 3), states (..., 25)), or None."""
    if np.any((s < 0) | (s > 2)):
        return "tracking state outside 0..2"
    if not np.all(np.isfinite(p[s > 0])):
        return "NaN or inf coordinates for tracked joints"
    return None


def _ntu_frames_fast(lines: list[str]):
    """The frames of a file written as NTU writes them (no blank lines but at the end, 12 fields to a
    joint line), every joint line parsed at once; None for anything else, to be read (and its fault
    named) line by line."""
    while lines and not lines[-1].strip():
        lines = lines[:-1]
    try:
        count, at, bodies, joint_lines = int(lines[0]), 1, [], []
        for f in range(count):
            at += 1
            for _ in range(int(lines[at - 1])):
                head, block = lines[at].split(), lines[at + 2:at + 27]
                if len(head) < 10 or int(lines[at + 1]) != 25 or len(block) != 25:
                    return None
                bodies.append((f, int(head[0])))
                joint_lines += block
                at += 27
        if at != len(lines) or any(line.count(" ") != 11 for line in joint_lines):
            return None
        tokens = " ".join(joint_lines).split()
        p = np.array([tokens[0::12], tokens[1::12], tokens[2::12]], dtype=np.float64).T.reshape(-1, 25, 3)
        s = np.array(tokens[11::12], dtype=np.int64).reshape(-1, 25)
    except (ValueError, IndexError):
        return None
    if len(p) != len(bodies) or _ntu_body(p, s) is not None:
        return None
    frames: list[list] = [[] for _ in range(count)]
    for (f, body_id), pb, sb in zip(bodies, p, s.astype(np.uint8)):
        frames[f].append((body_id, pb, sb))
    return frames


def _ntu_frames_checked(path: Path, lines: list[str]):
    at = 0

    def take(count: int | None = None, what: str = "a value") -> list[str]:
        nonlocal at
        while at < len(lines) and not lines[at].strip():
            at += 1
        if at >= len(lines):
            raise ValueError(f"{path}: ended early, expected {what}")
        fields = lines[at].split()
        at += 1
        if count is not None and len(fields) < count:
            raise ValueError(f"{path}:{at}: expected {count} fields ({what}), got {len(fields)}")
        return fields

    try:
        frames = []
        for _ in range(int(take(1, "the frame count")[0])):
            bodies = []
            for _ in range(int(take(1, "a body count")[0])):
                body_id = int(take(10, "a body line")[0])
                joints = int(take(1, "a joint count")[0])
                if joints != 25:
                    raise ValueError(f"{path}:{at}: {joints} joints, NTU files have 25")
                rows = [take(12, "a joint line") for _ in range(joints)]
                p = np.array([[float(r[0]), float(r[1]), float(r[2])] for r in rows])
                s = np.array([int(r[11]) for r in rows])
                wrong = _ntu_body(p, s)
                if wrong:
                    raise ValueError(f"{path}:{at}: {wrong}")
                bodies.append((body_id, p, s.astype(np.uint8)))
            frames.append(bodies)
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}:{at}: not an NTU .skeleton file ({exc})") from exc
    return frames


# Kinect v2's depth (512 x 424) and colour (1920 x 1080) projections of camera space, as NTU's
# files show them (a pinhole fit to their pixel columns); written so that the columns are plausible.
_DEPTH_PROJECTION = (366.8, -367.7, 256.3, 208.5)
_COLOUR_PROJECTION = (1063.4, -1058.0, 976.4, 567.3)


def write_ntu_skeleton(path, track: SkeletonTrack) -> None:
    """Writes one sensor's frames as an NTU RGB+D ``.skeleton`` file (25 Kinect v2 joints, metres in
    camera space): the 3-D columns and tracking states are the track's, the pixel columns their
    projection with Kinect v2's intrinsics, the orientations and hand states zero (not simulated).
    NotTracked joints are written at 0, 0, 0."""
    if track.positions.ndim != 4 or track.positions.shape[2:] != (25, 3):
        raise ValueError(f"write_ntu_skeleton: positions must be (F, B, 25, 3), got {track.positions.shape}")
    lines = [str(len(track.body_ids))]
    for i in range(len(track.body_ids)):
        bodies = [k for k in range(track.body_ids.shape[1]) if track.body_ids[i, k] >= 0]
        lines.append(str(len(bodies)))
        for k in bodies:
            lines.append(f"{int(track.body_ids[i, k])} 0 0 0 0 0 0 0 0 2")
            lines.append("25")
            for p, s in zip(track.positions[i, k], track.states[i, k]):
                x, y, z = (float(v) for v in p) if s else (0.0, 0.0, 0.0)
                pixels = []
                for fx, fy, cx, cy in (_DEPTH_PROJECTION, _COLOUR_PROJECTION):
                    pixels += [fx * x / z + cx, fy * y / z + cy] if z > 0 else [0.0, 0.0]
                lines.append(f"{x:.7g} {y:.7g} {z:.7g} " + " ".join(f"{v:.7g}" for v in pixels) + f" 0 0 0 0 {int(s)}")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
