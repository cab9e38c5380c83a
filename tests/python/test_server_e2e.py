"""End to end: the real mvmocap-server binary, real UDP sockets on 127.0.0.1, real clients.

Streams run at 60 Hz for about a second each; every test is bounded in frames and time.
"""

import json
import signal
import socket
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic

from conftest import serve_and_replay, tracked

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # the real binaries over real sockets

FPS = 60.0
# A generous wait for late sensors: a test client stalled by a busy machine must not split a frame.
PATIENT = {"max_wait": 250, "latency": 250}  # ms: a loaded machine delays a sender
CLOCK_OFFSETS_US = (0, 3_500_000, -7_250_000)  # sensor PCs' clocks, seconds apart


def sensor_poses(k=3):
    """Sensors on a circle around the person, looking at it: T_world_sensor."""
    poses = {}
    for s in range(k):
        yaw = 2 * np.pi * s / k
        c, si = np.cos(yaw), np.sin(yaw)
        rotation = np.array([[c, 0, si], [0, 1, 0], [-si, 0, c]])
        poses[s] = mm.Transform(rotation, rotation @ [0.0, 0.0, -2.5] + [0.0, 0.0, 2.5])
    return poses


def views(frames, poses, seed=0, people=1):
    """Noisy per-sensor camera-space views of a walking person (or two, 2 m apart):
    world (F, P, 25, 3), camera {sensor: (F, P, 25, 3)}, states {sensor: (F, P, 25)}."""
    rng = np.random.default_rng(seed)
    walk = synthetic.walking(frames) + [0.0, 0.0, 2.5]
    world = np.stack([walk + [2.0 * p, 0.0, 0.0] for p in range(people)], axis=1)
    camera, states = {}, {}
    for s, pose in poses.items():
        noisy = world + rng.normal(0, 0.015, world.shape)
        camera[s] = pose.inverse().apply(noisy.reshape(-1, 3)).reshape(noisy.shape)
        st = tracked(frames, people, 25)
        st[rng.random(st.shape) < 0.1] = 1
        st[rng.random(st.shape) < 0.02] = 0
        states[s] = st
    return world, camera, states


def stream(server, camera, states, frames=None, skip=lambda f, s: False, extra=None):
    """Sends frame f of every sensor at FPS, each with its own clock offset. Returns the datagrams
    sent per frame: {f: {sensor: bytes}}."""
    clients = {s: mm.SensorClient(*server.address, sensor_id=s) for s in camera}
    n = len(next(iter(camera.values())))
    sent = {}
    start, start_us = time.monotonic(), time.time_ns() // 1000
    for f in range(n if frames is None else frames):
        now = start_us + round(f * 1e6 / FPS)  # a sensor's capture clock ticks regularly
        sent[f] = {}
        for s, c in clients.items():
            if skip(f, s):
                continue
            c.sequence = f + 1  # 0 was the warm-up frame
            sent[f][s] = c.send(camera[s][f], states[s][f], timestamp_us=now + CLOCK_OFFSETS_US[s % 3],
                                body_ids=np.arange(camera[s].shape[1]) + 10 * s)
            if extra:
                extra(f, s, c)
        time.sleep(max(0.0, start + (f + 1) / FPS - time.monotonic()))
    for c in clients.values():
        c.close()
    return sent


def warm_up(server, camera, states):
    """One frame from every sensor, so that all are live before the measured stream."""
    clients = {s: mm.SensorClient(*server.address, sensor_id=s) for s in camera}
    now = time.time_ns() // 1000
    for s, c in clients.items():
        c.send(camera[s][0], states[s][0], timestamp_us=now + CLOCK_OFFSETS_US[s % 3])
        c.close()
    # Its fused frame comes once --max-wait (250 ms) has passed since the first frame (no group is
    # complete early while sensors are still joining): wait for it, then for any straggler.
    assert len(list(server.frames(timeout=3.0, count=1))) == 1
    list(server.frames(timeout=0.4))


def in_process(sent, poses, model, profile, method, **options):
    """The same decoded datagrams, moved by the same rig and fused by the in-process Fuser."""
    k = len(poses)
    positions = np.zeros((len(sent), k, 25, 3))
    states = np.zeros((len(sent), k, 25), dtype=np.uint8)
    for i, f in enumerate(sorted(sent)):
        for s, data in sent[f].items():
            frame = mm.decode_frame(data)
            st = frame.states[0]
            p = np.where(st[:, None] > 0, frame.positions[0], 0.0)
            positions[i, s] = np.where(st[:, None] > 0, poses[s].apply(p), 0.0)
            states[i, s] = st
    return mm.Fuser(model, profile, method, **options).fuse_batch(positions, states, outputs=["states", "confidence"])


@pytest.fixture
def rig_file(tmp_path):
    path = tmp_path / "rig.json"
    mm.Rig(sensor_poses(), reference=0).save(str(path))
    return str(path)


@pytest.fixture
def profile_file(tmp_path, profile):
    path = tmp_path / "profile.json"
    profile.save(str(path))
    return str(path)


@pytest.mark.parametrize("binary", [True, False], ids=["mvmocap-server", "in process"])
def test_fused_output_equals_the_in_process_fuser(rig_file, profile_file, model, profile, tmp_path, binary):
    poses = sensor_poses()
    _, camera, states = views(60, poses)
    with mm.Server(rig=rig_file, profile=profile_file, method="physical", record=tmp_path / "s.rec",
                   **PATIENT, binary=binary) as srv:
        warm_up(srv, camera, states)
        sent = stream(srv, camera, states)
        fused = list(srv.frames(timeout=0.5))
    assert srv.stop() == 0
    assert any("sensor 2 joined" in line for line in srv.log)
    expected = in_process(sent, poses, model, profile, "physical")
    assert len(fused) == 60
    for i, frame in enumerate(fused):
        assert frame.sensor_id == mm.FUSED_SENSOR_ID and frame.positions.shape == (1, 25, 3)
        ok = expected.states[i] > 0
        np.testing.assert_array_equal(frame.states[0], expected.states[i])
        np.testing.assert_allclose(frame.positions[0][ok], expected.positions[i][ok], atol=1e-6)
        np.testing.assert_allclose(frame.confidence[0], expected.confidence[i], atol=1e-6)
    for s in srv.stats.sensors:
        # late: at most the warm-up frame, which came after sensor 0's had been fused alone
        assert s.received == 61 and s.malformed == 0 and s.late <= 1
    # Clock offsets of seconds were estimated (server clock - sensor clock, incl. the delay).
    offsets = {s.sensor_id: s.clock_offset_us for s in srv.stats.sensors}
    assert abs((offsets[1] - offsets[0]) + 3_500_000) < 5_000
    assert abs((offsets[2] - offsets[0]) - 7_250_000) < 5_000
    # The recording holds every raw frame and every fused one, and they read back.
    rec = mm.read_recording(tmp_path / "s.rec")
    assert rec.damage is None
    ids = rec.sensor_ids
    assert (ids == mm.FUSED_SENSOR_ID).sum() >= 60 and all((ids == s).sum() == 61 for s in range(3))


def test_rigid_output_keeps_the_profile_s_bones(rig_file, profile_file, model, profile):
    """mvmocap-server --rigid: the fused frames are the in-process rigid fusion's, every bone at the
    profile's length."""
    poses = sensor_poses()
    _, camera, states = views(30, poses, seed=3)
    with mm.Server(rig=rig_file, profile=profile_file, method="state", rigid=True, **PATIENT, binary=True) as srv:
        warm_up(srv, camera, states)
        sent = stream(srv, camera, states)
        fused = list(srv.frames(timeout=0.5))
    expected = in_process(sent, poses, model, profile, "state", rigid=True)
    assert len(fused) == 30
    for i, frame in enumerate(fused):
        ok = expected.states[i] > 0
        np.testing.assert_allclose(frame.positions[0][ok], expected.positions[i][ok], atol=1e-6)
        for parent, child in model.bones:
            if ok[parent] and ok[child]:
                length = np.linalg.norm(frame.positions[0][child] - frame.positions[0][parent])
                assert abs(length - profile.bone_lengths[child]) < 1e-5


def test_without_a_profile_the_server_learns_one_and_saves_it(rig_file, model, profile, tmp_path):
    """mvmocap-server --method physical --rigid --save-profile FILE, no --profile: it fuses as state
    while it learns the bones from the fused frames, then with physical and rigid, and writes them."""
    poses = sensor_poses()
    _, camera, states = views(150, poses, seed=4)
    saved = tmp_path / "learned.json"
    with mm.Server(rig=rig_file, method="physical", rigid=True, save_profile=saved, stats_format="json",
                   **PATIENT, binary=True) as srv:
        assert any("learning the profile" in line for line in srv.log)
        warm_up(srv, camera, states)
        stream(srv, camera, states)
        fused = list(srv.frames(timeout=0.5))
    assert any("profile learned from" in line for line in srv.log), srv.log
    assert srv.stats.profile == "learned" and srv.stats.profile_bones_steady >= 22
    learned = mm.BodyProfile.load(str(saved))
    for parent, child in model.bones:
        if np.isfinite(learned.bone_lengths[child]):
            assert abs(learned.bone_lengths[child] - profile.bone_lengths[child]) < 0.01, model.joint_names[child]
    # The last frames are rigid: the learned bones exactly.
    last = fused[-1]
    for parent, child in model.bones:
        if last.states[0][parent] and last.states[0][child] and np.isfinite(learned.bone_lengths[child]):
            length = np.linalg.norm(last.positions[0][child] - last.positions[0][parent])
            assert abs(length - learned.bone_lengths[child]) < 1e-4


def test_two_people_three_sensors_two_bodies_with_stable_ids(rig_file):
    poses = sensor_poses()
    world, camera, states = views(50, poses, seed=1, people=2)
    with mm.Server(rig=rig_file, method="state", **PATIENT, binary=True) as srv:
        warm_up(srv, camera, states)
        stream(srv, camera, states)
        fused = list(srv.frames(timeout=0.5))
    assert len(fused) == 50
    ids_by_person = [set(), set()]
    for frame in fused:
        assert frame.positions.shape[0] == 2
        for b in range(2):
            person = int(np.nanmean(frame.positions[b, :, 0]) > 1.0)  # the second one is 2 m to +X
            ids_by_person[person].add(int(frame.body_ids[b]))
    assert len(ids_by_person[0]) == 1 and len(ids_by_person[1]) == 1
    assert ids_by_person[0] != ids_by_person[1]


def test_a_sensor_that_drops_out_and_returns(rig_file):
    poses = sensor_poses()
    _, camera, states = views(150, poses, seed=2)
    gone = range(30, 110)  # sensor 2 silent for 80 frames = 1.33 s > the 1 s timeout
    with mm.Server(rig=rig_file, method="state", stats_interval=0.2, binary=True) as srv:
        warm_up(srv, camera, states)
        stream(srv, camera, states, skip=lambda f, s: s == 2 and f in gone)
        fused = list(srv.frames(timeout=0.5))
    sensor2 = next(s for s in srv.stats.sensors if s.sensor_id == 2)
    assert sensor2.dropouts == 1 and sensor2.live
    assert sensor2.received == 1 + 150 - len(gone)
    # Fusion went on without it: a fused frame for every instant (the first ones of the gap wait
    # for it up to --max-wait, until the timeout drops it).
    assert len(fused) == 150
    assert any("went silent" in line for line in srv.log) and any("is back" in line for line in srv.log)


def test_duplicates_reordering_and_late_frames(rig_file):
    poses = sensor_poses()
    _, camera, states = views(60, poses, seed=3)
    with mm.Server(rig=rig_file, method="state", **PATIENT, binary=True) as srv:
        warm_up(srv, camera, states)
        clients = {s: mm.SensorClient(*srv.address, sensor_id=s) for s in range(3)}
        start, start_us = time.monotonic(), time.time_ns() // 1000
        datagram = {s: [mm.encode_frame(s, f + 1, start_us + round(f * 1e6 / FPS) + CLOCK_OFFSETS_US[s],
                                        camera[s][f], states[s][f]) for f in range(60)] for s in range(3)}
        swapped = {7, 22, 37, 52}  # sensor 2 sends these one frame late, after the next one
        for f in range(60):
            clients[0].send_raw(datagram[0][f])
            clients[1].send_raw(datagram[1][f])
            if f % 10 == 5:
                clients[1].send_raw(datagram[1][f])  # a duplicate
            if f in swapped:
                pass
            elif f - 1 in swapped:
                clients[2].send_raw(datagram[2][f])
                clients[2].send_raw(datagram[2][f - 1])
            else:
                clients[2].send_raw(datagram[2][f])
            time.sleep(max(0.0, start + (f + 1) / FPS - time.monotonic()))
        fused = list(srv.frames(timeout=0.5))
    by_id = {s.sensor_id: s for s in srv.stats.sensors}
    assert by_id[1].duplicate == 6 and by_id[1].out_of_order == 0
    assert by_id[2].out_of_order == 4 and by_id[2].duplicate == 0
    # Its frame f+1 completed group f+1, so group f went out without it: f came too late.
    assert 4 <= by_id[2].late <= 5
    assert by_id[0].late == 0 and by_id[0].received == 61
    assert len(fused) == 60


def test_malformed_datagrams_are_rejected_counted_and_change_nothing(rig_file, profile_file, model, profile):
    poses = sensor_poses()
    _, camera, states = views(60, poses, seed=4)
    rng = np.random.default_rng(5)
    good = mm.encode_frame(1, 999, 0, camera[1][0], states[1][0])
    nan_frame = bytearray(good)
    first_x = 28 + 8  # the version-2 header, then the body's tracking id: its first joint's x
    nan_frame[first_x:first_x + 4] = struct.pack("<f", float("nan"))
    nan_frame[-4:] = struct.pack("<I", zlib.crc32(bytes(nan_frame[:-4])))
    huge = bytearray(good)
    huge[20] = 255  # 255 bodies
    huge[-4:] = struct.pack("<I", zlib.crc32(bytes(huge[:-4])))
    bad = [good[:30], bytes(rng.integers(0, 256, 200, dtype=np.uint8)), bytes(nan_frame), bytes(huge), b"", b"MVMC"]

    def junk(f, s, client):
        if s == 1:
            client.send_raw(bad[f % len(bad)])

    with mm.Server(rig=rig_file, profile=profile_file, method="physical", **PATIENT, binary=True) as srv:
        warm_up(srv, camera, states)
        sent = stream(srv, camera, states, extra=junk)
        fused = list(srv.frames(timeout=0.5))
    stats = srv.stats
    total_bad = stats.malformed_unattributed + sum(s.malformed for s in stats.sensors)
    assert total_bad == 60
    # NaN and huge counts keep a readable header naming sensor 1: counted against it.
    assert next(s for s in stats.sensors if s.sensor_id == 1).malformed >= 20
    expected = in_process(sent, poses, model, profile, "physical")
    assert len(fused) == 60
    for i, frame in enumerate(fused):
        ok = expected.states[i] > 0
        np.testing.assert_allclose(frame.positions[0][ok], expected.positions[i][ok], atol=1e-6)


def test_cli_serve_and_replay_a_csv(tmp_path, model):
    from mvmocap import io as formats

    walk = synthetic.walking(40) + [0.0, 0.0, 2.5]
    tracks = [formats.SkeletonTrack(np.arange(40) * 33333, np.zeros((40, 1), dtype=np.int64), walk[:, None] + 0.01 * s,
                                    tracked(40, 1, 25), sensor_id=s) for s in range(3)]
    formats.write_skeleton_csv(tmp_path / "three.csv", tracks, model.joint_names)
    out = serve_and_replay(["--record", str(tmp_path / "out.rec")], [str(tmp_path / "three.csv"), "--speed", "2"])
    assert "sent 120 datagrams" in out
    rec = mm.read_recording(tmp_path / "out.rec")
    t, ids, positions, states = rec.stack()
    assert len(t) >= 39 and np.all(np.diff(t) > 0)
    # The three sensors' mean (each offset by 0, 1 or 2 cm) once all three are live.
    np.testing.assert_allclose(positions[-1, 0, 0], walk[-1, 0] + 0.01, atol=1e-5)


def test_server_flags_and_files_are_checked(tmp_path, profile_file):
    exe = mm.net.server_binary()
    for args, message in [
        (["--profile", profile_file, "--save-profile", str(tmp_path / "x.json")], "only a profile learned online"),
        (["--method", "median"], "unknown fusion method"),
        (["--rig", str(tmp_path / "none.json")], "cannot open rig"),
        (["--listen", "nowhere"], "expected HOST:PORT"),
        (["--output", "tcp://127.0.0.1:1"], "only udp://"),
        (["--raw-output", "127.0.0.1"], "raw-output"),
        (["--stats-interval", "soon"], "not a number"),
        (["--frobnicate", "1"], "unknown option"),
    ]:
        done = subprocess.run([exe, *args], capture_output=True, text=True, timeout=10)
        assert done.returncode != 0 and message in done.stderr, (args, done.stderr)
    (tmp_path / "c.json").write_text('{"method": "average", "listen": "127.0.0.1:0", "stats_interval": 0.1, '
                                     '"raw_output": ["udp://127.0.0.1:9", "udp://127.0.0.1:10"]}')
    proc = subprocess.Popen([exe, "--config", str(tmp_path / "c.json"), "--stats-format", "json"],
                            stderr=subprocess.PIPE, text=True)
    assert "method average" in proc.stderr.readline()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "final {" in err


def test_in_process_statistics_are_live_objects(rig_file):
    poses = sensor_poses()
    _, camera, states = views(20, poses)
    with mm.Server(rig=rig_file, method="state", **PATIENT) as srv:
        assert srv.process is None and srv.running  # no child process: the server runs on a thread here
        assert srv.stats.fused_frames == 0 and srv.stats.sensors == []
        warm_up(srv, camera, states)
        stream(srv, camera, states)
        fused = list(srv.frames(timeout=0.5))
        live = srv.stats  # read while it runs
    assert not srv.running
    assert len(fused) == 20 and live.sensor(1).received == 21
    assert live.fused_frames >= len(fused) + 1  # and the warm-up's
    assert srv.stats.fused_frames == live.fused_frames  # the last, kept once it stopped
    with pytest.raises(KeyError, match="sensor 7"):
        live.sensor(7)


def test_server_arguments_are_the_option_table(rig_file):
    names = {o.name.replace("-", "_") for o in mm.server_options()}
    assert {"sync_window", "max_wait", "output", "raw_output", "spin", "rig", "method"} <= names
    with pytest.raises(TypeError, match="unknown option 'sync_windw'"):
        mm.Server(sync_windw=10, start=False)
    with pytest.raises(ValueError, match="--max-wait: 'soon' is not a number"):
        mm.Server(max_wait="soon")
    with pytest.raises(TypeError, match="spin is a switch"):
        mm.Server(spin="yes", start=False)
    srv = mm.Server(rig=rig_file, sync_window=5, spin=True, binary=True, start=False)
    assert srv.args[srv.args.index("--sync-window") + 1] == "5" and "--spin" in srv.args


@pytest.mark.parametrize("binary", [True, False], ids=["mvmocap-server", "in process"])
def test_a_config_file_s_outputs_are_kept_beside_this_object_s(tmp_path, binary):
    extra = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    extra.bind(("127.0.0.1", 0))
    extra.settimeout(5.0)
    config = tmp_path / "server.json"
    config.write_text(json.dumps({"method": "average", "max_wait": 50,
                                  "output": [f"udp://127.0.0.1:{extra.getsockname()[1]}"]}))
    with extra, mm.Server(config=config, binary=binary) as srv:
        with mm.SensorClient(*srv.address, sensor_id=0) as client:
            client.send(np.zeros((1, 25, 3)) + [0.0, 1.0, 2.0], np.full((1, 25), 2))
        ours = list(srv.frames(timeout=3.0, count=1))
        theirs = mm.decode_frame(extra.recv(65536))
    assert len(ours) == 1 and theirs.sequence == ours[0].sequence == 0


@pytest.mark.parametrize("binary", [True, False], ids=["mvmocap-server", "in process"])
def test_free_running_sensors_fuse_once_per_instant_at_their_own_capture_times(binary):
    """Three sensors at 30 fps on their own clocks, captures 11 ms apart, each frame sent with its age
    (capture to send): at the default options one fused frame per output instant, each the body at
    the fused frame's own timestamp (a body moving at 1 m/s: every view interpolated to the instant)."""
    pose = synthetic.place(synthetic.pose(), position=(0.0, 0.95, 2.5))
    phases, frames, speed = (0, 11_000, 22_000), 60, 1.0
    events = sorted((phase + round(f * 1e6 / 30), s) for s, phase in enumerate(phases) for f in range(frames))
    states = tracked(1, 1, 25)[0]
    with mm.Server(method="average", binary=binary) as srv:
        clients = [mm.SensorClient(*srv.address, sensor_id=s) for s in range(3)]
        start, start_us = time.monotonic(), time.time_ns() // 1000
        for rel, s in events:
            time.sleep(max(0.0, start + rel / 1e6 - time.monotonic()))
            age = time.time_ns() // 1000 - (start_us + rel)  # a late send says so
            clients[s].send((pose + [speed * rel * 1e-6, 0, 0])[None], states,
                            timestamp_us=start_us + rel + CLOCK_OFFSETS_US[s], age_us=max(0, age))
        fused = list(srv.frames(timeout=0.6))
        for c in clients:
            c.close()
    assert srv.stop() == 0
    assert 57 <= len(fused) <= 61, len(fused)  # one per instant, not one per sensor frame (180)
    stamps = np.array([f.timestamp_us for f in fused])
    assert np.all(np.abs(np.diff(stamps) - 33_333) < 100)  # a regular grid
    x = np.array([f.positions[0, :, 0] - pose[:, 0] for f in fused])
    np.testing.assert_allclose(x - x[:, :1], 0.0, atol=1e-6)  # the whole body moved as one
    # x against the fused frame's own timestamp: one constant clock shift, every frame within 2 ms of motion
    misfit = x[:, 0] - speed * (stamps - stamps[0]) * 1e-6
    assert np.abs(misfit - np.median(misfit)).max() < speed * 0.002
    assert all(s.late == 0 for s in srv.stats.sensors)
