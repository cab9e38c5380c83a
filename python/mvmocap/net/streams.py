"""Live streams of the fused skeleton for other applications: Lab Streaming Layer and OSC.

Both take the fused frames as `mm.Server.frames()` (or `mm.decode_frame`) gives them; `relay`
runs the loop. `mvmocap serve ... --lsl NAME --osc HOST:PORT` does the same from the command line.

LSL (`pylsl`): one outlet, type "MoCap", one sample per fused frame of the first fused body (the
lowest track id in the frame), 5 float32 channels per joint: x, y, z (metres, world frame; NaN
where NotTracked), the tracking state (0, 1, 2) and the fused joint's confidence (0..1,
docs/method.md; NaN when the frame carries none). The stream's metadata describes every channel
(label `<Joint>_<x|y|z|state|confidence>`, type `PositionX/Y/Z`, `TrackingState` or
`Confidence`, unit) and the skeleton
(`desc/skeleton/joint`: name and parent). Sample timestamps are LSL clock times of the frame's
capture: the frame's capture time on the server's clock, moved onto `pylsl.local_clock()`.

OSC (`python-osc`), one bundle per fused frame, to HOST:PORT over UDP:

    /mvmocap/frame                  int sequence, double capture time (Unix seconds), int bodies
    /mvmocap/body/<id>/<Joint>      float x, float y, float z, int state, float confidence

(one message per joint; the prefix `/mvmocap` is settable; NotTracked joints are sent with NaN
coordinates and state 0; the confidence is NaN when the frame carries none).
"""

from __future__ import annotations

import time
from typing import Iterable

import numpy as np

from .. import _core
from .._extras import require

__all__ = ["LslOutlet", "OscSender", "relay"]


def _confidence(frame, b: int) -> np.ndarray:
    """Body b's per-joint fused confidence, NaN when the frame carries none."""
    if frame.confidence is None:
        return np.full(frame.positions.shape[1], np.nan)
    return frame.confidence[b]


class LslOutlet:
    def __init__(self, name: str = "mvmocap", model=None, rate_hz: float = 30.0, source_id: str | None = None):
        pylsl = require("pylsl", "an LSL outlet")

        self._pylsl = pylsl
        self.model = model or _core.kinect_v2()
        n = self.model.num_joints
        info = pylsl.StreamInfo(name, "MoCap", 5 * n, rate_hz, "float32", source_id or f"mvmocap-{name}")
        desc = info.desc()
        desc.append_child_value("manufacturer", "mvmocap")
        desc.append_child_value("model", self.model.name)
        channels = desc.append_child("channels")
        for joint in self.model.joint_names:
            for axis in "xyz":
                ch = channels.append_child("channel")
                ch.append_child_value("label", f"{joint}_{axis}")
                ch.append_child_value("type", f"Position{axis.upper()}")
                ch.append_child_value("unit", "meters")
            ch = channels.append_child("channel")
            ch.append_child_value("label", f"{joint}_state")
            ch.append_child_value("type", "TrackingState")
            ch.append_child_value("unit", "0 NotTracked, 1 Inferred, 2 Tracked")
            ch = channels.append_child("channel")
            ch.append_child_value("label", f"{joint}_confidence")
            ch.append_child_value("type", "Confidence")
            ch.append_child_value("unit", "0..1, the fused joint's (docs/method.md)")
        skeleton = desc.append_child("skeleton")
        for joint, parent in zip(self.model.joint_names, self.model.parents):
            j = skeleton.append_child("joint")
            j.append_child_value("name", joint)
            j.append_child_value("parent", self.model.joint_names[parent] if parent >= 0 else "")
        self.outlet = pylsl.StreamOutlet(info)
        self.sent = 0

    def send(self, frame) -> bool:
        """Pushes the frame's first body (lowest track id); False when the frame has none."""
        if len(frame.body_ids) == 0:
            return False
        b = int(np.argmin(frame.body_ids))
        if frame.positions.shape[1] != self.model.num_joints:
            raise ValueError(f"frame: {frame.positions.shape[1]} joints, the outlet's model has {self.model.num_joints}")
        sample = np.concatenate([frame.positions[b], frame.states[b][:, None].astype(np.float64),
                                 _confidence(frame, b)[:, None]], axis=1).ravel()
        age_s = time.time() - frame.timestamp_us / 1e6  # how long ago it was captured
        self.outlet.push_sample(sample.astype(np.float32).tolist(), self._pylsl.local_clock() - age_s)
        self.sent += 1
        return True


class OscSender:
    def __init__(self, host: str, port: int, prefix: str = "/mvmocap", model=None):
        UDPClient = require("pythonosc.udp_client", "OSC output").UDPClient

        if not prefix.startswith("/") or prefix.endswith("/"):
            raise ValueError(f"prefix: '{prefix}' must start with '/' and not end with one")
        self.client = UDPClient(host, int(port))
        self.prefix = prefix
        self.model = model or _core.kinect_v2()
        self.sent = 0

    def send(self, frame) -> None:
        from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
        from pythonosc.osc_message_builder import OscMessageBuilder

        bundle = OscBundleBuilder(IMMEDIATELY)
        head = OscMessageBuilder(f"{self.prefix}/frame")
        head.add_arg(int(frame.sequence), "i")
        head.add_arg(frame.timestamp_us / 1e6, "d")
        head.add_arg(len(frame.body_ids), "i")
        bundle.add_content(head.build())
        for b, body in enumerate(frame.body_ids):
            confidence = _confidence(frame, b)
            for j, joint in enumerate(self.model.joint_names):
                m = OscMessageBuilder(f"{self.prefix}/body/{int(body)}/{joint}")
                for v in frame.positions[b, j]:
                    m.add_arg(float(v), "f")
                m.add_arg(int(frame.states[b, j]), "i")
                m.add_arg(float(confidence[j]), "f")
                bundle.add_content(m.build())
        self.client.send(bundle.build())
        self.sent += 1


def relay(frames: Iterable, outlets: Iterable) -> int:
    """Sends every frame to every outlet (LslOutlet, OscSender: anything with .send(frame));
    returns the count."""
    outlets = list(outlets)
    count = 0
    for frame in frames:
        for o in outlets:
            o.send(frame)
        count += 1
    return count
