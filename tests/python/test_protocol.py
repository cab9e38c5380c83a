"""The wire protocol, recordings, rigs and skeleton file formats from Python."""

import json
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import io as formats
from mvmocap.io import ntu
from mvmocap.sim import poses as synthetic

from conftest import needs, tracked

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"


def test_round_trip(standing):
    two = np.stack([standing, standing + [1.0, 0.0, 0.0]])
    states = tracked(2, 25)
    states[1, 4] = 0
    data = mm.encode_frame(9, 41, 1_700_000_000_000_000, two, states, body_ids=[2**63 + 5, 7])
    assert isinstance(data, bytes) and len(data) == 28 + 2 * (8 + 25 * 13) + 4
    # The checksum is zlib's CRC-32 over everything before it: any sender can produce it.
    assert struct.unpack("<I", data[-4:])[0] == zlib.crc32(data[:-4])
    f = mm.decode_frame(data)
    assert (f.sensor_id, f.sequence, f.timestamp_us) == (9, 41, 1_700_000_000_000_000)
    assert f.body_ids.tolist() == [2**63 + 5, 7]
    np.testing.assert_array_equal(f.states, states)
    assert np.isnan(f.positions[1, 4]).all()
    mask = states > 0
    np.testing.assert_allclose(f.positions[mask], two[mask], atol=1e-6)
    assert f.confidence is None
    conf = mm.decode_frame(mm.encode_frame(1, 0, 0, two, states, confidence=np.full((2, 25), 0.5))).confidence
    np.testing.assert_allclose(conf[mask], 0.5)


def test_version_2_carries_the_age_at_send_and_version_1_still_decodes(standing):
    data = mm.encode_frame(9, 41, 1_700_000_000_000_000, standing[None], tracked(1, 25), age_us=250_000)
    assert data[4] == 2 and struct.unpack("<I", data[24:28])[0] == 250_000
    f = mm.decode_frame(data)
    assert (f.version, f.age_us, f.timestamp_us) == (2, 250_000, 1_700_000_000_000_000)
    old = mm.encode_frame(9, 41, 1_700_000_000_000_000, standing[None], tracked(1, 25), version=1)
    assert old[4] == 1 and len(old) == len(data) - 4 and old[24:-4] == data[28:-4]
    g = mm.decode_frame(old)
    assert (g.version, g.age_us) == (1, 0)
    np.testing.assert_array_equal(g.positions, f.positions)
    with pytest.raises(ValueError, match="age_us"):
        mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25), age_us=-1)
    with pytest.raises(ValueError, match="age_us"):
        mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25), age_us=2**32)
    with pytest.raises(ValueError, match="version 1 has no age"):
        mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25), age_us=5, version=1)
    with pytest.raises(ValueError, match="version"):
        mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25), version=3)


def test_encode_errors_name_the_argument(standing):
    with pytest.raises(ValueError, match="positions"):
        mm.encode_frame(0, 0, 0, standing, tracked(25))  # (N, 3) instead of (B, N, 3)
    with pytest.raises(ValueError, match="states"):
        mm.encode_frame(0, 0, 0, standing[None], np.full((1, 25), 3))
    bad = standing[None].copy()
    bad[0, 3, 1] = np.nan
    with pytest.raises(ValueError, match=r"positions\[0, 3\]"):
        mm.encode_frame(0, 0, 0, bad, tracked(1, 25))
    with pytest.raises(ValueError, match="sensor_id"):
        mm.encode_frame(70000, 0, 0, standing[None], tracked(1, 25))
    with pytest.raises(ValueError, match="body_ids"):
        mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25), body_ids=[1, 2])
    with pytest.raises(ValueError, match="8192"):
        mm.encode_frame(0, 0, 0, np.zeros((16, 64, 3)), tracked(16, 64), confidence=np.ones((16, 64)))


@pytest.mark.parametrize("mutate, reason", [
    (lambda d: d[:20], "truncated"),
    (lambda d: b"XXXX" + d[4:], "magic"),
    (lambda d: d[:4] + b"\x07" + d[5:], "version"),
    (lambda d: d[:-1], "length"),
    (lambda d: d[:60] + bytes([d[60] ^ 1]) + d[61:], "checksum"),
])
def test_decode_rejects_with_a_reason(standing, mutate, reason):
    data = mm.encode_frame(0, 0, 0, standing[None], tracked(1, 25))
    with pytest.raises(ValueError, match=reason):
        mm.decode_frame(mutate(data))


def test_a_recording_cut_at_random_offsets_reads_back_every_whole_record(tmp_path, standing):
    path = tmp_path / "session.rec"
    ends = []
    with mm.RecordingWriter(str(path)) as w:
        for i in range(40):
            bodies = 1 + i % 3  # records of different sizes
            data = mm.encode_frame(i % 4, i, 1000 * i, np.repeat(standing[None], bodies, 0), tracked(bodies, 25))
            w.append(data, 123 + i)
            ends.append((ends[-1] if ends else 16) + 20 + len(data))
    whole = mm.read_recording(path)
    assert len(whole.frames) == 40 and whole.damage is None and whole.file_bytes == ends[-1]
    assert whole.received_us[7] == 130 and whole.frames[7].sequence == 7
    raw = path.read_bytes()
    rng = np.random.default_rng(3)
    for cut in rng.integers(0, len(raw), size=60):
        part = tmp_path / "part.rec"
        part.write_bytes(raw[:cut])
        if cut < 16:
            rec = mm.read_recording(part) if raw[:cut] == raw[:16][:cut] else None
            assert rec is not None and rec.frames == [] and rec.damage
            continue
        rec = mm.read_recording(part)
        expected = sum(e <= cut for e in ends)
        assert len(rec.frames) == expected, cut
        assert (rec.damage is None) == (cut in [16, *ends]), cut
        assert [f.sequence for f in rec.frames] == list(range(expected))


def test_read_recording_errors(tmp_path):
    with pytest.raises(OSError, match="cannot open"):
        mm.read_recording(tmp_path / "missing.rec")
    other = tmp_path / "notes.txt"
    other.write_text("not a recording at all")
    with pytest.raises(OSError, match="not an mvmocap recording"):
        mm.read_recording(other)


def test_rig_round_trip_and_checks(tmp_path):
    t = mm.Transform(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), [2.0, 0.0, 2.0])
    rig = mm.Rig({0: mm.Transform(), 1: t}, reference=0)
    rig.save(str(tmp_path / "rig.json"))
    back = mm.Rig.load(str(tmp_path / "rig.json"))
    assert back.reference == 0 and back.world == "reference"
    np.testing.assert_allclose(back.poses[1].matrix, t.matrix)
    with pytest.raises(ValueError):
        mm.Rig({0: np.diag([1.0, 1.0, -1.0, 1.0])})  # a reflection is not a pose
    (tmp_path / "bad.json").write_text('{"format": "mvmocap-rig", "version": 1, "sensors": []}')
    with pytest.raises(OSError, match="non-empty"):
        mm.Rig.load(str(tmp_path / "bad.json"))


def test_csv_round_trip(tmp_path, model):
    walk = synthetic.walking(10)
    states = tracked(10, 1, 25)
    states[3, 0, 5] = 0
    tracks = [formats.SkeletonTrack(np.arange(10) * 33333, np.full((10, 1), 4), walk[:, None] + 0.01 * s,
                                    states, sensor_id=s) for s in (2, 5)]
    formats.write_skeleton_csv(tmp_path / "s.csv", tracks, model.joint_names)
    back = formats.read_skeleton_csv(tmp_path / "s.csv", model.joint_names)
    assert [t.sensor_id for t in back] == [2, 5]
    np.testing.assert_array_equal(back[1].states, states)
    np.testing.assert_allclose(back[1].positions[states > 0], (walk[:, None] + 0.01 * 5)[states > 0], atol=1e-6)
    text = (tmp_path / "s.csv").read_text().splitlines()
    (tmp_path / "bad.csv").write_text("\n".join([text[0], text[1].replace(",2,", ",7,", 1)]))
    with pytest.raises(ValueError, match="bad.csv:2"):
        formats.read_skeleton_csv(tmp_path / "bad.csv", model.joint_names)


@needs((SHARED / "kinect").is_dir(), "needs ../shared/data/kinect (NTU RGB+D samples)")
def test_ntu_skeleton_reader():
    two = formats.read_ntu_skeleton(SHARED / "kinect" / "S001C003P008R002A058.skeleton")
    assert two.positions.shape == (70, 2, 25, 3) and two.times_us[1] == 33333
    one = formats.read_ntu_skeleton(SHARED / "kinect" / "S002C001P003R001A003.skeleton")
    assert one.positions.shape == (100, 1, 25, 3)
    # The first joint of the first frame, as in the file.
    np.testing.assert_allclose(one.positions[0, 0, 0], [0.1264189, -0.08822607, 2.788731])
    assert one.body_ids[0, 0] == 72057594037932033
    assert set(np.unique(one.states)) <= {0, 1, 2}
    # Bones of a real person: the shin is 30-50 cm.
    shin = np.linalg.norm(one.positions[:, 0, 14] - one.positions[:, 0, 13], axis=-1)
    assert 0.3 < np.median(shin) < 0.5


def test_ntu_reader_names_the_bad_line(tmp_path):
    (tmp_path / "x.skeleton").write_text("1\n1\n123 0 0 0 0 0 0 0 0 2\n25\n0.1 0.2\n")
    with pytest.raises(ValueError, match=r"x.skeleton:5"):
        formats.read_ntu_skeleton(tmp_path / "x.skeleton")


def test_the_fast_ntu_reader_reads_what_the_line_by_line_one_does(tmp_path):
    """A file as NTU writes it is parsed all at once; with blank lines it is read line by line. Both
    give the same frames."""
    rng = np.random.default_rng(1)
    track = formats.SkeletonTrack(np.arange(6) * 33333, np.array([[5, 6]] * 3 + [[5, -1]] * 3),
                                  rng.uniform(-1, 1, (6, 2, 25, 3)) + [0, 0, 3], rng.integers(0, 3, (6, 2, 25)).astype(np.uint8))
    formats.write_ntu_skeleton(tmp_path / "a.skeleton", track)
    lines = (tmp_path / "a.skeleton").read_text().split("\n")
    assert ntu._ntu_frames_fast(lines) is not None
    (tmp_path / "b.skeleton").write_text("\n\n".join(lines))
    assert ntu._ntu_frames_fast((tmp_path / "b.skeleton").read_text().split("\n")) is None
    a, b = (formats.read_ntu_skeleton(tmp_path / f"{n}.skeleton") for n in "ab")
    np.testing.assert_array_equal(a.body_ids, b.body_ids)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_replay_reads_the_sensor_frames_of_a_recording(tmp_path, standing):
    from mvmocap.net.replay import load_tracks

    path = tmp_path / "two.rec"
    with mm.RecordingWriter(str(path)) as w:
        for f in range(5):
            for s in (3, 8):
                bodies = 1 + (f + s) % 2
                w.append(mm.encode_frame(s, f, 1000 * f, np.repeat(standing[None], bodies, 0), tracked(bodies, 25)), f)
            w.append(mm.encode_frame(mm.FUSED_SENSOR_ID, f, 1000 * f, standing[None], tracked(1, 25)), f)
    tracks = load_tracks([path])
    assert [t.sensor_id for t in tracks] == [3, 8]
    assert tracks[0].positions.shape == (5, 2, 25, 3) and tracks[0].times_us[-1] == 4000
    assert (tracks[0].body_ids[1] == [0, -1]).all()  # padded where a frame has one body
    with pytest.raises(ValueError, match="no such file"):
        load_tracks([tmp_path / "missing.rec"])


def test_signed_datagrams_follow_the_spec_with_pythons_own_hmac(standing):
    """The tag of docs/protocol.md, checked with the standard library: HMAC-SHA256 of every byte
    before it, flag bit 1 set, the CRC-32 over the tag too."""
    import hashlib
    import hmac

    key = mm.generate_key()
    assert len(key) == 32 and key != mm.generate_key()
    data = mm.encode_frame(4, 9, 123456, standing[None], np.full((1, 25), 2, np.uint8), key=key)
    plain = mm.encode_frame(4, 9, 123456, standing[None], np.full((1, 25), 2, np.uint8))
    assert len(data) == len(plain) + 32 and data[5] == 0x02
    assert data[-36:-4] == hmac.new(key, data[:-36], hashlib.sha256).digest()
    assert struct.unpack("<I", data[-4:])[0] == zlib.crc32(data[:-4])
    assert data[6:-36] == plain[6:-4]  # the same header and bodies
    frame = mm.decode_frame(data, key=key)
    assert frame.tagged and frame.sensor_id == 4
    assert not mm.decode_frame(plain).tagged
    with pytest.raises(ValueError, match="not signed"):
        mm.decode_frame(plain, key=key)
    with pytest.raises(ValueError, match="not made with this key"):
        mm.decode_frame(data, key=mm.generate_key())
    with pytest.raises(ValueError, match="16..64"):
        mm.encode_frame(4, 9, 0, standing[None], np.full((1, 25), 2, np.uint8), key=b"x" * 8)
    with pytest.raises(ValueError, match="expected bytes"):
        mm.encode_frame(4, 9, 0, standing[None], np.full((1, 25), 2, np.uint8), key="00" * 32)
    with pytest.raises(ValueError, match="2\\*\\*60"):
        mm.encode_frame(4, 9, 2 ** 61, standing[None], np.full((1, 25), 2, np.uint8))


def test_a_rig_keeps_each_sensor_s_fit_residual(tmp_path):
    """The rms of the fit that put a sensor in the rig is written, read back and kept by
    mvmocap.calibration.rig_file.update_rig (composed with the reference's pose)."""
    from mvmocap.calibration import rig_file as calibrate

    rng = np.random.default_rng(0)
    a = rng.normal(size=(30, 3))
    fit = mm.rigid_transform(a, a + [1.0, 0.0, 0.0] + rng.normal(scale=0.01, size=(30, 3)))
    assert fit.rms > 0.005
    mm.Rig({0: mm.Transform(), 1: fit}).save(str(tmp_path / "a.json"))
    assert mm.Rig.load(str(tmp_path / "a.json")).poses[1].rms == pytest.approx(fit.rms)
    assert json.loads((tmp_path / "a.json").read_text())["sensors"][1]["rms"] == pytest.approx(fit.rms)
    calibrate.update_rig(tmp_path / "b.json", 0, 2, fit)
    assert mm.Rig.load(str(tmp_path / "b.json")).poses[2].rms == pytest.approx(fit.rms)


def test_rig_sources_survive_save_load_and_recalibration(tmp_path):
    from mvmocap.calibration.rig_file import update_rig

    path = tmp_path / "rig.json"
    mm.Rig({0: np.eye(4), 1: np.eye(4)}, reference=0, sources={1: "10.0.0.5:9000"}).save(str(path))
    assert mm.Rig.load(str(path)).sources == {1: "10.0.0.5:9000"}
    update_rig(path, 0, 2, mm.Transform(np.eye(3), [1.0, 0.0, 0.0]))  # a third sensor calibrated in
    back = mm.Rig.load(str(path))
    assert sorted(back.poses) == [0, 1, 2] and back.sources == {1: "10.0.0.5:9000"}
    with pytest.raises(ValueError, match="sensor 3 has no pose"):
        mm.Rig({0: np.eye(4)}, sources={3: "10.0.0.9"})
    bad = tmp_path / "bad.json"
    mm.Rig({0: np.eye(4)}, sources={0: "sensor-pc-0"}).save(str(bad))  # a name, not an address
    done = subprocess.run([mm.net.server_binary(), "--rig", str(bad), "--listen", "127.0.0.1:0"],
                          capture_output=True, text=True, timeout=20)
    assert done.returncode != 0 and "is not an IP address" in done.stderr, done.stderr
