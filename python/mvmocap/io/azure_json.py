"""The JSON of the Azure Kinect Body Tracking samples' offline processor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import _core
from .tracks import SkeletonTrack, pad_bodies

__all__ = ["read_azure_kinect_json"]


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
    ids, pos, st = pad_bodies(frames, n)
    return SkeletonTrack(np.array(times, dtype=np.int64), ids, pos, st, sensor_id)
