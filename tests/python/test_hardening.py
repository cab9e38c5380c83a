"""Hostile networks and crashes, end to end: the real mvmocap-server on 127.0.0.1, real clients,
real signals, a real full file system. Bounded: each test streams for a second or two.
"""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic

from conftest import tracked

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # the real binaries over real sockets

FPS = 60.0


def person(frames):
    return synthetic.walking(frames) + [0.0, 0.0, 2.5]


def cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mvmocap.cli", *args], capture_output=True, text=True,
                          timeout=60, **kw)


@pytest.fixture
def key_file(tmp_path):
    path = tmp_path / "keys.txt"
    done = cli("keys", "--sensors", "0", "1", "--out", str(path))
    assert done.returncode == 0, done.stderr
    assert (path.stat().st_mode & 0o777) == 0o600
    again = cli("keys", "--sensors", "0", "--out", str(path))  # never overwrites keys by accident
    assert again.returncode != 0 and "exists" in again.stderr
    return path


def test_with_keys_only_signed_fresh_frames_of_keyed_sensors_are_fused(key_file):
    keys = mm.read_key_file(str(key_file))
    assert sorted(keys) == [0, 1] and all(len(k) == 32 for k in keys.values())
    frames = 60
    walk = person(frames)
    with mm.Server(keys=key_file, method="average", max_wait=250, binary=True) as server:
        assert any("authentication on" in line for line in server.log)
        good = {s: mm.SensorClient(*server.address, sensor_id=s, key=keys[s]) for s in (0, 1)}
        hostile = mm.SensorClient(*server.address, sensor_id=0)  # no key
        forger = mm.SensorClient(*server.address, sensor_id=1, key=mm.generate_key())
        stolen = mm.SensorClient(*server.address, sensor_id=1, key=keys[0])  # sensor 0's key for sensor 1
        outsider = mm.SensorClient(*server.address, sensor_id=5, key=keys[0])  # an id without a key
        captured = []
        start = time.time_ns() // 1000
        for f in range(frames):
            t = start + round(f * 1e6 / FPS)
            for s, c in good.items():
                captured.append(c.send(walk[f][None] + 0.01 * s, tracked(1, 1, 25)[0], timestamp_us=t,
                                       age_us=max(0, time.time_ns() // 1000 - t)))  # t is on this clock
            far = walk[f][None] + 3.0  # what a hostile frame would put into the fused body
            hostile.sequence = forger.sequence = stolen.sequence = 10_000 + f
            hostile.send(far, tracked(1, 1, 25)[0], timestamp_us=t)
            forger.send(far, tracked(1, 1, 25)[0], timestamp_us=t)
            stolen.send(far, tracked(1, 1, 25)[0], timestamp_us=t)
            outsider.send(far, tracked(1, 1, 25)[0], timestamp_us=t)
            if f >= 2:
                hostile.send_raw(captured[-4])  # a replay of a signed datagram two frames old
            time.sleep(1 / FPS)
        fused = list(server.frames(timeout=1.0))
        server.stop()
        stats = server.stats
    for c in (*good.values(), hostile, forger, stolen, outsider):
        c.close()
    sensors = {s.sensor_id: s for s in stats.sensors}
    assert sorted(sensors) == [0, 1]
    assert sensors[0].received == frames and sensors[1].received == frames
    assert sensors[0].unauthenticated == frames
    assert sensors[1].forged == 2 * frames
    assert sensors[0].replayed + sensors[1].replayed == frames - 2
    assert stats.unknown_sensor == frames
    assert len(fused) >= frames - 2
    for frame in fused:  # nothing hostile reached the fused body
        assert np.nanmax(np.abs(frame.positions[0] - walk[0])) < 2.0


def test_without_keys_the_server_says_it_accepts_anyone():
    with mm.Server(binary=True) as server:
        assert any("accepted from anyone" in line for line in server.log), server.log


def test_bad_key_files_are_refused_with_the_line(tmp_path):
    bad = tmp_path / "keys.txt"
    bad.write_text("0 " + "ab" * 32 + "\n1 xyz\n")
    done = subprocess.run([mm.net.server_binary(), "--keys", str(bad), "--listen", "127.0.0.1:0"],
                          capture_output=True, text=True, timeout=20)
    assert done.returncode != 0
    assert "line 2" in done.stderr and "sensor 1" in done.stderr, done.stderr
    with pytest.raises(ValueError, match="16..64"):
        mm.SensorClient("127.0.0.1", 9, 0, key=b"short")


def test_kill_9_while_recording_keeps_every_whole_record(tmp_path):
    rec = tmp_path / "live.rec"
    walk = person(400)
    server = mm.Server(record=rec, binary=True)
    client = mm.SensorClient(*server.address, sensor_id=0)
    try:
        for f in range(400):
            client.send(walk[f][None], tracked(1, 1, 25)[0])
            if f == 200:
                size_before = rec.stat().st_size
            time.sleep(0.002)
        server.process.send_signal(signal.SIGKILL)
        server.process.wait(10)
    finally:
        client.close()
        server.close()
    back = mm.read_recording(rec)
    assert rec.stat().st_size >= size_before > 16  # it was writing as it went
    sensor_frames = [f for f in back.frames if f.sensor_id == 0]
    assert len(sensor_frames) >= 200
    # What was read is a prefix of what was sent, in order, and the rest is at most a cut tail.
    assert [f.sequence for f in sensor_frames] == list(range(len(sensor_frames)))
    assert not back.damage or back.valid_bytes > rec.stat().st_size - 8192
    # A new server appends to it: whatever the cut left is repaired first.
    with mm.Server(record=rec, binary=True) as again:
        with mm.SensorClient(*again.address, sensor_id=0) as c:
            c.sequence = 1000
            c.send(walk[0][None], tracked(1, 1, 25)[0])
            time.sleep(0.2)
    after = mm.read_recording(rec)
    assert not after.damage
    assert any(f.sequence == 1000 for f in after.frames)


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("a small tmpfs needs root (mount -t tmpfs)")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_stops_the_recording_not_the_fusion(small_disk):
    rec = small_disk / "full.rec"
    walk = person(600)
    # Grouped, with a 1 ms sync window: frames 3 ms apart are each a fused frame, none late.
    with mm.Server(record=rec, stats_interval=0.2, fuse_at="groups", sync_window=1, binary=True) as server:
        with mm.SensorClient(*server.address, sensor_id=0) as client:
            for f in range(600):  # 600 x ~360 B sent + fused > 256 KiB
                client.send(walk[f % 600][None], tracked(1, 1, 25)[0])
                time.sleep(0.003)
            fused_before = server.stats.fused_frames if server.stats else 0
            for f in range(60):  # the disk is full now; fusion must go on
                client.send(walk[f][None], tracked(1, 1, 25)[0])
                time.sleep(0.005)
            fused = list(server.frames(timeout=0.5))
        assert server.stop() == 0
        stats = server.stats
    assert any("recording stopped" in line and "No space left" in line for line in server.log), server.log[-5:]
    assert "No space left" in stats.recording_error
    assert stats.fused_frames >= fused_before + 50  # it kept fusing after the disk filled
    assert len(fused) >= 600
    back = mm.read_recording(rec)
    assert not back.damage  # cut back to the last whole record
    assert back.valid_bytes == rec.stat().st_size == stats.recorded_bytes
    assert len(back.frames) > 100


WRITER = r"""
import sys, numpy as np, mvmocap as mm
kind, path = sys.argv[1], sys.argv[2]
rng = np.random.default_rng()
print("ready", flush=True)
while True:
    if kind == "rig":
        poses = {s: mm.Transform(np.eye(3), rng.normal(size=3)) for s in range(40)}
        mm.Rig(poses, reference=0).save(path)
    else:
        mm.write_key_file(path, {s: mm.generate_key() for s in range(500)})
"""


@pytest.mark.parametrize("kind", ["rig", "keys"])
def test_files_written_by_the_tools_survive_a_kill_at_any_moment(tmp_path, kind):
    path = tmp_path / ("rig.json" if kind == "rig" else "keys.txt")
    rng = random.Random(7)
    for _ in range(12):
        child = subprocess.Popen([sys.executable, "-c", WRITER, kind, str(path)], stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(0.05 + rng.random() * 0.2)
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        child.stdout.close()
        if not path.exists():
            continue
        if kind == "rig":
            assert len(mm.Rig.load(str(path)).poses) == 40
        else:
            assert len(mm.read_key_file(str(path))) == 500
    assert path.exists()
    leftovers = [p for p in Path(tmp_path).iterdir() if p != path]
    assert len(leftovers) <= 12  # at most one temporary file per kill, never the file itself broken


def test_soak_briefly_every_valid_frame_fused_every_hostile_datagram_counted():
    """bench/soak.py for 8 s at a hostile rate well under the server's capacity (the full run and
    its figures are in docs/reliability.md)."""
    root = Path(__file__).resolve().parents[2]
    # A patient server (2 s): on a 2-core CI machine the hostile sender, the server and the Python
    # sender of the valid frames share the cores, and the sender may stall for hundreds of ms.
    done = subprocess.run([sys.executable, str(root / "bench" / "soak.py"), "--seconds", "8", "--hostile-rate",
                           "100000", "--max-wait", "2000", "--json"], capture_output=True, text=True, timeout=120)
    import json

    result = json.loads(done.stdout)
    result.pop("rss_samples")
    failed = [name for name, ok in result["checks"].items() if not ok]
    figures = {k: result[k] for k in ("exit_code", "valid_frames_per_sensor", "valid_received", "late", "fused_frames",
                                      "fused_bodies", "hostile_sent", "hostile_counted", "kernel_drops", "rss_kib")}
    assert done.returncode == 0 and not failed, f"{failed}: {json.dumps(figures)}"
    assert result["hostile_total"] > 400_000
    assert result["valid_frames_per_sensor"] >= 200


def test_python_writes_are_whole_or_not_at_all(tmp_path):
    from mvmocap._fileio import atomic_path, write_text_atomic

    target = tmp_path / "result.json"
    write_text_atomic(target, '{"old": 1}')
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text('{"new": ')  # half written, then the writer fails
            raise RuntimeError("disk full")
    assert target.read_text() == '{"old": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_a_sensor_at_10x_its_rate_or_with_jumping_clock_does_not_disturb_the_others():
    frames = 60
    walk = person(frames)
    states = tracked(1, 1, 25)[0]
    with mm.Server(method="average", max_wait=100, binary=True) as server:
        good = [mm.SensorClient(*server.address, sensor_id=s) for s in (0, 1)]
        fast = mm.SensorClient(*server.address, sensor_id=2)
        jumpy = mm.SensorClient(*server.address, sensor_id=3)
        start, start_us = time.monotonic(), time.time_ns() // 1000
        for f in range(frames):
            t = start_us + round(f * 1e6 / 30)
            for k in range(10):  # 300 Hz, a person 3 m to the side
                fast.send(walk[f][None] + [3.0, 0, 0], states, timestamp_us=t + k * 3333)
            hour = 3_600_000_000 * (1 if (f // 10) % 3 == 1 else -1 if (f // 10) % 3 == 2 else 0)
            jumpy.send(walk[f][None] - [3.0, 0, 0], states, timestamp_us=t + hour)
            for s, c in enumerate(good):
                c.send(walk[f][None] + [0.02 * s, 0, 0], states, timestamp_us=t)
            time.sleep(max(0.0, start + (f + 1) / 30 - time.monotonic()))
        fused = list(server.frames(timeout=1.0))
        server.stop()
        stats = {s.sensor_id: s for s in server.stats.sensors}
    for c in (*good, fast, jumpy):
        c.close()
    both, good_person = set(), 0
    for frame in fused:
        for b in range(len(frame.body_ids)):
            p = frame.positions[b, 0]
            if abs(p[0] - walk[0, 0, 0]) < 1.0:  # the good sensors' person
                good_person += 1
                both |= {f for f in range(frames) if np.allclose(p, walk[f, 0] + [0.01, 0, 0], atol=1e-4)}
    assert len(both) == frames, f"{len(both)} of {frames} frames fused from both good sensors"
    # The fast sensor does not set the output rate beyond 60 Hz (--rate does), and is named.
    assert good_person <= 2 * frames + 2
    assert any("sensor 2 sends" in line and "at most 60 Hz" in line for line in server.log), server.log
    assert stats[0].late == 0 and stats[1].late == 0
    assert stats[2].received == 10 * frames
