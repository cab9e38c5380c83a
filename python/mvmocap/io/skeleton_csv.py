"""A plain CSV layout of our own for skeleton frames: a row per sensor, frame and body."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .._fileio import atomic_path
from .tracks import SkeletonTrack, pad_bodies

__all__ = ["read_skeleton_csv", "write_skeleton_csv"]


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
        ids, pos, st = pad_bodies([by_time[t] for t in times], n)
        tracks.append(SkeletonTrack(np.array(times, dtype=np.int64), ids, pos, st, sensor))
    return tracks
