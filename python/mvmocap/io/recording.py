"""Recordings read back: the frames the server wrote (``--record``), whole records only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._core import FUSED_SENSOR_ID

__all__ = ["Recording", "read_recording"]


@dataclass
class Recording:
    """A recording read back: every whole record, and what is wrong past them (if anything)."""

    frames: list
    received_us: np.ndarray
    valid_bytes: int
    file_bytes: int
    damage: str | None = None

    @property
    def sensor_ids(self) -> np.ndarray:
        return np.array([f.sensor_id for f in self.frames], dtype=np.int64)

    def stack(self, sensor_id: int = FUSED_SENSOR_ID):
        """One sensor's frames (default: the fused ones) as arrays padded to the most bodies:
        timestamps_us (F,), body_ids (F, B) (-1 padding), positions (F, B, N, 3) (NaN), states (F, B, N)."""
        frames = [f for f in self.frames if f.sensor_id == sensor_id]
        if not frames:
            raise ValueError(f"sensor_id: no frames of sensor {sensor_id} in the recording")
        b = max(f.positions.shape[0] for f in frames)
        n = frames[0].positions.shape[1]
        ids = np.full((len(frames), b), -1, dtype=np.int64)
        pos = np.full((len(frames), b, n, 3), np.nan)
        st = np.zeros((len(frames), b, n), dtype=np.uint8)
        for i, f in enumerate(frames):
            k = f.positions.shape[0]
            ids[i, :k] = f.body_ids.astype(np.int64)
            pos[i, :k] = f.positions
            st[i, :k] = f.states
        return np.array([f.timestamp_us for f in frames], dtype=np.int64), ids, pos, st


def read_recording(path) -> Recording:
    """Reads a recording; a damaged or cut tail is reported in ``.damage``, never raised.
    OSError when the file is missing or not a recording."""
    contents = _core._read_recording(str(path))
    return Recording(frames=[r.frame for r in contents.frames],
                     received_us=np.array([r.received_us for r in contents.frames], dtype=np.int64),
                     valid_bytes=contents.valid_bytes, file_bytes=contents.file_bytes,
                     damage=contents.damage or None)
