"""Readers and writers of skeleton files from elsewhere: NTU RGB+D ``.skeleton`` (Kinect v2 SDK
body frames as text) and a plain CSV layout of our own.

Each returns a :class:`SkeletonTrack`: one sensor's frames as arrays padded to the most bodies
seen in any frame (NaN positions, NotTracked states and body id -1 where a frame has fewer).
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .fileio import atomic_path

__all__ = ["SkeletonTrack", "nearest_frames", "timeline", "single_body", "read_ntu_skeleton", "write_ntu_skeleton",
           "NtuName", "parse_name", "read_skeleton_csv", "write_skeleton_csv", "read_azure_kinect_json",
           "model_of_joints", "in_model", "GROUPS", "groups_of"]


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


def _pad(frames: list[list[tuple[int, np.ndarray, np.ndarray]]], joints: int):
    b = max((len(f) for f in frames), default=0)
    ids = np.full((len(frames), b), -1, dtype=np.int64)
    pos = np.full((len(frames), b, joints, 3), np.nan)
    st = np.zeros((len(frames), b, joints), dtype=np.uint8)
    for i, bodies in enumerate(frames):
        for k, (body_id, p, s) in enumerate(bodies):
            ids[i, k], pos[i, k], st[i, k] = body_id, p, s
    return ids, pos, st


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
    ids, pos, st = _pad(frames, 25)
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


def _csv_header(joint_names) -> list[str]:
    head = ["sensor_id", "timestamp_us", "body_id"]
    for name in joint_names:
        head += [f"{name}_x", f"{name}_y", f"{name}_z", f"{name}_state"]
    return head


def write_skeleton_csv(path, tracks, joint_names) -> None:
    """One row per (sensor, frame, body): sensor_id, timestamp_us, body_id, then x, y, z, state
    per joint (metres; NotTracked joints written as empty coordinates)."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(_csv_header(joint_names))
        for t in tracks:
            for i, time_us in enumerate(t.times_us):
                for k in range(t.body_ids.shape[1]):
                    if t.body_ids[i, k] < 0:
                        continue
                    row = [t.sensor_id, int(time_us), int(t.body_ids[i, k])]
                    for j in range(t.positions.shape[2]):
                        s = int(t.states[i, k, j])
                        row += ([f"{v:.6f}" for v in t.positions[i, k, j]] if s else ["", "", ""]) + [s]
                    w.writerow(row)


def read_skeleton_csv(path, joint_names) -> list[SkeletonTrack]:
    """Reads the CSV layout of :func:`write_skeleton_csv`: one track per sensor_id, frames grouped
    by timestamp. ValueError naming the row and column of a bad value."""
    path = Path(path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != _csv_header(joint_names):
        raise ValueError(f"{path}: the header must be sensor_id,timestamp_us,body_id and then "
                         f"<joint>_x,_y,_z,_state for the {len(joint_names)} joints of the model")
    n = len(joint_names)
    per_sensor: dict[int, dict[int, list]] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != 3 + 4 * n:
            raise ValueError(f"{path}:{line}: {len(row)} columns, expected {3 + 4 * n}")
        try:
            sensor, time_us, body = int(row[0]), int(row[1]), int(row[2])
            states = np.array([int(row[3 + 4 * j + 3]) for j in range(n)])
            p = np.array([[float(row[3 + 4 * j + c]) if row[3 + 4 * j + c] else np.nan for c in range(3)]
                          for j in range(n)])
        except ValueError as exc:
            raise ValueError(f"{path}:{line}: {exc}") from exc
        if np.any((states < 0) | (states > 2)):
            raise ValueError(f"{path}:{line}: a state outside 0..2")
        if not np.all(np.isfinite(p[states > 0])):
            raise ValueError(f"{path}:{line}: a tracked joint without finite coordinates")
        per_sensor.setdefault(sensor, {}).setdefault(time_us, []).append((body, p, states.astype(np.uint8)))
    tracks = []
    for sensor, by_time in sorted(per_sensor.items()):
        times = sorted(by_time)
        ids, pos, st = _pad([by_time[t] for t in times], n)
        tracks.append(SkeletonTrack(np.array(times, dtype=np.int64), ids, pos, st, sensor))
    return tracks


def read_azure_kinect_json(path, sensor_id: int = 0) -> SkeletonTrack:
    """The JSON that the Azure Kinect Body Tracking samples' offline processor writes from an .mkv:
    ``{"joint_names": [...], "frames": [{"timestamp_usec": T, "bodies": [{"body_id": B,
    "joint_positions": [[x, y, z] x 32 in mm], ...}, ...]}, ...]}``. Positions become metres in the
    depth camera's frame (x right, y down, z forward: a proper frame, as calibration needs), joints
    in `azure_kinect` order (by `joint_names` where given), the body ids as tracking ids, the
    device timestamps as they are. The file has no confidence levels: every joint is Tracked.
    ValueError naming the file and the frame for anything else."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise ValueError(f"{path}: not an Azure Kinect offline-processor file (no \"frames\" list)")
    model = _core.azure_kinect()
    n = model.num_joints
    order = np.arange(n)
    names = doc.get("joint_names")
    if names is not None:
        try:
            order = np.array([model.index(str(name)) for name in names])
        except ValueError as exc:
            raise ValueError(f"{path}: joint_names: {exc}") from None
        if len(order) != n or len(set(order.tolist())) != n:
            raise ValueError(f"{path}: joint_names: {len(names)} names, not Azure Kinect's {n} joints once each")
    frames, times = [], []
    for i, frame in enumerate(doc["frames"]):
        where = f"{path}: frames[{i}]"
        if not isinstance(frame, dict) or not isinstance(frame.get("bodies", []), list):
            raise ValueError(f"{where}: expected {{\"timestamp_usec\": ..., \"bodies\": [...]}}")
        t = frame.get("timestamp_usec")
        if isinstance(t, bool) or not isinstance(t, int) or t < 0:
            raise ValueError(f"{where}: timestamp_usec must be a whole number of microseconds >= 0, not {t!r}")
        if times and t <= times[-1]:
            raise ValueError(f"{where}: timestamp_usec {t} does not follow the previous frame's {times[-1]}")
        bodies = []
        for b, body in enumerate(frame.get("bodies", [])):
            at = f"{where}.bodies[{b}]"
            body_id = body.get("body_id") if isinstance(body, dict) else None
            if isinstance(body_id, bool) or not isinstance(body_id, int) or body_id < 0:
                raise ValueError(f"{at}: body_id must be a whole number >= 0, not {body_id!r}")
            try:
                joints = np.array(body["joint_positions"], dtype=float)
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{at}: joint_positions must be {n} [x, y, z] positions in mm") from None
            if joints.shape != (n, 3) or not np.isfinite(joints).all():
                raise ValueError(f"{at}: joint_positions must be {n} finite [x, y, z] positions in mm, got shape "
                                 f"{joints.shape}")
            pos = np.empty((n, 3))
            pos[order] = joints / 1000.0
            bodies.append((body_id, pos, np.full(n, 2, np.uint8)))
        frames.append(bodies)
        times.append(t)
    if not frames:
        raise ValueError(f"{path}: no frames")
    ids, pos, st = _pad(frames, n)
    return SkeletonTrack(np.array(times, dtype=np.int64), ids, pos, st, sensor_id)
