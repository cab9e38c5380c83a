"""Live streams for other applications: an LSL inlet and an OSC server on this machine receive
the fused skeleton, from a script and from `mvmocap serve --lsl/--osc`."""

import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pylsl
import pytest

import mvmocap as mm
from mvmocap.net import streams
from mvmocap.sim import poses as synthetic

from conftest import tracked


def fused_frame(seq, walk, bodies=(3,)):
    st = tracked(1, len(bodies), 25)[0]
    st[:, 21] = 0
    confidence = np.where(st > 0, 0.5 + 0.01 * np.arange(25), 0.0)
    data = mm.encode_frame(mm.FUSED_SENSOR_ID, seq, time.time_ns() // 1000 - 20_000,
                           np.stack([walk + [2.0 * b, 0, 0] for b in range(len(bodies))]), st, body_ids=list(bodies),
                           confidence=confidence)
    return mm.decode_frame(data)


class OscInbox:
    def __init__(self):
        from pythonosc.dispatcher import Dispatcher
        from pythonosc.osc_server import ThreadingOSCUDPServer

        self.messages = []
        d = Dispatcher()
        d.set_default_handler(lambda address, *args: self.messages.append((address, args)))
        self.server = ThreadingOSCUDPServer(("127.0.0.1", 0), d)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


def test_lsl_outlet_layout_timestamps_and_samples():
    name = f"mvmocap-test-{time.time_ns()}"
    outlet = streams.LslOutlet(name)
    found = pylsl.resolve_byprop("name", name, timeout=5)
    assert len(found) == 1
    inlet = pylsl.StreamInlet(found[0])
    info = inlet.info(timeout=5)
    assert info.type() == "MoCap" and info.channel_count() == 125 and info.channel_format() == pylsl.cf_float32
    ch = info.desc().child("channels").child("channel")
    labels, types = [], []
    while not ch.empty():
        labels.append(ch.child_value("label"))
        types.append(ch.child_value("type"))
        ch = ch.next_sibling()
    assert labels[:6] == ["SpineBase_x", "SpineBase_y", "SpineBase_z", "SpineBase_state", "SpineBase_confidence",
                          "SpineMid_x"]
    assert len(labels) == 125 and types[:5] == ["PositionX", "PositionY", "PositionZ", "TrackingState", "Confidence"]
    joint = info.desc().child("skeleton").child("joint").next_sibling()
    assert joint.child_value("name") == "SpineMid" and joint.child_value("parent") == "SpineBase"
    inlet.open_stream(timeout=5)
    walk = synthetic.walking(5) + [0.0, 0.0, 2.5]
    time.sleep(0.2)
    for f in range(5):
        assert outlet.send(fused_frame(f, walk[f], bodies=(8, 3)))
        time.sleep(0.02)
    got = []
    while len(got) < 5:
        sample, stamp = inlet.pull_sample(timeout=5)
        assert sample is not None, f"only {len(got)} samples arrived"
        got.append((np.array(sample).reshape(25, 5), stamp))
    for f, (s, stamp) in enumerate(got):
        # Body 3 (the lowest id) was second in the frame: 2 m to the side.
        np.testing.assert_allclose(s[[0, 5], :3], (walk[f] + [2.0, 0, 0])[[0, 5]], atol=1e-5)
        assert s[21, 3] == 0 and np.isnan(s[21, :3]).all() and s[0, 3] == 2
        np.testing.assert_allclose(s[[0, 13], 4], [0.5, 0.63], atol=1e-6)  # the fused joints' confidence
        assert abs(pylsl.local_clock() - stamp) < 5.0  # on LSL's clock, captured just before
    assert got[-1][1] > got[0][1]


def test_osc_messages_per_joint():
    inbox = OscInbox()
    try:
        sender = streams.OscSender("127.0.0.1", inbox.port)
        walk = synthetic.walking(2) + [0.0, 0.0, 2.5]
        sender.send(fused_frame(7, walk[0], bodies=(3, 4)))
        deadline = time.monotonic() + 5
        while len(inbox.messages) < 51 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        inbox.close()
    got = dict(inbox.messages)
    assert got["/mvmocap/frame"][0] == 7 and got["/mvmocap/frame"][2] == 2
    x, y, z, state, confidence = got["/mvmocap/body/3/KneeLeft"]
    np.testing.assert_allclose([x, y, z], walk[0][13], atol=1e-5)
    assert state == 2 and confidence == pytest.approx(0.63, abs=1e-6)
    assert got["/mvmocap/body/4/SpineBase"][0] == pytest.approx(walk[0][0][0] + 2.0, abs=1e-5)
    assert got["/mvmocap/body/3/HandTipLeft"][3] == 0
    assert len(inbox.messages) == 1 + 2 * 25


@pytest.mark.slow
@pytest.mark.e2e
def test_mvmocap_serve_relays_to_lsl_and_osc():
    inbox = OscInbox()
    name = f"mvmocap-serve-{time.time_ns()}"
    serve = subprocess.Popen([sys.executable, "-m", "mvmocap.cli", "serve", "--listen", "127.0.0.1:0", "--lsl", name,
                              "--osc", f"127.0.0.1:{inbox.port}"], stderr=subprocess.PIPE, text=True)
    try:
        port = None
        for _ in range(20):
            line = serve.stderr.readline()
            if "listening on 127.0.0.1:" in line:
                port = int(line.split("listening on 127.0.0.1:")[1].split()[0])
                break
        assert port, "the server did not start"
        found = pylsl.resolve_byprop("name", name, timeout=10)
        assert found
        inlet = pylsl.StreamInlet(found[0])
        inlet.open_stream(timeout=5)
        walk = synthetic.walking(30) + [0.0, 0.0, 2.5]
        with mm.SensorClient("127.0.0.1", port, sensor_id=0) as client:
            for f in range(30):
                client.send(walk[f][None], tracked(1, 1, 25)[0])
                time.sleep(1 / 30)
        samples = []
        while True:
            sample, _ = inlet.pull_sample(timeout=2)
            if sample is None:
                break
            samples.append(sample)
        assert len(samples) >= 25
        last = np.array(samples[-1]).reshape(25, 5)
        np.testing.assert_allclose(last[0, :3], walk[-1][0], atol=1e-4)
        assert last[0, 4] == pytest.approx(0.7)  # one Tracked sensor under 'state': its weight
        assert sum(1 for a, _ in inbox.messages if a == "/mvmocap/frame") >= 25
    finally:
        serve.send_signal(signal.SIGTERM)
        _, err = serve.communicate(timeout=20)
        inbox.close()
    assert serve.returncode == 0, err
    assert "final {" in err and '"received":30' in err  # the native server's own final statistics came through
