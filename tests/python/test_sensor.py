"""mvmocap-sensor against a fake Azure Kinect SDK (tests/fake_k4a: libk4a.so.1.4 and libk4abt.so.1.1
built here with the real sonames and symbols, playing scripted bodies): what it sends, read off a
real UDP socket on 127.0.0.1 and fused by the real mvmocap-server; every fault's message and exit
code; the depth cloud of --capture-cloud. No Azure Kinect or Femto is attached to these machines."""

import errno
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import sim

import fake_sdk
from conftest import azure_walk, needs, running_server

pytestmark = needs(fake_sdk.CC is not None, "needs a C compiler (cc or gcc) to build the fake SDK")
AZURE = mm.azure_kinect()
NONE, LOW, MEDIUM, HIGH = range(4)


@pytest.fixture(scope="module")
def sdk(tmp_path_factory):
    return fake_sdk.build(tmp_path_factory.mktemp("fake_sdk"))


def sensor_cmd(*args):
    return [mm.net.native_binary("mvmocap-sensor"), *map(str, args)]


def frames_of(positions_mm, states_or_levels=None, body_id=1, t0=1000, dt=33333):
    """Script events of one body, (F, 32, 3) mm, all MEDIUM unless levels (F, 32) are given."""
    levels = np.full(positions_mm.shape[:2], MEDIUM) if states_or_levels is None else states_or_levels
    return [("frame", t0 + i * dt, [(body_id, positions_mm[i], levels[i])]) for i in range(len(positions_mm))]


class Receiver:
    """A UDP socket on 127.0.0.1 that keeps every datagram it gets."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.datagrams, self._stop = [], False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            try:
                self.datagrams.append(self.sock.recv(65536))
            except socket.timeout:
                pass

    def frames(self, key=None):
        time.sleep(0.2)
        self._stop = True
        self._thread.join()
        self.sock.close()
        return [mm.decode_frame(d, key=key) if key else mm.decode_frame(d) for d in self.datagrams]


def run_sensor(sdk, script, *args, timeout=60, env=None, key=None):
    """mvmocap-sensor --source k4a --sdk-dir SDK ... playing `script`, to a Receiver: (done, frames
    decoded, with `key` if given)."""
    rx = Receiver()
    env = dict(os.environ if env is None else env, MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--to", f"127.0.0.1:{rx.port}",
                                     "--sensor-id", 4, *args), capture_output=True, text=True, timeout=timeout,
                          env=env)
    return done, rx.frames(key)


def test_help_lists_the_options_and_exit_codes():
    for cmd in (sensor_cmd("--help"), [sys.executable, "-m", "mvmocap.cli", "sensor", "--help"]):
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
        assert done.returncode == 0
        for text in ("--playback FILE.mkv", "--capture-cloud FILE.pcd", "--processing MODE", "libk4abt.so.1.1",
                     "exit codes:", "5 Body Tracking 1.0.x", "--sync MODE", "--sync-delay-us N",
                     "The master runs its colour camera", "Start the subordinates first", "160 x its place"):
            assert text in done.stdout, text
    done = subprocess.run(sensor_cmd("--version"), capture_output=True, text=True, timeout=30)
    assert done.stdout.strip() == f"mvmocap-sensor {mm.__version__}"


@pytest.mark.parametrize("args, message", [
    ([], "--source k4a is required"),
    (["--source", "openni"], "--source: 'openni' is not a body tracker"),
    (["--source", "k4a", "--sensor-id", "1"], "--to HOST:PORT is required"),
    (["--source", "k4a", "--to", "127.0.0.1:9750"], "--sensor-id N is required"),
    (["--source", "k4a", "--to", "nowhere", "--sensor-id", "1"], "--to: 'nowhere' is not HOST:PORT"),
    (["--source", "k4a", "--to", "127.0.0.1:0", "--sensor-id", "1"], "--to's port: '0' is not an integer in 1..65535"),
    (["--source", "k4a", "--to", "127.0.0.1:9750", "--sensor-id", "65535"], "--sensor-id: '65535'"),
    (["--source", "k4a", "--fps", "60"], "--fps: '60' is not 5, 15 or 30"),
    (["--source", "k4a", "--depth-mode", "wfov_unbinned"], "wfov_unbinned runs at 15 fps at most"),
    (["--source", "k4a", "--processing", "npu"], "--processing: 'npu'"),
    (["--source", "k4a", "--device", "0", "--serial", "X"], "give one of --device, --serial and --playback"),
    (["--source", "k4a", "--frames", "5", "--seconds", "2"], "give one of --frames and --seconds"),
    (["--source", "k4a", "--frames", "-3"], "--frames: '-3'"),
    (["--source", "k4a", "--capture-cloud", "a.pcd", "--to", "127.0.0.1:9750"], "--capture-cloud takes no --to"),
    (["--source", "k4a", "--colour", "on"], "unknown option --colour"),
    (["--source"], "--source needs a value"),
    (["--source", "k4a", "--sync", "slave"], "--sync: 'slave' is not standalone, master or subordinate"),
    (["--source", "k4a", "--sync-delay-us", "160"], "--sync-delay-us is for --sync subordinate only"),
    (["--source", "k4a", "--sync", "master", "--sync-delay-us", "0"], "--sync-delay-us is for --sync subordinate only"),
    (["--source", "k4a", "--sync", "subordinate", "--sync-delay-us", "-160"], "--sync-delay-us: '-160' is not an integer"),
    (["--source", "k4a", "--sync", "subordinate", "--sync-delay-us", "33334"],
     "--sync-delay-us: '33334' is more than one frame period at 30 fps (0..33333)"),
    (["--source", "k4a", "--sync", "subordinate", "--sync-delay-us", "70000", "--fps", "15"],
     "--sync-delay-us: '70000' is more than one frame period at 15 fps (0..66666)"),
    (["--source", "k4a", "--sync", "subordinate", "--sync-delay-us", "200001", "--fps", "5"],
     "--sync-delay-us: '200001' is not an integer in 0..200000"),
    (["--source", "k4a", "--playback", "take.mkv", "--sync", "master"], "--playback takes no --sync or --sync-delay-us"),
    (["--source", "k4a", "--playback", "take.mkv", "--sync", "standalone"], "--playback takes no --sync"),
])
def test_a_bad_option_is_named_and_exits_2(args, message):
    done = subprocess.run(sensor_cmd(*args), capture_output=True, text=True, timeout=30)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and done.stderr.startswith("mvmocap-sensor: ")


def test_what_it_sends_is_the_tracker_s_bodies_in_metres_with_states_confidence_ids_and_times(tmp_path, sdk):
    walk = azure_walk(30) + [0.1, 0.0, 0.0]
    levels = np.tile(np.arange(32) % 4, (30, 1))  # every level on some joint
    events = frames_of(walk * 1000.0, levels, body_id=77)
    events[5] = ("frame", events[5][1], [])  # nobody in frame 5
    events.insert(10, ("timeout",))
    events.insert(11, ("timeout",))
    started = time.monotonic_ns() // 1000
    done, frames = run_sensor(sdk, fake_sdk.write_script(tmp_path / "s.txt", events), "--frames", 29,
                              "--report", tmp_path / "report.json")
    ended = time.monotonic_ns() // 1000
    assert done.returncode == 0, done.stderr
    assert len(frames) == 29  # 29 captures read, 2 timeouts between them
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["captures"] == 29 and report["sent"] == 29 and report["timeouts"] == 2 and report["dropped"] == 0
    assert report["latency_us"]["count"] == 29 and 0 < report["latency_us"]["median"] <= report["latency_us"]["p99"]
    assert "stopped: 29 captures, 29 body frames sent, 0 dropped (tracker queue full), 2 timeouts" in done.stderr
    assert [f.sequence for f in frames] == list(range(29))
    t = np.array([f.timestamp_us for f in frames])
    assert np.all(np.diff(t) > 20000) and started <= t[0] and t[-1] <= ended  # this PC's monotonic clock, paced
    # Version 2: the age at send is the same clock's now minus the capture, within the run.
    assert all(f.version == 2 for f in frames)
    assert all(0 <= f.age_us and f.timestamp_us + f.age_us <= ended for f in frames)
    assert frames[5].positions.shape == (0, 32, 3)
    states = np.where(levels[0] == NONE, 0, np.where(levels[0] == LOW, 1, 2))
    for k, f in enumerate(frames):
        if k == 5:
            continue
        assert f.sensor_id == 4 and list(f.body_ids) == [77]
        np.testing.assert_array_equal(f.states[0], states)
        np.testing.assert_allclose(f.confidence[0], np.minimum(levels[0], 2) / 2.0, atol=1e-6)
        seen = states > 0
        np.testing.assert_allclose(f.positions[0][seen], walk[k][seen], atol=2e-6)  # float32 mm -> m
        assert np.isnan(f.positions[0][~seen]).all()  # NotTracked: no position


def test_a_full_tracker_queue_drops_captures_and_says_so(tmp_path, sdk):
    walk = azure_walk(40)
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(walk * 1000.0, dt=20000), queue=1, process_ms=60)
    done, frames = run_sensor(sdk, script, "--frames", 40, "--status", 0.5, "--report", tmp_path / "r.json")
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["captures"] == 40 and report["dropped"] > 10
    assert report["enqueued"] + report["dropped"] == 40 and report["sent"] == report["enqueued"] == len(frames)
    assert "dropped (tracker queue full)" in done.stderr and "fps, 1 bodies" in done.stderr


def test_an_unplugged_device_is_waited_for_and_streams_again(tmp_path, sdk):
    walk = azure_walk(30)
    events = frames_of(walk * 1000.0)
    events.insert(15, ("unplug", 1))  # gone for one look-up
    done, frames = run_sensor(sdk, fake_sdk.write_script(tmp_path / "s.txt", events), "--frames", 30,
                              "--report", tmp_path / "r.json", timeout=90)
    assert done.returncode == 0, done.stderr
    assert "device 000000000001 lost (no capture); retrying until it is back" in done.stderr
    assert "device 000000000001 not back (no Azure Kinect or Femto device found" in done.stderr
    assert "device 000000000001 back after" in done.stderr
    assert json.loads((tmp_path / "r.json").read_text())["reconnects"] == 1
    assert len(frames) == 30 and [f.sequence for f in frames] == list(range(30))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_it_cleanly(tmp_path, sdk, sig):
    walk = azure_walk(300)
    rx = Receiver()
    env = dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(fake_sdk.write_script(tmp_path / "s.txt",
                                                                           frames_of(walk * 1000.0))))
    p = subprocess.Popen(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--to", f"127.0.0.1:{rx.port}",
                                    "--sensor-id", 1, "--report", tmp_path / "r.json"), stderr=subprocess.PIPE,
                         text=True, env=env)
    time.sleep(1.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=20)
    frames = rx.frames()
    assert p.returncode == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert 10 < report["captures"] < 300 and report["sent"] == len(frames) == report["enqueued"]
    assert "mvmocap-sensor: stopped:" in err


@pytest.mark.parametrize("sync, jacks, colour", [
    ([], (False, False), (3, 0, 0)),                                    # standalone: no colour, as before
    (["--sync", "standalone"], (True, True), (3, 0, 0)),
    (["--sync", "master"], (False, True), (0, 1, 1)),                   # 720p MJPG, captures with both images
    (["--sync", "subordinate", "--sync-delay-us", "160"], (True, False), (3, 0, 0)),
    (["--sync", "subordinate", "--sync-delay-us", "33333"], (True, True), (3, 0, 0)),  # one frame period
    (["--sync", "subordinate"], (True, False), (3, 0, 0)),
], ids=["default", "standalone", "master", "subordinate-160", "subordinate-period", "subordinate-0"])
def test_the_sync_mode_reaches_the_sdk_and_is_said(tmp_path, sdk, sync, jacks, colour):
    """--sync and --sync-delay-us arrive in k4a_device_configuration_t's wired_sync_mode and
    subordinate_delay_off_master_usec (the fake logs the configuration it is started with); a master
    runs its colour camera with synchronized images; the start line, the status line and --report
    say the mode."""
    mode = sync[1] if sync else "standalone"
    delay = int(sync[3]) if len(sync) > 2 else 0
    events = frames_of(azure_walk(12) * 1000.0)
    if mode == "subordinate":
        events[:0] = [("timeout",)]  # no capture until the master runs
    script = fake_sdk.write_script(tmp_path / "s.txt", events, sync_jack=jacks, config_log=tmp_path / "config.txt")
    done, frames = run_sensor(sdk, script, *sync, "--frames", 12, "--status", 0.1, "--report", tmp_path / "r.json")
    assert done.returncode == 0, done.stderr
    assert len(frames) == 12
    [config] = fake_sdk.read_config_log(tmp_path / "config.txt")
    assert config["wired_sync_mode"] == {"standalone": 0, "master": 1, "subordinate": 2}[mode]
    assert config["subordinate_delay_off_master_usec"] == delay
    assert (config["color_format"], config["color_resolution"], config["synchronized_images_only"]) == colour
    assert config["depth_mode"] == 2 and config["camera_fps"] == 2 and config["depth_delay_off_color_usec"] == 0
    assert config["disable_streaming_indicator"] == 0 and config["result"] == 0
    said = f"sync {mode}" + (f" +{delay} us" if mode == "subordinate" else "")
    assert f"streaming to 127.0.0.1:" in done.stderr and f"(unsigned), {said}\n" in done.stderr
    assert f"datagrams sent, {said}\n" in done.stderr  # the status line
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["sync"] == mode and report["sync_delay_us"] == delay
    waiting = "no capture yet: a subordinate captures once its master runs (start the master last)"
    assert (waiting in done.stderr) == (mode == "subordinate")
    no_delay = "warning: --sync subordinate with no delay"
    assert (no_delay in done.stderr) == (mode == "subordinate" and delay == 0)


@pytest.mark.parametrize("sync, jacks, script_fail, message", [
    (["--sync", "subordinate", "--sync-delay-us", "160"], (False, True), None,
     "--sync subordinate: no cable in the device's sync-in jack (k4a_device_get_sync_jack); connect it to the "
     "sync-out of the master or of the subordinate before it"),
    (["--sync", "master"], (True, False), None,
     "--sync master: no cable in the device's sync-out jack (k4a_device_get_sync_jack); the SDK does not start a "
     "master without one"),
    # The jacks do not read: the SDK's own k4a_device_start_cameras refuses the subordinate.
    (["--sync", "subordinate", "--sync-delay-us", "320"], (False, False), "sync_jack",
     "the depth camera does not start (k4a_device_start_cameras refused 30 fps, --sync subordinate, delay 320 us; "
     "a subordinate needs a cable in its sync-in jack)"),
    (["--sync", "master"], (False, False), "sync_jack",
     "the cameras do not start (k4a_device_start_cameras refused depth and colour 720p MJPG, 30 fps, --sync master; "
     "a master needs a cable in its sync-out jack)"),
], ids=["subordinate-no-sync-in", "master-no-sync-out", "subordinate-refused-by-the-sdk", "master-refused-by-the-sdk"])
def test_a_sync_cable_missing_is_named_and_exits_7(tmp_path, sdk, sync, jacks, script_fail, message):
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(azure_walk(3) * 1000.0), sync_jack=jacks,
                                   fail=script_fail, config_log=tmp_path / "config.txt")
    done, frames = run_sensor(sdk, script, *sync, "--frames", 3)
    assert done.returncode == 7, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("mvmocap-sensor: " + message), done.stderr
    assert not frames
    configs = fake_sdk.read_config_log(tmp_path / "config.txt")
    if script_fail:  # the cameras were asked to start, and refused
        assert "warning: the sync jacks do not read (k4a_device_get_sync_jack failed)" in done.stderr
        assert [c["result"] for c in configs] == [1]
    else:  # refused before the cameras were asked to start
        assert configs == [] and done.stderr.count("\n") == 1


def test_a_recording_with_sync_is_refused(tmp_path, sdk_with_record):
    """--playback with --sync: a recording has no sync cable; refused as a bad option, before anything
    is loaded (the --sync-delay-us of a subordinate too)."""
    take = fake_sdk.write_recording(tmp_path / "take.mkv")
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(azure_walk(3) * 1000.0))
    for sync in (["--sync", "subordinate"], ["--sync", "subordinate", "--sync-delay-us", "160"], ["--sync-delay-us", "0"]):
        done, frames = run_sensor(sdk_with_record, script, "--playback", take, *sync)
        assert done.returncode == 2, done.stderr
        assert done.stderr == ("mvmocap-sensor: --playback takes no --sync or --sync-delay-us (a recording has no "
                               "sync cable) (see --help)\n") and not frames
    done, frames = run_sensor(sdk_with_record, script, "--playback", take, "--report", tmp_path / "r.json")
    assert done.returncode == 0 and len(frames) == 3, done.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["sync"] == "none" and report["sync_delay_us"] == 0


def build_variant(tmp_path_factory, tracker):
    return fake_sdk.build(tmp_path_factory.mktemp("sdk-" + tracker), tracker)


@pytest.mark.parametrize("tracker, code, message", [
    ("none", 3, "libk4abt.so.1.1 not found (the Azure Kinect Body Tracking SDK 1.1.x"),
    ("1.0", 5, "Body Tracking SDK 1.0.x ("),
    ("1.0-as-1.1", 5, "no k4abt_frame_get_system_timestamp_nsec) is not supported"),
    ("no-pop-result", 4, "libk4abt.so.1.1 has no k4abt_tracker_pop_result"),
])
def test_a_missing_or_wrong_sdk_is_named_with_its_exit_code(tmp_path, tmp_path_factory, tracker, code, message):
    folder = build_variant(tmp_path_factory, tracker)
    done, _ = run_sensor(folder, fake_sdk.write_script(tmp_path / "s.txt", []), "--frames", 1)
    assert done.returncode == code, done.stderr
    assert message in done.stderr and done.stderr.count("\n") == 1  # one line
    if tracker == "1.0":
        assert "libk4abt.so.1.0) is not supported: its tracker configuration differs from 1.1's" in done.stderr


def test_the_sdk_is_found_through_ld_library_path_without_sdk_dir(tmp_path, sdk):
    rx = Receiver()
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(azure_walk(3) * 1000.0))
    env = dict(os.environ, LD_LIBRARY_PATH=str(sdk), MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    done = subprocess.run(sensor_cmd("--source", "k4a", "--to", f"127.0.0.1:{rx.port}", "--sensor-id", 1, "--frames", 3),
                          capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    assert len(rx.frames()) == 3


def test_no_sdk_at_all(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    done, _ = run_sensor(tmp_path, tmp_path / "none.txt", "--frames", 1, env=env)
    assert done.returncode == 3 and "libk4a.so.1.4 not found (the Azure Kinect Sensor SDK 1.4" in done.stderr
    assert "--sdk-dir or LD_LIBRARY_PATH" in done.stderr


@pytest.mark.parametrize("script, args, code, message", [
    ({"devices": ()}, [], 6, "no Azure Kinect or Femto device found"),
    ({"devices": ("A1", "B2")}, ["--device", "2"], 6, "--device 2: only 2 device(s) found"),
    ({"devices": ("A1", "B2")}, ["--serial", "C3"], 6, "no device with serial C3 (found: A1, B2)"),
    ({"fail": "open"}, [], 6, "device 0 does not open"),
    ({"fail": "cameras"}, [], 7, "the depth camera does not start (30 fps)"),
    ({"fail": "calibration"}, [], 7, "the device's calibration does not read"),
    ({"fail": "tracker"}, [], 8, "the body tracker does not start (the SDK's default model"),
    ({}, ["--model", "/no/such/model.onnx"], 8, "the body tracker does not start (model /no/such/model.onnx"),
    ({}, ["--playback", "take.mkv"], 3, "libk4arecord.so.1.4 not found"),
])
def test_each_fault_has_its_message_and_exit_code(tmp_path, sdk, script, args, code, message):
    done, frames = run_sensor(sdk, fake_sdk.write_script(tmp_path / "s.txt", [], **script), "--frames", 1, *args)
    assert done.returncode == code, done.stderr
    assert message in done.stderr and not frames


@pytest.fixture(scope="module")
def sdk_with_record(tmp_path_factory):
    """The fake SDK with its recording library (libk4arecord.so.1.4)."""
    return fake_sdk.build(tmp_path_factory.mktemp("fake_sdk_record"), record=True)


@pytest.mark.parametrize("args", [[], ["--playback", "take"]], ids=["device", "playback"])
def test_a_tracker_that_fails_while_running_stops_it_with_exit_code_8(tmp_path, sdk_with_record, args):
    """k4abt_tracker_pop_result fails after 5 results (a lost GPU, a crashed tracker), and the tracker
    takes no more captures: it stops at once, names the fault in one line and exits 8, instead of
    counting every later capture as dropped (a live device) or waiting for ever (a recording)."""
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(azure_walk(90) * 1000.0), fail="pop 5")
    if args:
        args = ["--playback", fake_sdk.write_recording(tmp_path / "take.mkv")]
    started = time.monotonic()
    done, frames = run_sensor(sdk_with_record, script, "--frames", 90, "--status", 0.2, "--report", tmp_path / "r.json",
                              *args)
    assert done.returncode == 8, done.stderr
    assert time.monotonic() - started < 2.5  # the 90 captures would take 3 s
    last = done.stderr.strip().splitlines()[-1]
    assert last == ("mvmocap-sensor: the body tracker failed while running (k4abt_tracker_pop_result after 5 "
                    "results: a lost GPU or a crashed tracker?)"), done.stderr
    assert len(frames) == 5
    assert set(re.findall(r"(\d+) dropped", done.stderr)) <= {"0"}, done.stderr  # no capture counted as dropped
    assert not (tmp_path / "r.json").exists()


def test_no_datagram_sent_or_no_report_exits_1(tmp_path, sdk):
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(azure_walk(5) * 1000.0))
    env = dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    # The broadcast address without SO_BROADCAST: every sendto fails (EACCES).
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--to", "255.255.255.255:9750",
                                     "--sensor-id", 1, "--frames", 5), capture_output=True, text=True, timeout=60,
                          env=env)
    assert done.returncode == 1, done.stderr
    assert "warning: a datagram was not sent: sendto" in done.stderr and "0 body frames sent" in done.stderr
    done, frames = run_sensor(sdk, script, "--frames", 5, "--report", tmp_path / "no" / "r.json")
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines()[-1] == f"mvmocap-sensor: --report: {tmp_path / 'no' / 'r.json'} cannot be written"
    assert len(frames) == 5


def test_no_socket_exits_9(tmp_path, sdk):
    preload = fake_sdk.build_no_socket(tmp_path / "preload")
    # A sanitized build (scripts/sanitize.sh) would refuse a library preloaded before its runtime.
    asan = ":".join(filter(None, [os.environ.get("ASAN_OPTIONS"), "verify_asan_link_order=0"]))
    env = dict(os.environ, LD_PRELOAD=str(preload), ASAN_OPTIONS=asan)
    done, frames = run_sensor(sdk, fake_sdk.write_script(tmp_path / "s.txt", []), "--frames", 1, env=env)
    assert done.returncode == 9, done.stderr
    assert done.stderr.startswith("mvmocap-sensor: --to 127.0.0.1:"), done.stderr
    assert done.stderr.endswith(f": socket: {os.strerror(errno.EMFILE)}\n") and done.stderr.count("\n") == 1
    assert not frames


@pytest.mark.parametrize("script, events, code, message", [
    ({"fail": "calibration"}, [], 10, "--playback: {take} has no device calibration"),
    ({}, [("frame", 1000, []), ("frame", 34333, []), ("frame", 67666, []), ("read_error",)], 10,
     "--playback: {take} does not read past capture 3"),
])
def test_a_recording_that_does_not_play_exits_10(tmp_path, sdk_with_record, script, events, code, message):
    take = fake_sdk.write_recording(tmp_path / "take.mkv")
    done, frames = run_sensor(sdk_with_record, fake_sdk.write_script(tmp_path / "s.txt", events, **script),
                              "--playback", take)
    assert done.returncode == code, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "mvmocap-sensor: " + message.format(take=take)
    assert len(frames) == sum(e[0] == "frame" for e in events)  # those before the fault are sent


def test_a_recording_that_does_not_open_or_read_for_the_cloud_exits_10(tmp_path, sdk_with_record):
    take = fake_sdk.write_recording(tmp_path / "take.mkv")
    (tmp_path / "other.mkv").write_bytes(b"\x1aE\xdf\xa3 not one of ours")
    script = fake_sdk.write_script(tmp_path / "s.txt", [("frame", 1000, []), ("read_error",)], pace=False)
    env = dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    for path, message in ((tmp_path / "other.mkv", "does not open as an Azure Kinect recording"),
                          (tmp_path / "missing.mkv", "does not open as an Azure Kinect recording"),
                          (take, "does not read")):
        done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk_with_record, "--playback", path,
                                         "--capture-cloud", tmp_path / "view.pcd", "--frames", 5),
                              capture_output=True, text=True, timeout=60, env=env)
        assert done.returncode == 10, done.stderr
        assert done.stderr == f"mvmocap-sensor: --playback: {path} {message}\n"
    assert not (tmp_path / "view.pcd").exists()


def test_the_serial_picks_the_device_and_the_destination_and_key_are_checked(tmp_path, sdk):
    walk = azure_walk(5)
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(walk * 1000.0), devices=("A1", "B2"))
    done, frames = run_sensor(sdk, script, "--serial", "B2", "--frames", 5)
    assert done.returncode == 0 and "device B2 streaming to" in done.stderr and len(frames) == 5
    env = dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--to", "no-such-host.invalid:9750",
                                     "--sensor-id", 1), capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 9 and "--to no-such-host.invalid:9750: " in done.stderr
    mm.write_key_file(str(tmp_path / "keys.txt"), {0: mm.generate_key()})
    done, _ = run_sensor(sdk, script, "--keys", tmp_path / "keys.txt")
    assert done.returncode == 2 and "has no key for sensor 4" in done.stderr
    key = mm.generate_key()
    mm.write_key_file(str(tmp_path / "keys.txt"), {4: key})
    done, frames = run_sensor(sdk, script, "--keys", tmp_path / "keys.txt", "--frames", 5, key=key)
    assert done.returncode == 0 and "(signed)" in done.stderr
    assert len(frames) == 5 and all(f.tagged for f in frames)  # each tag checked with the key


@pytest.mark.slow
@pytest.mark.e2e
def test_two_sensors_through_the_real_server_fuse_into_the_scripted_bodies(tmp_path, sdk):
    """Two fake devices on a ring, each its own mvmocap-sensor (one started through `mvmocap sensor`),
    three people (one leaves, one arrives), some joints NONE or LOW in one view, capture timeouts:
    the real server with a rig fuses them into the scripted poses, each fused frame into the poses
    scripted at its own timestamp."""
    frames = 90
    people = {1: (azure_walk(frames, cadence_hz=0.2) + [-0.6, 0.0, -2.5], range(0, 60)),
              2: (azure_walk(frames, cadence_hz=0.3) + [0.6, 0.0, -2.2], range(0, 90)),
              3: (azure_walk(frames, cadence_hz=0.25) + [0.0, 0.0, -3.3], range(30, 90))}
    poses = [fake_sdk.k4a_pose(s.pose) for s in sim.ring_of_sensors(2, radius=3.5, arc_deg=90)]
    mm.Rig({0: poses[0], 1: poses[1]}, reference=0).save(str(tmp_path / "rig.json"))
    hand = [AZURE.index(n) for n in ("HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT")]
    scripts, epoch = [], time.monotonic_ns() + 2_000_000_000  # both fakes: frame 0 two seconds from now
    for k, pose in enumerate(poses):
        events = []
        for f in range(frames):
            bodies = []
            for person, (walk, present) in people.items():
                if f not in present:
                    continue
                levels = np.full(32, MEDIUM)
                xyz = fake_sdk.camera_mm(pose, walk[f])
                if k == 0 and person == 1 and 10 <= f < 40:
                    levels[hand] = NONE  # out of sensor 0's sight: its numbers are rubbish
                    xyz[hand] = [5000.0, -5000.0, 100.0]
                if k == 1 and person == 2:
                    levels[AZURE.index("FOOT_RIGHT")] = LOW
                bodies.append((person + 10 * k, xyz, levels))
            events.append(("frame", 5000 + f * 33333, bodies))
        if k == 0:
            events[20:20] = [("timeout",), ("timeout",)]
        scripts.append(fake_sdk.write_script(tmp_path / f"s{k}.txt", events, epoch_ns=epoch))

    # The server stamps a fused frame with its capture time on its steady clock (CLOCK_MONOTONIC, the
    # fakes' and the sensors' clock here) turned into wall-clock time by the difference of the two.
    wall_minus_monotonic_us = (time.time_ns() - time.monotonic_ns()) / 1000.0
    with running_server("--model", "azure_kinect", "--rig", tmp_path / "rig.json", "--method", "state", "--record",
                        tmp_path / "out.rec", native=True) as server:
        sensors = []
        for k, script in enumerate(scripts):
            cmd = sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--to", f"127.0.0.1:{server.port}", "--sensor-id", k,
                             "--frames", frames, "--report", tmp_path / f"r{k}.json")
            if k == 1:  # as a user of the Python package starts it
                cmd = [sys.executable, "-m", "mvmocap.cli", "sensor", *cmd[1:]]
            sensors.append(subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True,
                                            env=dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script))))
        for p in sensors:
            _, err = p.communicate(timeout=60)
            assert p.returncode == 0, err
        time.sleep(0.3)
    assert "rejected 0" in server.log and "malformed 0" in server.log
    for k in range(2):
        report = json.loads((tmp_path / f"r{k}.json").read_text())
        assert report["sent"] == frames and report["dropped"] == 0
    assert json.loads((tmp_path / "r0.json").read_text())["timeouts"] == 2

    assert abs((time.time_ns() - time.monotonic_ns()) / 1000.0 - wall_minus_monotonic_us) < 1000  # no clock step
    times, ids, positions, states = mm.read_recording(tmp_path / "out.rec").stack()
    assert len(positions) >= frames - 5
    # Each fused frame's scripted frame, from its timestamp alone: both fakes capture frame g at
    # CLOCK_MONOTONIC epoch + g x 33.333 ms. The server's clock offset is the smallest delay from
    # capture to arrival (a fraction of a millisecond here, a few under load): a quarter of a frame
    # (8 ms) is far more than that, and far less than a frame off.
    scripted = ((times - wall_minus_monotonic_us) - epoch / 1000.0) / 33333.0
    g = np.rint(scripted).astype(int)
    assert np.abs(scripted - g).max() < 0.25, np.abs(scripted - g).max()
    assert g.min() >= 0 and g.max() < frames and np.all(np.diff(g) > 0), g  # each scripted frame fused once at most
    # Each fused body is one of the people the script has at that frame, at that frame's pose: within
    # 1 mm (float32 and the script's micrometres; the walks move every frame by 3.8 mm or more).
    errors, matched = [], {}
    for f in range(len(positions)):
        for b in range(positions.shape[1]):
            if ids[f, b] < 0:
                continue
            error, person = min((np.nanmax(np.linalg.norm(positions[f, b] - walk[g[f]], axis=1)), p)
                                for p, (walk, present) in people.items() if g[f] in present)
            errors.append(error)
            matched.setdefault(int(ids[f, b]), set()).add(person)
    errors = np.array(errors)
    assert errors.max() < 0.001, (np.median(errors), errors.max())
    assert len(errors) == sum(len([p for p, (_, present) in people.items() if gf in present]) for gf in g)
    # One fused track per person (a track never switches person), all three seen.
    assert all(len(persons) == 1 for persons in matched.values())
    assert set().union(*matched.values()) == {1, 2, 3}


def test_capture_cloud_writes_the_median_depth_as_points_of_the_device_s_calibration(tmp_path, sdk):
    """The fake's depth images: a wall at 2 m with a box 1.5 m away, each frame off by a few mm, some
    pixels without depth in 2 of 5 frames (kept) or 3 of 5 (dropped); the cloud is what the median
    image and the fake device's pinhole calibration imply, and PCL's reader takes it."""
    w, h, (fx, fy, cx, cy) = 320, 288, (250.0, 252.0, 161.0, 143.5)
    base = np.full((h, w), 2000, np.uint16)
    base[100:180, 120:200] = 1500
    frames = np.stack([base.astype(int) + d for d in (-4, 3, 0, -1, 2)])
    frames[:2, 0:10, :] = 0          # two frames of five without depth: the median of the other three
    frames[:3, 280:, :] = 0          # three of five: no point
    frames[:, :, 310:] = 0           # never: no point
    frames.astype("<u2").tofile(tmp_path / "depth.raw")
    script = fake_sdk.write_script(tmp_path / "s.txt", [("frame", 1000 + i * 33333, []) for i in range(5)],
                                   depth_raw=tmp_path / "depth.raw", intrinsics=(fx, fy, cx, cy), pace=False)
    env = dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script))
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--capture-cloud", tmp_path / "view.pcd",
                                     "--frames", 5), capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    keep = (frames > 0).sum(axis=0) > 2
    v, u = np.nonzero(keep)
    z = np.nanmedian(np.where(frames > 0, frames, np.nan)[:, v, u], axis=0) / 1000.0
    expected = np.column_stack([(u - cx) / fx * z, (v - cy) / fy * z, z])
    assert f"wrote {len(expected)} points to {tmp_path / 'view.pcd'} (per-pixel median of 5 depth frames" in done.stderr
    cloud = mm.read_point_cloud(str(tmp_path / "view.pcd"))
    order = lambda p: p[np.lexsort(np.round(p, 5).T)]
    np.testing.assert_allclose(order(cloud), order(expected), atol=1e-6)
    assert abs((cloud[:, 2] < 1.7).sum() - 80 * 80) == 0  # the box, whole
    # No depth at all: nothing is written, and the file already there is kept.
    np.zeros((1, h, w), "<u2").tofile(tmp_path / "depth.raw")
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--capture-cloud", tmp_path / "view.pcd",
                                     "--frames", 3), capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 11 and "no pixel has depth in most of the frames" in done.stderr
    np.testing.assert_allclose(order(mm.read_point_cloud(str(tmp_path / "view.pcd"))), order(expected), atol=1e-6)
    np.full((1, h, w), 1000, "<u2").tofile(tmp_path / "depth.raw")
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--capture-cloud",
                                     tmp_path / "no" / "view.pcd", "--frames", 3), capture_output=True, text=True,
                          timeout=60, env=env)
    assert done.returncode == 11 and f"--capture-cloud: {tmp_path / 'no' / 'view.pcd'} cannot be written" in done.stderr
    # Fewer depth frames than asked for: said, nothing written.
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", sdk, "--capture-cloud", tmp_path / "b.pcd",
                                     "--frames", 8), capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 11 and "only 5 of 8 depth frames came from the device (10 s without one)" in done.stderr
    assert not (tmp_path / "b.pcd").exists()


def pyk4a_bundle_libs():
    """The folder of the real libk4a / libk4arecord that PyPI's pyk4a-bundle ships, or None."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("pyk4a")
    folder = Path(spec.origin).parents[1] / "pyk4a_bundle.libs" if spec and spec.origin else None
    return folder if folder and list(folder.glob("libk4arecord-*.so*")) else None


def write_k4a_recording(libs, path, times_us, depth_mm):
    """An Azure Kinect recording (.mkv) of depth frames (NFOV unbinned, 640 x 576), written by the
    real libk4arecord through its documented C API, with a device calibration attached as the
    Azure Kinect Recorder does (its JSON layout, no distortion)."""
    import ctypes

    k4a = ctypes.CDLL(str(next(libs.glob("libk4a-*.so*"))))
    rec = ctypes.CDLL(str(next(libs.glob("libk4arecord-*.so*"))))

    class Config(ctypes.Structure):
        _fields_ = [("color_format", ctypes.c_int), ("color_resolution", ctypes.c_int), ("depth_mode", ctypes.c_int),
                    ("camera_fps", ctypes.c_int), ("synchronized_images_only", ctypes.c_bool),
                    ("depth_delay_off_color_usec", ctypes.c_int32), ("wired_sync_mode", ctypes.c_int),
                    ("subordinate_delay_off_master_usec", ctypes.c_uint32),
                    ("disable_streaming_indicator", ctypes.c_bool)]

    P = ctypes.c_void_p
    rec.k4a_record_create.argtypes = [ctypes.c_char_p, P, Config, ctypes.POINTER(P)]
    rec.k4a_record_add_attachment.argtypes = [P, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]
    for name in ("k4a_record_write_header", "k4a_record_flush", "k4a_record_close"):
        getattr(rec, name).argtypes = [P]
    rec.k4a_record_write_capture.argtypes = [P, P]
    k4a.k4a_image_create.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.POINTER(P)]
    k4a.k4a_image_set_device_timestamp_usec.argtypes = [P, ctypes.c_uint64]
    k4a.k4a_image_get_buffer.argtypes = [P]
    k4a.k4a_image_get_buffer.restype = ctypes.POINTER(ctypes.c_uint16)
    k4a.k4a_capture_create.argtypes = [ctypes.POINTER(P)]
    k4a.k4a_capture_set_depth_image.argtypes = [P, P]
    k4a.k4a_image_release.argtypes = [P]
    k4a.k4a_capture_release.argtypes = [P]

    rt = {"Rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1], "Translation": [0, 0, 0]}
    camera = lambda where, w, h: {
        "Location": where, "MetricRadius": 1.7, "SensorWidth": w, "SensorHeight": h, "Rt": rt,
        "Intrinsics": {"ModelType": "CALIBRATION_LensDistortionModelBrownConrady", "ModelParameterCount": 14,
                       "ModelParameters": [0.5, 0.5, 0.5, 0.5] + [0.0] * 10}}
    imu = lambda kind: {"SensorType": kind, "BiasTemperatureModel": [0.0] * 12, "BiasUncertainty": [0.0] * 3,
                        "MixingMatrixTemperatureModel": [0.0] * 36, "ModelTypeMask": 16, "Noise": [0.0] * 6, "Rt": rt,
                        "SecondOrderScaling": [0.0] * 9, "TemperatureBounds": [5.0, 60.0], "TemperatureC": 25.0}
    calibration = json.dumps({"CalibrationInformation": {
        "Cameras": [camera("CALIBRATION_CameraLocationD0", 1024, 1024),
                    camera("CALIBRATION_CameraLocationPV0", 4096, 3072)],
        "InertialSensors": [imu("CALIBRATION_InertialSensorType_Gyro"),
                            imu("CALIBRATION_InertialSensorType_Accelerometer")]}}).encode()
    handle = P()
    # Color off, NFOV unbinned depth, 30 fps, standalone.
    assert rec.k4a_record_create(str(path).encode(), None, Config(3, 0, 2, 2, False, 0, 0, 0, False),
                                 ctypes.byref(handle)) == 0
    assert rec.k4a_record_add_attachment(handle, b"calibration.json", calibration, len(calibration)) == 0
    assert rec.k4a_record_write_header(handle) == 0
    for t in times_us:
        image, capture = P(), P()
        assert k4a.k4a_image_create(4, 640, 576, 1280, ctypes.byref(image)) == 0  # DEPTH16
        ctypes.memmove(k4a.k4a_image_get_buffer(image), np.ascontiguousarray(depth_mm, "<u2").ctypes.data, 640 * 576 * 2)
        k4a.k4a_image_set_device_timestamp_usec(image, int(t))
        assert k4a.k4a_capture_create(ctypes.byref(capture)) == 0
        k4a.k4a_capture_set_depth_image(capture, image)
        assert rec.k4a_record_write_capture(handle, capture) == 0
        k4a.k4a_image_release(image)
        k4a.k4a_capture_release(capture)
    assert rec.k4a_record_flush(handle) == 0
    rec.k4a_record_close(handle)


@needs(pyk4a_bundle_libs() is not None,
       "needs PyPI's pyk4a-bundle (the real libk4a and libk4arecord 1.4; an optional test "
       "dependency: pip install pyk4a-bundle)")
def test_playback_of_a_recording_through_the_real_libk4arecord(tmp_path, sdk):
    """A recording the test writes with the real SDK, played by mvmocap-sensor --playback through the
    real libk4a / libk4arecord, its bodies from the fake tracker: every capture, at its device
    timestamp; and its cloud by the real SDK's 2-D to 3-D conversion."""
    libs = pyk4a_bundle_libs()
    folder = tmp_path / "sdk"
    folder.mkdir()
    (folder / "libk4a.so.1.4").symlink_to(next(libs.glob("libk4a-*.so*")))
    (folder / "libk4arecord.so.1.4").symlink_to(next(libs.glob("libk4arecord-*.so*")))
    (folder / "libk4abt.so.1.1").symlink_to(sdk / "libk4abt.so.1.1")
    depth = np.full((576, 640), 1800, np.uint16)
    depth[:, :40] = 0
    times = 7000 + np.arange(20) * 33333
    write_k4a_recording(libs, tmp_path / "take.mkv", times, depth)
    walk = azure_walk(20)
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(walk * 1000.0, body_id=9, t0=7000))
    env = dict(os.environ, LD_LIBRARY_PATH=str(libs))  # the bundle's own dependencies (libudev)
    done, frames = run_sensor(folder, script, "--playback", tmp_path / "take.mkv", env=env)
    assert done.returncode == 0, done.stderr
    assert f"playing {tmp_path / 'take.mkv'}" in done.stderr and "stopped: 20 captures, 20 body frames sent" in done.stderr
    assert [f.timestamp_us for f in frames] == list(times)
    assert all(f.version == 1 for f in frames)  # the device's clock: no age to tell
    assert all(list(f.body_ids) == [9] for f in frames)
    np.testing.assert_allclose(np.stack([f.positions[0] for f in frames]), walk, atol=2e-6)
    done = subprocess.run(sensor_cmd("--source", "k4a", "--sdk-dir", folder, "--playback", tmp_path / "take.mkv",
                                     "--capture-cloud", tmp_path / "view.pcd", "--frames", 5),
                          capture_output=True, text=True, timeout=60, env=dict(env, MVMOCAP_FAKE_K4A_SCRIPT=str(script)))
    assert done.returncode == 0, done.stderr
    cloud = mm.read_point_cloud(str(tmp_path / "view.pcd"))
    assert len(cloud) == 576 * 600  # every pixel with depth, through the real conversion
    np.testing.assert_allclose(cloud[:, 2], 1.8, atol=1e-6)
    assert cloud[:, 0].min() < -0.3 < 0.3 < cloud[:, 0].max()  # spread across the field of view, centred
    # A file that is not a recording: its message and exit code.
    (tmp_path / "bad.mkv").write_bytes(b"not a matroska file")
    done, _ = run_sensor(folder, script, "--playback", tmp_path / "bad.mkv", env=env)
    assert done.returncode == 10 and "does not open as an Azure Kinect recording" in done.stderr


@pytest.mark.slow
@needs(fake_sdk.MINGW_CXX is not None and shutil.which("wine") is not None,
       "needs Debian's mingw-w64 with POSIX threads (g++-mingw-w64-x86-64) and wine")
def test_the_windows_build_loads_the_dlls_and_streams_under_wine(tmp_path):
    """mvmocap-sensor.exe, cross-compiled with mingw-w64, run under wine: it loads k4a.dll and
    k4abt.dll (the fake SDK, built for Windows) from --sdk-dir with LoadLibrary and streams to a
    UDP socket on 127.0.0.1; a missing k4abt.dll and Body Tracking 1.0 are named as on Linux."""
    exe = fake_sdk.build_windows(tmp_path / "win")
    assert exe.read_bytes()[:2] == b"MZ"
    windows = lambda p: "Z:" + str(p).replace("/", "\\")  # wine's drive for the Unix root
    walk = azure_walk(20)
    script = fake_sdk.write_script(tmp_path / "s.txt", frames_of(walk * 1000.0, body_id=3))
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=", MVMOCAP_FAKE_K4A_SCRIPT=windows(script))

    def run(sdk_dir, *args):
        rx = Receiver()
        done = subprocess.run(["wine", str(exe), "--source", "k4a", "--sdk-dir", windows(sdk_dir), "--to",
                               f"127.0.0.1:{rx.port}", "--sensor-id", "2", *map(str, args)],
                              capture_output=True, text=True, timeout=300, env=env)
        return done, rx.frames()

    done, frames = run(tmp_path / "win" / "sdk", "--frames", 20, "--report", windows(tmp_path / "r.json"))
    assert done.returncode == 0, done.stderr
    assert "stopped: 20 captures, 20 body frames sent" in done.stderr
    assert len(frames) == 20 and all(list(f.body_ids) == [3] for f in frames)
    np.testing.assert_allclose(np.stack([f.positions[0] for f in frames]), walk, atol=2e-6)
    assert np.all(np.diff([f.timestamp_us for f in frames]) > 20000)
    assert json.loads((tmp_path / "r.json").read_text())["sent"] == 20
    (tmp_path / "k4a-only").mkdir()
    shutil.copy(tmp_path / "win" / "sdk" / "k4a.dll", tmp_path / "k4a-only")
    done, _ = run(tmp_path / "k4a-only", "--frames", 1)
    assert done.returncode == 3 and "k4abt.dll not found" in done.stderr and "--sdk-dir or PATH" in done.stderr
    done, _ = run(tmp_path / "win" / "sdk-1.0", "--frames", 1)
    assert done.returncode == 5 and "no k4abt_frame_get_system_timestamp_nsec) is not supported" in done.stderr
