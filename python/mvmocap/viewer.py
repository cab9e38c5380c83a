"""A recording in Rerun (rerun-sdk): every sensor's view of the person and the fused skeletons in
the world frame, on a time line, with the sensors' positions and view directions.

Entities (all world frame, metres):
    world/sensors/sensor_<id>            the sensor's pose (Transform3D) and its view axis (Arrows3D)
    world/views/sensor_<id>/joints       its view of the fused person 0 (Points3D; size by state:
    world/views/sensor_<id>/bones        Tracked large, Inferred small) and bones (LineStrips3D)
    world/fused/<track id>/joints        each fused person (colour by state: Tracked black,
    world/fused/<track id>/bones         Inferred grey), a track id per person as the server gave it
Time lines: `time` (seconds from the first fused frame) and `frame` (fused frame index), so the
viewer's play / pause / scrub works on both.
"""

from __future__ import annotations

import numpy as np

from . import _core, evaluate
from .net import read_recording

__all__ = ["log_recording", "save_rrd"]

SENSOR_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
                  (227, 119, 194), (188, 189, 34)]


def _strips(positions, states, parents):
    return [positions[[p, j]] for j, p in enumerate(parents) if p >= 0 and states[j] > 0 and states[p] > 0]


def log_recording(rec, rig, model=None, recording=None) -> int:
    """Logs a recording (path or Recording) with its rig (path or Rig) to a Rerun recording stream
    (default: the global one). Returns the number of fused frames logged."""
    import rerun as rr

    rec = read_recording(rec) if not hasattr(rec, "frames") else rec
    rig = _core.Rig.load(str(rig)) if not hasattr(rig, "poses") else rig
    model = model or _core.kinect_v2()
    parents = list(model.parents)
    views, view_states, sensors = evaluate.recording_views(rec, rig)
    fused = [f for f in rec.frames if f.sensor_id == _core.FUSED_SENSOR_ID]
    for s, sensor in enumerate(sensors):
        pose = rig.poses[sensor]
        path = f"world/sensors/sensor_{sensor}"
        rr.log(path, rr.Transform3D(translation=pose.translation, mat3x3=pose.rotation), static=True, recording=recording)
        rr.log(f"{path}/view", rr.Arrows3D(vectors=[[0.0, 0.0, 0.5]], colors=[SENSOR_COLOURS[s % 8]],
                                          labels=[f"sensor {sensor}"]), static=True, recording=recording)
    t0 = fused[0].timestamp_us
    for k, frame in enumerate(fused):
        rr.set_time("time", duration=(frame.timestamp_us - t0) / 1e6, recording=recording)
        rr.set_time("frame", sequence=k, recording=recording)
        for s, sensor in enumerate(sensors):
            st = view_states[k, s]
            seen = st > 0
            colour = SENSOR_COLOURS[s % 8]
            base = f"world/views/sensor_{sensor}"
            rr.log(f"{base}/joints", rr.Points3D(views[k, s][seen], colors=[colour], radii=np.where(st[seen] == 2, 0.025, 0.012)),
                   recording=recording)
            rr.log(f"{base}/bones", rr.LineStrips3D(_strips(views[k, s], st, parents), colors=[colour], radii=0.006),
                   recording=recording)
        for b, body in enumerate(frame.body_ids):
            st = frame.states[b]
            seen = st > 0
            base = f"world/fused/{int(body)}"
            rr.log(f"{base}/joints", rr.Points3D(frame.positions[b][seen], radii=0.03,
                                                 colors=np.where(st[seen, None] == 2, [[0, 0, 0]], [[150, 150, 150]])),
                   recording=recording)
            rr.log(f"{base}/bones", rr.LineStrips3D(_strips(frame.positions[b], st, parents), colors=[(0, 0, 0)],
                                                    radii=0.01), recording=recording)
    return len(fused)


def save_rrd(rec, rig, out, model=None) -> int:
    """Writes the recording as a Rerun .rrd file (written beside, then moved into place)."""
    import rerun as rr

    from .fileio import atomic_path

    with atomic_path(out) as tmp:
        stream = rr.RecordingStream("mvmocap")
        stream.save(str(tmp))
        count = log_recording(rec, rig, model, recording=stream)
        stream.flush()
        stream.disconnect()
    return count
