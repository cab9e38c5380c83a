"""Streams recorded skeletons to a server as K sensor clients, at real time or faster."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .. import _core
from .._core import FUSED_SENSOR_ID
from ..io.azure_json import read_azure_kinect_json
from ..io.ntu import read_ntu_skeleton
from ..io.recording import read_recording
from ..io.skeleton_csv import read_skeleton_csv
from ..io.tracks import SkeletonTrack
from .sensor import SensorClient

__all__ = ["load_tracks", "replay"]


def _from_recording(path: Path) -> list[SkeletonTrack]:
    rec = read_recording(path)
    sensors = sorted({f.sensor_id for f in rec.frames} - {FUSED_SENSOR_ID})
    if not sensors:
        raise ValueError(f"{path}: the recording holds no sensor frames (only fused ones?)")
    return [SkeletonTrack(*rec.stack(sensor), sensor_id=sensor) for sensor in sensors]


def load_tracks(paths: Sequence[str | Path], model=None) -> list[SkeletonTrack]:
    """Our recordings (.rec: every sensor in it), NTU RGB+D .skeleton files (one sensor each, its id
    from the camera number Cxxx in the name when there is one, else its position in the list), CSV
    files and the Azure Kinect offline processor's .json (one sensor each, its id its position in
    the list; see mvmocap.io)."""
    model = model or _core.kinect_v2()
    tracks: list[SkeletonTrack] = []
    for index, raw in enumerate(paths):
        path = Path(raw)
        if not path.is_file():
            raise ValueError(f"replay: no such file: {path}")
        suffix = path.suffix.lower()
        if suffix == ".skeleton":
            camera = re.search(r"C(\d{3})", path.name)
            found = [read_ntu_skeleton(path, sensor_id=int(camera.group(1)) if camera else index)]
        elif suffix == ".csv":
            found = read_skeleton_csv(path, model.joint_names)
        elif suffix == ".json":
            found = [read_azure_kinect_json(path, sensor_id=index)]
        else:
            found = _from_recording(path)
        if not any(len(t.times_us) for t in found):
            raise ValueError(f"replay: {path}: holds no frames, nothing to send")
        tracks += [t for t in found if len(t.times_us)]
    ids = [t.sensor_id for t in tracks]
    if len(set(ids)) != len(ids):
        raise ValueError(f"replay: two sources give the same sensor id ({sorted(ids)}); "
                         "NTU files of one camera, or recordings of the same sensors, cannot be mixed")
    return tracks


def replay(tracks: Sequence[SkeletonTrack], host: str, port: int, speed: float = 1.0, loops: int = 1,
           keep_timestamps: bool = False, progress: Callable[[int, int], None] | None = None,
           keys: dict[int, bytes] | None = None, clock_offsets_us: dict[int, int] | None = None,
           latency_us: dict[int, float] | None = None) -> int:
    """Sends every frame of every track as its own sensor's datagram, in time order, paced at
    `speed` x real time. Each frame goes out at its capture time plus its sensor's tracker latency
    (`latency_us`, {sensor id: us}, default 0), so sensors of different latencies arrive as they
    would live. Without `clock_offsets_us` every track's first frame is taken as captured at the
    start (their clocks are unrelated); with it ({sensor id: its clock minus a common one}) the
    tracks keep their capture times against each other (each sensor's own phase). Timestamps are
    this machine's clock at the frame's scheduled capture instant unless `keep_timestamps` (the
    recorded ones). Faster than real time, frames come closer together than the server's
    --sync-window may allow: keep it under half the replayed frame interval.
    With `keys` ({sensor id: key}, mvmocap.read_key_file) every sensor signs its datagrams.
    Returns the number of datagrams sent."""
    if not speed > 0:
        raise ValueError("speed: must be > 0")
    if keys is not None:
        missing = sorted({t.sensor_id for t in tracks} - set(keys))
        if missing:
            raise ValueError(f"keys: no key for sensor(s) {', '.join(map(str, missing))}")
    for name, given in (("clock_offsets_us", clock_offsets_us), ("latency_us", latency_us)):
        missing = sorted({t.sensor_id for t in tracks} - set(given or {})) if given is not None else []
        if missing:
            raise ValueError(f"{name}: nothing for sensor(s) {', '.join(map(str, missing))}")
    clients = {t.sensor_id: SensorClient(host, port, t.sensor_id, key=None if keys is None else keys[t.sensor_id])
               for t in tracks}
    if clock_offsets_us is None:
        origin = {t.sensor_id: int(t.times_us[0]) for t in tracks if len(t.times_us)}
    else:
        common = min(int(t.times_us[0]) - int(clock_offsets_us[t.sensor_id]) for t in tracks if len(t.times_us))
        origin = {t.sensor_id: common + int(clock_offsets_us[t.sensor_id]) for t in tracks}
    late = {t.sensor_id: int(round((latency_us or {}).get(t.sensor_id, 0.0))) for t in tracks}
    # (send, capture) after the start, both us; the capture instant is what the datagram stamps
    events = sorted((int(t.times_us[i] - origin[t.sensor_id]) + late[t.sensor_id], t.sensor_id, i,
                     int(t.times_us[i] - origin[t.sensor_id]), t) for t in tracks for i in range(len(t.times_us)))
    span = max((e[3] for e in events), default=0) + 33333
    total, sent = len(events) * loops, 0
    try:
        start_wall = time.time_ns() // 1000
        start = time.monotonic()
        for loop in range(loops):
            for rel, sensor, i, captured, t in events:
                due = (loop * span + rel) / 1e6 / speed  # seconds after the start
                delay = start + due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                keep = t.body_ids[i] >= 0
                stamp = int(t.times_us[i]) if keep_timestamps else start_wall + int((loop * span + captured) / speed)
                # The age at send: known on this clock; with the file's own timestamps, not (version 1).
                age = None if keep_timestamps else max(0, time.time_ns() // 1000 - stamp)
                clients[sensor].send(t.positions[i][keep], t.states[i][keep], timestamp_us=stamp,
                                     body_ids=t.body_ids[i][keep].astype(np.uint64), age_us=age)
                sent += 1
                if progress:
                    progress(sent, total)
    finally:
        for c in clients.values():
            c.close()
    return sent
