"""Multi-view skeletons in Rerun (rerun-sdk): every sensor's view of the people and the fused
skeletons in the world frame, on a time line, with the sensors' positions and view directions;
from a recording (`log_recording`, `save_rrd`) or live from a running server (`log_live`); `show`
serves either to a viewer (native, web or an .rrd being written), as `mvmocap view` does.

Entities (all world frame, metres):
    world/sensors/sensor_<id>            the sensor's pose (Transform3D) and its view axis (Arrows3D)
    world/views/sensor_<id>/joints       its view (Points3D; size by state: Tracked large,
    world/views/sensor_<id>/bones        Inferred small) and bones (LineStrips3D); from a recording
                                         its view of fused person 0, live every body it sends
    world/fused/<track id>/joints        each fused person, a track id per person as the server
    world/fused/<track id>/bones         gave it; joints coloured by their fused confidence (red 0
                                         to green >= 0.7, a Tracked joint's weight by default), by
                                         state where the frames carry none (Tracked black, Inferred grey)
Time lines: `time` (seconds from the first fused frame, live: from the first datagram) and
`frame` (fused frame index), so the viewer's play / pause / scrub works on both.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import time
from urllib.parse import quote

import numpy as np

from .. import _core, _progress
from .._core import decode_frame
from .._extras import require
from .._fileio import atomic_path
from ..analysis import evaluate
from ..io.recording import read_recording
from ..net.sensor import parse_endpoint

__all__ = ["SkeletonLogger", "log_recording", "save_rrd", "log_live", "FULL_CONFIDENCE"]

SENSOR_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
                  (227, 119, 194), (188, 189, 34)]
FULL_CONFIDENCE = 0.7  # drawn green: the default weight of a Tracked joint


def confidence_colours(confidence: np.ndarray) -> np.ndarray:
    """(M,) confidences -> (M, 3) uint8, red (0) through yellow to green (>= FULL_CONFIDENCE)."""
    c = np.clip(np.asarray(confidence, float) / FULL_CONFIDENCE, 0.0, 1.0)
    red = np.where(c < 0.5, 1.0, 2.0 * (1.0 - c))
    green = np.where(c < 0.5, 2.0 * c, 1.0)
    return (np.c_[red, green, np.zeros_like(c)] * 210).astype(np.uint8)


class SkeletonLogger:
    """Logs sensor poses, sensor views and fused frames to one Rerun recording stream."""

    def __init__(self, model=None, recording=None):
        self.model = model or _core.kinect_v2()
        self.parents = list(self.model.parents)
        self.recording = recording
        self._colour = {}
        self._people = set()  # fused track ids on screen
        rerun = require("rerun", "the viewer")

        self.rr = rerun
        rerun.log("world", rerun.ViewCoordinates.RIGHT_HAND_Y_UP, static=True, recording=recording)  # as the rig's world

    def colour(self, sensor: int):
        return self._colour.setdefault(sensor, SENSOR_COLOURS[len(self._colour) % len(SENSOR_COLOURS)])

    def _strips(self, positions, states):
        return [positions[[p, j]] for j, p in enumerate(self.parents) if p >= 0 and states[j] > 0 and states[p] > 0]

    def set_time(self, seconds: float, frame: int) -> None:
        rr = self.rr
        rr.set_time("time", duration=seconds, recording=self.recording)
        rr.set_time("frame", sequence=frame, recording=self.recording)

    def sensor_pose(self, sensor: int, pose) -> None:
        rr = self.rr
        path = f"world/sensors/sensor_{sensor}"
        rr.log(path, rr.Transform3D(translation=pose.translation, mat3x3=pose.rotation), static=True,
               recording=self.recording)
        rr.log(f"{path}/view", rr.Arrows3D(vectors=[[0.0, 0.0, 0.5]], colors=[self.colour(sensor)],
                                          labels=[f"sensor {sensor}"]), static=True, recording=self.recording)

    def sensor_view(self, sensor: int, positions: np.ndarray, states: np.ndarray) -> None:
        """positions (B, N, 3) world frame, states (B, N): every body the sensor sees."""
        rr = self.rr
        positions, states = positions.reshape(-1, self.model.num_joints, 3), states.reshape(-1, self.model.num_joints)
        seen = states > 0
        base = f"world/views/sensor_{sensor}"
        rr.log(f"{base}/joints", rr.Points3D(positions[seen], colors=[self.colour(sensor)],
                                             radii=np.where(states[seen] == 2, 0.025, 0.012)), recording=self.recording)
        strips = [s for p, st in zip(positions, states) for s in self._strips(p, st)]
        rr.log(f"{base}/bones", rr.LineStrips3D(strips, colors=[self.colour(sensor)], radii=0.006),
               recording=self.recording)

    def fused(self, frame) -> None:
        """One decoded fused frame: every person in it; those who left are cleared."""
        rr = self.rr
        people = {int(b) for b in frame.body_ids}
        for gone in self._people - people:
            rr.log(f"world/fused/{gone}", rr.Clear(recursive=True), recording=self.recording)
        self._people = people

        for b, body in enumerate(frame.body_ids):
            st = frame.states[b]
            seen = st > 0
            if frame.confidence is not None:
                colours = confidence_colours(frame.confidence[b][seen])
            else:
                colours = np.where(st[seen, None] == 2, [[0, 0, 0]], [[150, 150, 150]])
            base = f"world/fused/{int(body)}"
            rr.log(f"{base}/joints", rr.Points3D(frame.positions[b][seen], radii=0.03, colors=colours),
                   recording=self.recording)
            rr.log(f"{base}/bones", rr.LineStrips3D(self._strips(frame.positions[b], st), colors=[(0, 0, 0)],
                                                    radii=0.01), recording=self.recording)


def log_recording(rec, rig, model=None, recording=None, progress=None) -> int:
    """Logs a recording (path or Recording) with its rig (path or Rig) to a Rerun recording stream
    (default: the global one), calling progress(done, total) per fused frame if given. Returns
    the number of fused frames logged."""
    rec = read_recording(rec) if not hasattr(rec, "frames") else rec
    rig = _core.Rig.load(str(rig)) if not hasattr(rig, "poses") else rig
    log = SkeletonLogger(model, recording)
    views, view_states, sensors = evaluate.recording_views(rec, rig)
    fused = [f for f in rec.frames if f.sensor_id == _core.FUSED_SENSOR_ID]
    for sensor in sensors:
        log.sensor_pose(sensor, rig.poses[sensor])
    t0 = fused[0].timestamp_us
    for k, frame in enumerate(fused):
        log.set_time((frame.timestamp_us - t0) / 1e6, k)
        for s, sensor in enumerate(sensors):
            log.sensor_view(sensor, views[k, s], view_states[k, s])
        log.fused(frame)
        if progress:
            progress(k + 1, len(fused))
    return len(fused)


def save_rrd(rec, rig, out, model=None, progress=None) -> int:
    """Writes the recording as a Rerun .rrd file (written beside, then moved into place)."""
    rr = require("rerun", "the viewer")

    with atomic_path(out) as tmp:
        stream = rr.RecordingStream("mvmocap")
        stream.save(str(tmp))
        count = log_recording(rec, rig, model, recording=stream, progress=progress)
        stream.flush()
        stream.disconnect()
    return count


def listen_socket(address: str) -> socket.socket:
    """A UDP socket bound to HOST:PORT ([v6]:PORT), for a server's --output / --raw-output."""
    host, port = parse_endpoint(address, "--listen")
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise OSError(f"--listen {address}: {exc.strerror or exc}") from None
    return sock


def log_live(sock: socket.socket, rig=None, model=None, recording=None, frames: int | None = None,
             seconds: float | None = None, status=sys.stderr) -> dict:
    """Logs what a server sends to `sock` (its --output: fused frames; its --raw-output: the
    sensors' datagrams, moved into the world frame with the rig) until `frames` fused frames,
    `seconds`, or Ctrl-C. Datagrams that do not decode, and sensors the rig does not know, are
    counted and left out. Prints a status line to `status` every second. Returns the counts."""
    log = SkeletonLogger(model, recording)
    poses = dict(rig.poses) if rig is not None else {}
    counts = {"fused": 0, "sensor": 0, "bad": 0, "unknown_sensor": 0}
    posed, t0, start = set(), None, time.monotonic()

    def show(data: bytes) -> str:  # -> the count it adds to
        nonlocal t0
        try:
            frame = decode_frame(data)
        except ValueError:
            return "bad"
        if frame.sensor_id != _core.FUSED_SENSOR_ID and rig is not None and frame.sensor_id not in poses:
            return "unknown_sensor"
        now = time.monotonic()
        t0 = now if t0 is None else t0
        log.set_time(now - t0, counts["fused"])
        if frame.sensor_id == _core.FUSED_SENSOR_ID:
            log.fused(frame)
            return "fused"
        pose = poses.get(frame.sensor_id, _core.Transform())
        if frame.sensor_id not in posed:
            log.sensor_pose(frame.sensor_id, pose)
            posed.add(frame.sensor_id)
        world = pose.apply(np.nan_to_num(frame.positions.reshape(-1, 3))).reshape(frame.positions.shape)
        log.sensor_view(frame.sensor_id, world, frame.states)
        return "sensor"

    last_status = start
    sock.settimeout(0.25)
    try:
        while (frames is None or counts["fused"] < frames) and (seconds is None or time.monotonic() - start < seconds):
            try:
                counts[show(sock.recv(65536))] += 1
            except socket.timeout:
                pass
            if status is not None and time.monotonic() - last_status >= 1.0:
                last_status = time.monotonic()
                print(f"\rview: {counts['fused']} fused frames, {counts['sensor']} sensor frames"
                      + (f", {counts['bad']} bad" if counts["bad"] else ""), end="", file=status, flush=True)
    except KeyboardInterrupt:
        pass
    if status is not None and last_status > start:
        print(file=status)
    return counts


def show(recording, rig, *, sock=None, save=None, web: bool = False, spawn: bool = False, frames=None, seconds=None,
         port: int = 9090, grpc_port: int = 9876, listen: str | None = None):
    """Shows a recording (a path) or, with `sock` (listen_socket's), a running server's stream in
    Rerun: to an .rrd file being written (`save`, live only), Rerun's web viewer served on 127.0.0.1
    until Ctrl-C (`web`), and/or a spawned native viewer (`spawn`). Live, returns the counts of
    log_live; for a recording, None once served."""
    rr = require("rerun", "mvmocap view")
    stream = rr.RecordingStream("mvmocap")
    with atomic_path(save) if save else contextlib.nullcontext() as tmp:
        sinks = []
        if save:
            sinks.append(rr.FileSink(str(tmp)))
        if web:  # only on this machine: the viewer shows what the sensors see
            server = rr.GrpcServerSink("127.0.0.1", grpc_port)
            sinks.append(server)
            grpc = server.uri
            rr.serve_web_viewer(web_port=port, open_browser=False, connect_to=grpc)
            where = f"http://127.0.0.1:{port}/?url={quote(grpc, safe='')}"
        if spawn:
            rr.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if sinks:
            stream.set_sinks(*sinks)
        if sock is None:
            count = log_recording(recording, rig, recording=stream, progress=_progress.bar("logging", unit="frames"))
            stream.flush()
            print(f"serving {count} fused frames: open {where} ; Ctrl-C stops" if web
                  else f"{count} fused frames sent to the viewer", flush=True)
            try:
                while web:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
            return None
        print(f"listening on {listen} for a server's --output (fused) and --raw-output (sensors)"
              + (f"; open {where}" if web else "") + (f"; writing {save}" if save else "")
              + "; Ctrl-C stops", flush=True)
        try:
            counts = log_live(sock, rig, recording=stream, frames=frames, seconds=seconds)
        finally:
            sock.close()
        stream.flush()
        if save:
            stream.disconnect()
    return counts
