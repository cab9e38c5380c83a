"""The Azure Kinect Body Tracking offline processor's JSON: read, replayed to the real server over
UDP on 127.0.0.1, evaluated, and calibrated from, as a user would (no Azure Kinect here: the files
are written by the test in the processor's layout)."""

import json
import subprocess
import sys

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import io as formats

from conftest import azure_walk, serve_and_replay

AZURE = mm.azure_kinect()


def write_offline_json(path, positions_m, times_us, body_id=1, names=None, drop=()):
    """The processor's file: joint_names, then per frame timestamp_usec and bodies (mm)."""
    names = list(AZURE.joint_names) if names is None else names
    order = [AZURE.joint_names.index(n) for n in names]
    frames = [{"timestamp_usec": int(t), "frame_id": i, "num_bodies": 0 if i in drop else 1,
               "bodies": [] if i in drop else [{"body_id": body_id,
                                                "joint_positions": (positions_m[i][order] * 1000).tolist(),
                                                "joint_orientations": [[1.0, 0.0, 0.0, 0.0]] * len(names)}]}
              for i, t in enumerate(times_us)]
    path.write_text(json.dumps({"k4abt_sdk_version": "1.1.2", "source_file": "take.mkv", "joint_names": names,
                                "bone_list": [], "frames": frames}))


def test_the_file_is_read_in_the_model_s_order_in_metres(tmp_path):
    walk = azure_walk(20)
    names = list(reversed(AZURE.joint_names))  # another order: matched by name
    write_offline_json(tmp_path / "a.json", walk, np.arange(20) * 33333 + 1000, body_id=4, names=names, drop=(5,))
    track = formats.read_azure_kinect_json(tmp_path / "a.json", sensor_id=7)
    assert track.sensor_id == 7 and track.positions.shape == (20, 1, 32, 3)
    keep = np.arange(20) != 5
    np.testing.assert_allclose(track.positions[keep, 0], walk[keep], atol=1e-9)
    assert (track.states[keep] == 2).all() and (track.body_ids[keep, 0] == 4).all()
    assert track.body_ids[5, 0] == -1 and (track.states[5] == 0).all()
    assert track.times_us[0] == 1000


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("frames"), 'no "frames" list'),
    (lambda d: d["frames"][2].update(timestamp_usec=-5), r"frames\[2\]: timestamp_usec"),
    (lambda d: d["frames"][3].update(timestamp_usec=0), r"frames\[3\]: timestamp_usec 0 does not follow"),
    (lambda d: d["frames"][1]["bodies"][0].update(joint_positions=[[0, 0, 0]] * 5),
     r"frames\[1\]\.bodies\[0\]: joint_positions must be 32"),
    (lambda d: d["frames"][1]["bodies"][0]["joint_positions"][3].__setitem__(0, "x"),
     r"frames\[1\]\.bodies\[0\]: joint_positions"),
    (lambda d: d["frames"][0]["bodies"][0].update(body_id="me"), r"frames\[0\]\.bodies\[0\]: body_id"),
    (lambda d: d.update(joint_names=["PELVIS"] * 32), "not Azure Kinect's 32 joints once each"),
    (lambda d: d.update(joint_names=["WING"] + d["joint_names"][1:]), "joint_names"),
])
def test_a_bad_file_is_named_with_what_is_wrong(tmp_path, edit, message):
    write_offline_json(tmp_path / "a.json", azure_walk(6), np.arange(6) * 33333)
    doc = json.loads((tmp_path / "a.json").read_text())
    edit(doc)
    (tmp_path / "a.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message):
        formats.read_azure_kinect_json(tmp_path / "a.json")


def test_not_json_is_named(tmp_path):
    (tmp_path / "a.json").write_text("{frames: [")
    with pytest.raises(ValueError, match=r"a.json: not JSON: .* line 1"):
        formats.read_azure_kinect_json(tmp_path / "a.json")


def test_two_devices_calibrate_into_a_rig(tmp_path):
    """Two Azure Kinects' files of one walk, the second device 90 degrees round: `mvmocap calibrate
    --skeletons` puts the second into the first's frame."""
    walk = azure_walk(90)
    b_to_a = mm.Transform(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), [2.0, 0.0, 2.0])
    rng = np.random.default_rng(1)
    for k, view in enumerate((walk, b_to_a.inverse().apply(walk.reshape(-1, 3)).reshape(walk.shape))):
        write_offline_json(tmp_path / f"dev{k}.json", view + rng.normal(0, 0.01, view.shape), np.arange(90) * 33333)
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "calibrate", "--skeletons", str(tmp_path / "dev0.json"),
                           str(tmp_path / "dev1.json"), "--out", str(tmp_path / "rig.json")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "sensor 1 in sensor 0's frame" in done.stdout
    error = b_to_a.inverse() @ mm.Rig.load(str(tmp_path / "rig.json")).poses[1]
    assert np.linalg.norm(error.translation) < 0.02


def test_evaluate_measures_each_device_against_a_profile(tmp_path):
    walk = azure_walk(60)
    write_offline_json(tmp_path / "a.json", walk, np.arange(60) * 33333)
    lengths = np.full(AZURE.num_joints, np.nan)
    for parent, child in AZURE.bones:
        lengths[child] = np.linalg.norm(walk[0, child] - walk[0, parent])
    lengths[AZURE.index("ANKLE_RIGHT")] += 0.010  # the profile's right shin 10 mm longer than the walk's
    mm.BodyProfile(AZURE, lengths).save(str(tmp_path / "p.json"))
    kv2 = mm.kinect_v2()  # the same body as a Kinect v2 profile: measured on the joints of the same names
    mm.BodyProfile(kv2, lengths[mm.joint_mapping(AZURE, kv2)]).save(str(tmp_path / "kv2.json"))
    for profile, model in (("p.json", "azure_kinect"), ("kv2.json", "azure_kinect")):
        done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "evaluate", str(tmp_path / "a.json"), "--profile",
                               str(tmp_path / profile), "--json"], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        row = json.loads(done.stdout)["methods"]["sensor 0"]
        # Every leg bone as long as the profile's but the right shin, 10 mm short: a mean of 5 mm; the
        # walk's bones are rigid, so they do not spread.
        assert row["frames"] == 60 and row["model"] == model, profile
        assert row["leg_bone_error_mm"] == pytest.approx(5.0, abs=0.01) and row["leg_bone_spread_mm"] < 0.01, profile


def test_replay_to_the_server_with_the_azure_kinect_model(tmp_path):
    walk = azure_walk(40)
    write_offline_json(tmp_path / "dev0.json", walk, np.arange(40) * 33333)
    out = serve_and_replay(["--model", "azure_kinect", "--method", "state", "--record", str(tmp_path / "out.rec")],
                           [str(tmp_path / "dev0.json"), "--speed", "2"])
    assert "sent 40 datagrams" in out
    _, _, positions, _ = mm.read_recording(tmp_path / "out.rec").stack()
    assert positions.shape[2] == 32 and len(positions) >= 39
    np.testing.assert_allclose(positions[-1, 0], walk[-1], atol=1e-4)  # float32 on the wire
