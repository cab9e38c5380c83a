"""The fused motion of a recording for other tools: CSV, OpenSim's TRC, C3D markers and BVH.

Every writer takes one person's fused track (`fused_track`): times (F,) in seconds from the first
frame, positions (F, N, 3) metres in the rig's world frame (NaN where NotTracked), states (F, N)
and confidence (F, N; NaN where the fused frames carry none). Files are written whole or not at all (`mvmocap._fileio`).

Axes: mvmocap's world is Y up (a floor-aligned rig) or a reference camera's frame (Y up, Z
forward). CSV keeps it as it is. TRC (OpenSim: Y up) and C3D (labs: Z up) get the same
right-handed turn that `mocap.read_c3d` undoes: C3D (x, y, z) = ours (x, -z, y), in millimetres.
BVH keeps ours (Y up, as BVH tools expect), in centimetres.
"""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass
from pathlib import Path

import c3d
import numpy as np

from .. import _core
from .._fileio import atomic_path
from ..sim.mocap import read_bvh
from ..sim.poses import pose as rest_pose
from .recording import read_recording

__all__ = ["FusedTrack", "fused_track", "write_csv", "read_csv", "write_trc", "read_trc", "write_c3d", "write_bvh",
           "bvh_joint_positions", "export", "FORMATS"]

FORMATS = ("csv", "trc", "c3d", "bvh")


@dataclass
class FusedTrack:
    body_id: int
    times_s: np.ndarray      # (F,) from the first fused frame
    positions: np.ndarray    # (F, N, 3) metres, NaN where NotTracked
    states: np.ndarray       # (F, N) uint8
    confidence: np.ndarray   # (F, N) the fused joints' confidence (docs/method.md); NaN if not recorded
    joint_names: list[str]
    rate_hz: float           # the median frame rate

    @property
    def frames(self) -> int:
        return len(self.times_s)


def fused_track(recording, body_id: int | None = None, model=None) -> FusedTrack:
    """One person's fused frames from a recording (a path or a read Recording): the body id seen
    in the most frames unless `body_id` is given. Frames without that person are left out."""
    rec = read_recording(recording) if isinstance(recording, (str, Path)) else recording
    model = model or _core.kinect_v2()
    frames = [f for f in rec.frames if f.sensor_id == _core.FUSED_SENSOR_ID]
    if not frames:
        raise ValueError("recording: it has no fused frames (was it written by mvmocap-server --record?)")
    ids, counts = np.unique(np.concatenate([f.body_ids for f in frames]), return_counts=True)
    if len(ids) == 0:
        raise ValueError("recording: its fused frames hold no bodies")
    if body_id is None:
        body_id = int(ids[np.argmax(counts)])
    elif body_id not in ids:
        raise ValueError(f"body_id: {body_id} is not in the recording (its bodies: {', '.join(map(str, ids))})")
    times, positions, states, confidence = [], [], [], []
    for f in frames:
        where = np.flatnonzero(f.body_ids == body_id)
        if len(where):
            if f.positions.shape[1] != model.num_joints:
                raise ValueError(f"recording: {f.positions.shape[1]} joints a body, the model '{model.name}' has "
                                 f"{model.num_joints}")
            times.append(f.timestamp_us)
            positions.append(f.positions[where[0]])
            states.append(f.states[where[0]])
            c = f.confidence
            confidence.append(np.full(model.num_joints, np.nan) if c is None else c[where[0]])
    t = np.array(times, dtype=np.int64)
    rate = float(1e6 / np.median(np.diff(t))) if len(t) > 1 else 30.0
    return FusedTrack(int(body_id), (t - t[0]) / 1e6, np.array(positions), np.array(states, dtype=np.uint8),
                      np.array(confidence), list(model.joint_names), rate)


def _csv_header(names):
    return ["frame", "time_s"] + [f"{j}_{c}" for j in names for c in ("x", "y", "z", "state", "confidence")]


def write_csv(path, track: FusedTrack) -> None:
    """One row per frame: frame, time_s, then per joint x, y, z (metres; empty where NotTracked),
    state (0 NotTracked, 1 Inferred, 2 Tracked) and confidence (the fused joint's, 0..1; empty
    where the recording has none)."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(_csv_header(track.joint_names))
        for i in range(track.frames):
            row = [i, f"{track.times_s[i]:.6f}"]
            for j in range(len(track.joint_names)):
                p = track.positions[i, j]
                c = track.confidence[i, j]
                row += (["", "", ""] if track.states[i, j] == 0 else [f"{v:.6f}" for v in p]) + [int(track.states[i, j])]
                row.append("" if np.isnan(c) else f"{c:.4f}")
            w.writerow(row)


def read_csv(path, joint_names) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """times_s (F,), positions (F, N, 3) (NaN where empty), states (F, N) and confidence (F, N; NaN
    where empty) of a file write_csv wrote."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != _csv_header(joint_names):
        raise ValueError(f"{path}: not an mvmocap fused CSV for these joints")
    n = len(joint_names)
    times = np.array([float(r[1]) for r in rows[1:]])
    values = np.array([[np.nan if v == "" else float(v) for v in r[2:]] for r in rows[1:]]).reshape(-1, n, 5)
    return times, values[..., :3], values[..., 3].astype(np.uint8), values[..., 4]


def _z_up_mm(positions: np.ndarray) -> np.ndarray:
    return np.stack([positions[..., 0], -positions[..., 2], positions[..., 1]], axis=-1) * 1000.0


def write_trc(path, track: FusedTrack) -> None:
    """OpenSim's TRC marker file: one marker per joint, millimetres, Y up (as OpenSim expects);
    NotTracked joints are empty cells (OpenSim's missing markers)."""
    n = len(track.joint_names)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{track.rate_hz:.6g}\t{track.rate_hz:.6g}\t{track.frames}\t{n}\tmm\t{track.rate_hz:.6g}\t1\t{track.frames}",
        "Frame#\tTime\t" + "\t\t\t".join(track.joint_names) + "\t\t",
        "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, n + 1)),
        "",
    ]
    mm_positions = track.positions * 1000.0
    for i in range(track.frames):
        cells = [str(i + 1), f"{track.times_s[i]:.6f}"]
        for j in range(n):
            cells += ["", "", ""] if track.states[i, j] == 0 else [f"{v:.3f}" for v in mm_positions[i, j]]
        lines.append("\t".join(cells))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def read_trc(path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Marker names, times (F,) and positions (F, M, 3) in metres (NaN where empty) of a TRC file."""
    lines = Path(path).read_text().splitlines()
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise ValueError(f"{path}: not a TRC file")
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    frames, markers = int(header["NumFrames"]), int(header["NumMarkers"])
    scale = 0.001 if header.get("Units", "mm").strip() == "mm" else 1.0
    names = [c for c in lines[3].split("\t")[2:] if c]
    if len(names) != markers:
        raise ValueError(f"{path}: {len(names)} marker names, NumMarkers says {markers}")
    times, data = [], []
    for line in lines[5:]:
        if not line.strip():
            continue
        cells = line.split("\t")
        cells += [""] * (2 + 3 * markers - len(cells))
        times.append(float(cells[1]))
        data.append([np.nan if c == "" else float(c) * scale for c in cells[2:2 + 3 * markers]])
    if len(times) != frames:
        raise ValueError(f"{path}: {len(times)} frames, NumFrames says {frames}")
    return names, np.array(times), np.array(data).reshape(frames, markers, 3)


def write_c3d(path, track: FusedTrack) -> None:
    """Virtual markers at the joints (labels = joint names), millimetres, Z up, with the `c3d`
    package; a NotTracked joint is an invalid point (residual -1), as C3D marks a hidden marker."""
    writer = c3d.Writer(point_rate=float(track.rate_hz), analog_rate=0.0, point_scale=-1.0, point_units="mm  ")
    writer.set_point_labels([name[:30] for name in track.joint_names])
    points = _z_up_mm(np.nan_to_num(track.positions))
    frames = []
    for i in range(track.frames):
        p = np.zeros((len(track.joint_names), 5), dtype=np.float32)
        p[:, :3] = points[i]
        p[:, 3] = np.where(track.states[i] > 0, 0.0, -1.0)
        frames.append((p, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        writer.write(f)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector u to unit vector v (3x3)."""
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        other = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])  # half a turn about a normal
        axis = _unit(np.cross(u, other))
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def _euler_zxy_deg(r: np.ndarray) -> tuple[float, float, float]:
    """(z, x, y) degrees with R = Rz(z) Rx(x) Ry(y), BVH's "Zrotation Xrotation Yrotation"."""
    x = np.arcsin(np.clip(r[2, 1], -1.0, 1.0))
    z = np.arctan2(-r[0, 1], r[1, 1])
    y = np.arctan2(-r[2, 0], r[2, 2])
    return float(np.degrees(z)), float(np.degrees(x)), float(np.degrees(y))


def _bvh_plan(model):
    """The BVH nodes: (name, parent node, joint it stands for or -1, segment child or -1). A joint
    with one child turns that child's segment itself; one with several gets a zero-length node per
    child ("<joint>_to_<child>") turning that child's segment, so every segment follows the data."""
    parents = list(model.parents)
    names = list(model.joint_names)
    children = {j: [c for c in range(len(names)) if parents[c] == j] for j in range(len(names))}
    root = parents.index(-1)
    nodes = []

    def add(j, parent_node):
        kids = children[j]
        me = len(nodes)
        nodes.append([names[j], parent_node, j, kids[0] if len(kids) == 1 else -1])
        if len(kids) > 1:
            for c in kids:
                h = len(nodes)
                nodes.append([f"{names[j]}_to_{names[c]}", me, -1, c])
                add(c, h)
        elif kids:
            add(kids[0], me)

    add(root, -1)
    return nodes, children


def write_bvh(path, track: FusedTrack, model=None, profile=None, scale: float = 100.0) -> None:
    """A BVH animation of the fused motion: the Kinect skeleton as a hierarchy whose offsets are
    the profile's bone lengths (else the track's median ones) along a standing rest pose, and per
    frame the root's position and every joint's rotation (ZXY Euler, degrees) that turns each
    segment to the fused direction. Forward kinematics of the file gives back the fused skeleton
    with the profile's bone lengths (`bvh_joint_positions`). Centimetres by default (`scale`).
    A joint nobody saw keeps its last direction (the rest pose before the first)."""
    model = model or _core.kinect_v2()
    if model.num_joints != len(track.joint_names):
        raise ValueError("model: not the track's skeleton")
    parents = np.array(model.parents)
    rest = rest_pose()
    if rest.shape[0] != model.num_joints:
        raise ValueError(f"model: BVH export needs a rest pose for '{model.name}' (only kinect_v2 has one)")
    root = int(np.flatnonzero(parents < 0)[0])
    child = np.flatnonzero(parents >= 0)
    seen = track.positions[:, child] - track.positions[:, parents[child]]
    median = np.full(model.num_joints, np.nan)
    with warnings.catch_warnings():  # a bone never seen: NaN, filled below
        warnings.simplefilter("ignore", RuntimeWarning)
        median[child] = np.nanmedian(np.linalg.norm(seen, axis=-1), axis=0)
    lengths = np.array(profile.bone_lengths, dtype=float) if profile is not None else median
    rest_len = np.zeros(model.num_joints)
    rest_len[child] = np.linalg.norm(rest[child] - rest[parents[child]], axis=-1)
    lengths = np.where(np.isfinite(lengths) & (lengths > 0), lengths, np.where(np.isfinite(median), median, rest_len))
    lengths[root] = 0.0
    rest_dir = np.zeros_like(rest)
    rest_dir[child] = _unit(rest[child] - rest[parents[child]])

    # Each frame's segment directions; a joint not seen keeps its last direction.
    directions = np.empty((track.frames, model.num_joints, 3))
    last = rest_dir.copy()
    for f in range(track.frames):
        d = track.positions[f, child] - track.positions[f, parents[child]]
        ok = (track.states[f, child] > 0) & (track.states[f, parents[child]] > 0) & (np.linalg.norm(d, axis=-1) > 1e-9)
        last[child[ok]] = _unit(d[ok])
        directions[f] = last
    root_positions = track.positions[:, root].copy()
    for f in range(track.frames):  # a root nobody saw: its last position
        if not np.isfinite(root_positions[f]).all():
            root_positions[f] = root_positions[f - 1] if f else 0.0

    nodes, children = _bvh_plan(model)
    kids_of = {i: [k for k, n in enumerate(nodes) if n[1] == i] for i in range(len(nodes))}
    lines = ["HIERARCHY"]

    def emit(i, depth):
        name, parent_node, joint, _ = nodes[i]
        pad = "  " * depth
        offset = np.zeros(3) if joint < 0 or parent_node < 0 else rest_dir[joint] * lengths[joint] * scale
        lines.append(f"{pad}{'ROOT' if parent_node < 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {offset[0]:.6f} {offset[1]:.6f} {offset[2]:.6f}")
        lines.append(f"{pad}  CHANNELS " + ("6 Xposition Yposition Zposition " if parent_node < 0 else "3 ") +
                     "Zrotation Xrotation Yrotation")
        if kids_of[i]:
            for k in kids_of[i]:
                emit(k, depth + 1)
        else:  # a leaf joint: a short end along its own segment
            end = rest_dir[joint] * 0.02 * scale
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET {end[0]:.6f} {end[1]:.6f} {end[2]:.6f}",
                          pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {track.frames}", f"Frame Time: {1.0 / track.rate_hz:.6f}"]
    for f in range(track.frames):
        global_r = [None] * len(nodes)
        values = list(root_positions[f] * scale)
        for i, (_, parent_node, joint, segment) in enumerate(nodes):
            above = np.eye(3) if parent_node < 0 else global_r[parent_node]
            if segment >= 0:
                global_r[i] = _rotation_between(rest_dir[segment], directions[f, segment])
            else:
                global_r[i] = above
            values += _euler_zxy_deg(above.T @ global_r[i])
        lines.append(" ".join(f"{v:.6f}" for v in values))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def bvh_joint_positions(path, model=None, scale: float = 0.01) -> np.ndarray:
    """(F, N, 3) metres: forward kinematics of a BVH that write_bvh wrote, at the model's joints."""
    model = model or _core.kinect_v2()
    bvh = read_bvh(path)
    every = bvh.positions(scale)
    return every[:, [bvh.index(name) for name in model.joint_names]]


def export(recording, fmt: str, out, body_id: int | None = None, model=None, profile=None) -> FusedTrack:
    """Writes one person's fused motion of a recording as `fmt` (csv, trc, c3d, bvh) to `out`;
    BVH takes its offsets from `profile` when given."""
    if fmt not in FORMATS:
        raise ValueError(f"format: '{fmt}' (one of {', '.join(FORMATS)})")
    track = fused_track(recording, body_id, model)
    if fmt == "bvh":
        write_bvh(out, track, model, profile)
    else:
        {"csv": write_csv, "trc": write_trc, "c3d": write_c3d}[fmt](out, track)
    return track
