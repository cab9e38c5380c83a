"""`mvmocap export`: a recording's fused motion as CSV, TRC and C3D, read back and compared."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.io import export
from mvmocap.sim import mocap, poses as synthetic

from conftest import needs


@pytest.fixture
def recording(tmp_path):
    """Fused frames of two people (track 7 in every frame, track 9 in the first half), 30 Hz."""
    walk = synthetic.walking(40) + [0.0, 0.0, 2.5]
    st = np.full((1, 25), 2, np.uint8)
    st[0, 21] = 0  # HandTipLeft lost
    path = tmp_path / "fused.rec"
    with mm.RecordingWriter(str(path)) as w:
        for f in range(40):
            t = 1_700_000_000_000_000 + f * 33_333
            bodies = [walk[f]] + ([walk[f] + [2.0, 0, 0]] if f < 20 else [])
            conf = np.where(st > 0, 0.5 + 0.01 * np.arange(25), 0.0)
            data = mm.encode_frame(mm.FUSED_SENSOR_ID, f, t, np.array(bodies), np.repeat(st, len(bodies), 0),
                                   body_ids=[7, 9][:len(bodies)], confidence=np.repeat(conf, len(bodies), 0))
            w.append(data, t)
    return path, walk, st[0]


def test_fused_track_takes_the_longest_person(recording):
    path, walk, st = recording
    track = export.fused_track(path)
    assert track.body_id == 7 and track.frames == 40 and track.rate_hz == pytest.approx(30.0, rel=1e-3)
    np.testing.assert_allclose(track.positions[:, st > 0], walk[:, st > 0], atol=1e-6)
    assert np.isnan(track.positions[:, 21]).all()
    assert export.fused_track(path, body_id=9).frames == 20
    with pytest.raises(ValueError, match="not in the recording"):
        export.fused_track(path, body_id=3)


@pytest.mark.parametrize("fmt", ["csv", "trc", "c3d"])
def test_export_reads_back(recording, tmp_path, fmt):
    path, walk, st = recording
    out = tmp_path / f"walk.{fmt}"
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "export", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "body 7, 40 frames" in done.stdout
    names = mm.kinect_v2().joint_names
    if fmt == "csv":
        times, positions, states, confidence = export.read_csv(out, names)
        np.testing.assert_array_equal(states, np.tile(st, (40, 1)))
        np.testing.assert_allclose(confidence[:, st > 0], np.tile(0.5 + 0.01 * np.arange(25)[st > 0], (40, 1)), atol=1e-4)
        assert (confidence[:, 21] == 0).all()
    elif fmt == "trc":
        labels, times, positions = export.read_trc(out)
        assert labels == list(names)
    else:  # with the c3d package, through our own C3D reader (Z up in the file, Y up back)
        markers = mocap.read_c3d(out)
        assert markers.labels == list(names) and markers.rate == pytest.approx(30.0, rel=1e-3)
        positions, times = markers.points, np.arange(40) / markers.rate
    assert positions.shape == (40, 25, 3)
    np.testing.assert_allclose(times, np.arange(40) * 0.033333, atol=1e-4)
    atol = 1e-6 if fmt == "csv" else 1e-3 if fmt == "trc" else 2e-3  # C3D stores float32 millimetres
    np.testing.assert_allclose(positions[:, st > 0], walk[:, st > 0], atol=atol)
    assert np.isnan(positions[:, 21]).all()  # the lost joint stays missing


def test_a_failed_export_leaves_nothing_behind(recording, tmp_path):
    path, _, _ = recording
    out = tmp_path / "x.trc"
    out.write_text("keep me")
    with pytest.raises(ValueError, match="'fbx'"):
        export.export(path, "fbx", out)
    bad = tmp_path / "empty.rec"
    with mm.RecordingWriter(str(bad)):
        pass
    with pytest.raises(ValueError, match="no fused frames"):
        export.export(bad, "trc", out)
    assert out.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.rec", "fused.rec", "x.trc"]


def test_bvh_plays_back_the_fused_skeleton_with_the_profiles_bones(recording, tmp_path):
    """Forward kinematics of the exported BVH (our reader) = the fused joints' directions laid out
    with the profile's bone lengths from the fused root."""
    path, walk, st = recording
    model = mm.kinect_v2()
    profile = mm.BodyProfile.measure(walk, np.full((40, 25), 2, np.uint8), model)
    profile.set_bone_length("KneeLeft", 0.47)  # a profile that disagrees with the data on one bone
    profile.save(str(tmp_path / "me.json"))
    out = tmp_path / "walk.bvh"
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "export", str(path), "--out", str(out), "--profile",
                           str(tmp_path / "me.json")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    got = export.bvh_joint_positions(out)
    assert got.shape == (40, 25, 3)
    parents, lengths = np.array(model.parents), profile.bone_lengths
    expected = np.zeros_like(walk)
    order = [0]
    while len(order) < 25:
        order += [c for c in range(25) if parents[c] in order and c not in order]
    for c in order:
        if parents[c] < 0:
            expected[:, c] = walk[:, c]
            continue
        d = walk[:, c] - walk[:, parents[c]]
        if st[c] == 0:  # the lost hand tip keeps the rest pose's direction
            rest = synthetic.pose()
            d = np.broadcast_to(rest[c] - rest[parents[c]], d.shape)
        expected[:, c] = expected[:, parents[c]] + lengths[c] * d / np.linalg.norm(d, axis=-1, keepdims=True)
    np.testing.assert_allclose(got, expected, atol=1e-5)
    knee, hip = model.index("KneeLeft"), model.index("HipLeft")
    np.testing.assert_allclose(np.linalg.norm(got[:, knee] - got[:, hip], axis=-1), 0.47, atol=1e-6)


def exported_bvh(recording, tmp_path):
    path, walk, st = recording
    out = tmp_path / "walk.bvh"
    export.export(path, "bvh", out)
    return out, export.bvh_joint_positions(out)


def test_bvh_reads_back_with_bvhio(recording, tmp_path):
    """A BVH library of PyPI (bvhio) reads the file and its forward kinematics agree with ours."""
    import bvhio

    out, ours = exported_bvh(recording, tmp_path)
    root = bvhio.readAsHierarchy(str(out))
    names = mm.kinect_v2().joint_names
    theirs = np.zeros_like(ours)
    for f in range(len(ours)):
        root.loadPose(f)
        joints = {joint.Name: joint for joint, _, _ in root.layout()}
        theirs[f] = [[*joints[name].PositionWorld] for name in names]
    np.testing.assert_allclose(theirs * 0.01, ours, atol=1e-5)  # centimetres in the file


BLENDER = shutil.which("blender")


@pytest.mark.slow
@needs(BLENDER is not None, "Debian's blender is not installed (scripts/install-debian-deps.sh)")
def test_bvh_imports_into_blender_with_the_same_joint_positions(recording, tmp_path):
    """Blender in background mode imports the BVH with its own importer; every joint's position on
    every frame (pose bone heads, Z up back to Y up) matches ours, at the file's frame rate."""
    out, ours = exported_bvh(recording, tmp_path)
    script = Path(__file__).with_name("blender_bvh_positions.py")
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--",
                           str(out), str(tmp_path / "blender.json")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    result = json.loads((tmp_path / "blender.json").read_text())
    assert result["fps"] == pytest.approx(30.0, rel=1e-3)
    names = mm.kinect_v2().joint_names
    z_up = np.array([[frame[name] for name in names] for frame in result["frames"]])
    assert z_up.shape == ours.shape == (40, 25, 3)
    y_up = np.stack([z_up[..., 0], z_up[..., 2], -z_up[..., 1]], axis=-1)
    np.testing.assert_allclose(y_up, ours, atol=1e-5)


@pytest.mark.slow
def test_picture_draws_each_sensors_view_and_the_fused_skeleton(tmp_path):
    from PIL import Image

    walk = synthetic.walking(10) + [0.0, 0.0, 2.5]
    st = np.full((1, 25), 2, np.uint8)
    rig = mm.Rig({0: mm.Transform(), 1: mm.Transform(np.eye(3), [1.0, 0.0, 0.0])}, reference=0)
    rig.save(str(tmp_path / "rig.json"))
    path = tmp_path / "two.rec"
    with mm.RecordingWriter(str(path)) as w:
        for f in range(10):
            t = 1_700_000_000_000_000 + f * 33_333
            w.append(mm.encode_frame(0, f, t - 10_000, walk[f][None] + [0.3, 0, 0], st), t + 1000)
            if f != 9:  # sensor 1 misses the last frame
                w.append(mm.encode_frame(1, f, t - 20_000, walk[f][None] - [1.3, 0, 0], st), t + 1000)
            w.append(mm.encode_frame(mm.FUSED_SENSOR_ID, f, t, walk[f][None], st), t + 2000)
    out = tmp_path / "frames.png"
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "picture", str(path), "--rig", str(tmp_path / "rig.json"),
                           "--frames", "0", "-1", "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "fused frame 0 with sensors 0, 1; fused frame 9 with sensors 0" in done.stdout
    image = np.asarray(Image.open(out).convert("L"))
    assert image.shape[1] > 1.8 * image.shape[0]  # two panels side by side
    assert (image < 200).mean() > 0.01  # drawn, not blank
    bad = subprocess.run([sys.executable, "-m", "mvmocap.cli", "picture", str(path), "--rig", str(tmp_path / "rig.json"),
                          "--frames", "10", "--out", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "10 is not a fused frame" in bad.stderr and not (tmp_path / "x.png").exists()
