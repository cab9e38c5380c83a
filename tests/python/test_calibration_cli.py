"""`mvmocap capture`, `mvmocap calibrate` and `mvmocap-capture`, run as a user would."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import io as formats
from mvmocap.sim import depth as depthsim, poses as synthetic

from conftest import needs, needs_dummy_device, tracked

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "pointclouds"


def run(*args, expect=0):
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == expect, done.stderr
    return done


@pytest.fixture(scope="module")
def room_pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("room")
    room = depthsim.default_room()
    ta = depthsim.look_at((-1.0, 1.8, 2.5), (1.5, 0.5, -2.0))
    tb = depthsim.look_at((1.5, 1.7, 2.5), (1.8, 0.6, -2.2))
    mm.write_point_cloud(d / "ref.pcd", depthsim.view_points(room, ta, noise=False))
    mm.write_point_cloud(d / "sen.pcd", depthsim.view_points(room, tb, noise=False))
    corners = np.array([[0.6, 0.75, -0.4], [2.2, 2.0, -1.9], [1.2, 3.0, 1.4], [-0.6, 0.75, 0.4], [2.9, 2.0, -1.9]])
    rng = np.random.default_rng(0)
    pairs = [{"reference": (ta.inverse().apply(c) + rng.normal(0, 0.02, 3)).tolist(),
              "sensor": (tb.inverse().apply(c) + rng.normal(0, 0.02, 3)).tolist()} for c in corners]
    (d / "pairs.json").write_text(json.dumps({"pairs": pairs}))
    return d, ta, tb


@pytest.mark.slow
@needs_dummy_device
def test_capture_from_the_dummy_device(tmp_path):
    out = run("capture", "--device", "Dummy", "--intrinsics", "365.5,365.5,160,120", "--frames", "5",
              "--out", str(tmp_path / "view.pcd"), "--record", str(tmp_path / "view.oni"), "--json")
    info = json.loads(out.stdout)
    assert info["frames"] == 5 and info["size"] == [320, 240] and info["points"] > 0
    assert len(mm.read_point_cloud(tmp_path / "view.pcd")) == info["points"]
    assert (tmp_path / "view.oni").stat().st_size > 0
    # The recording is a device too: a cloud from its frames, and a clear error past its end.
    again = json.loads(run("capture", "--device", str(tmp_path / "view.oni"), "--intrinsics", "365.5,365.5,160,120",
                           "--frames", "4", "--out", str(tmp_path / "again.pcd"), "--json").stdout)
    assert again["frames"] == 4 and again["points"] > 0
    err = run("capture", "--device", str(tmp_path / "view.oni"), "--intrinsics", "365.5,365.5,160,120", "--frames",
              "50", "--out", str(tmp_path / "x.pcd"), expect=2).stderr
    assert "end of recording" in err and not (tmp_path / "x.pcd").exists()
    err = run("capture", "--device", "Dummy", "--out", str(tmp_path / "x.pcd"), expect=2).stderr
    assert "reports no field of view" in err and "--intrinsics" in err
    assert "--device" in run("capture", "--out", str(tmp_path / "x.pcd"), expect=2).stderr


@needs_dummy_device
def test_native_capture_tool(tmp_path):
    exe = Path(mm.net.server_binary()).with_name("mvmocap-capture")
    done = subprocess.run([str(exe), "--device", "Dummy", "--intrinsics", "365.5,365.5,160,120", "--frames", "3",
                           "--out", str(tmp_path / "n.ply")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert len(mm.read_point_cloud(tmp_path / "n.ply")) > 0
    bad = subprocess.run([str(exe), "--device", "Dummy", "--out", str(tmp_path / "n.ply")], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "no field of view" in bad.stderr


@needs(SHARED.is_dir(), "needs ../shared/data/pointclouds (a real raw depth image)")
def test_capture_from_a_depth_image(tmp_path):
    out = run("capture", "--depth-image", str(SHARED / "frame_20121214T142255.814212_depth.tiff"),
              "--intrinsics", "525,525,319.5,239.5", "--convention", "optical", "--out", str(tmp_path / "t.ply"),
              "--json")
    assert json.loads(out.stdout)["points"] == 271575


@pytest.mark.slow
def test_calibrate_from_clouds_and_pairs_with_a_floor(room_pair, tmp_path):
    d, ta, tb = room_pair
    rig_path = tmp_path / "rig.json"
    out = run("calibrate", "--reference-cloud", str(d / "ref.pcd"), "--sensor-cloud", str(d / "sen.pcd"),
              "--pairs", str(d / "pairs.json"), "--out", str(rig_path), "--json")
    report = json.loads(out.stdout)
    assert report["fitness"] > 0.5 and report["warnings"] == []
    rig = mm.Rig.load(str(rig_path))
    error = (ta.inverse() @ tb).inverse() @ rig.poses[1]
    assert np.linalg.norm(error.translation) < 0.002
    # The floor-aligned world: the reference sensor 1.8 m above the origin.
    run("calibrate", "--reference-cloud", str(d / "ref.pcd"), "--sensor-cloud", str(d / "sen.pcd"),
        "--pairs", str(d / "pairs.json"), "--out", str(rig_path), "--floor")
    rig = mm.Rig.load(str(rig_path))
    assert rig.world == "floor"
    np.testing.assert_allclose(rig.poses[0].translation, [0.0, 1.8, 0.0], atol=0.01)
    np.testing.assert_allclose(rig.poses[1].translation[1], 1.7, atol=0.01)


@pytest.mark.slow
def test_calibrate_refuses_without_a_good_start(room_pair, tmp_path):
    d, _, _ = room_pair
    err = run("calibrate", "--reference-cloud", str(d / "ref.pcd"), "--sensor-cloud", str(d / "sen.pcd"),
              "--out", str(tmp_path / "rig.json"), expect=2).stderr
    assert "overlap too little" in err
    assert not (tmp_path / "rig.json").exists()


def test_calibrate_from_two_skeleton_recordings(tmp_path, model):
    rng = np.random.default_rng(2)
    walk = synthetic.walking(240) + [0.0, 0.0, 2.5]
    b_to_a = mm.Transform(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), [2.0, 0.0, 2.0])
    views = {0: walk, 1: b_to_a.inverse().apply(walk.reshape(-1, 3)).reshape(walk.shape)}
    for s, v in views.items():
        track = formats.SkeletonTrack(np.arange(240) * 33333 + 5000 * s, np.zeros((240, 1), dtype=np.int64),
                                      (v + rng.normal(0, 0.02, v.shape))[:, None], tracked(240, 1, 25), sensor_id=s)
        formats.write_skeleton_csv(tmp_path / f"s{s}.csv", [track], model.joint_names)
    out = run("calibrate", "--skeletons", str(tmp_path / "s0.csv"), str(tmp_path / "s1.csv"),
              "--out", str(tmp_path / "rig.json"), "--json")
    report = json.loads(out.stdout)
    assert report["reference"] == 0 and report["sensors"]["1"]["frames"] == 240
    assert report["sensors"]["1"]["rms_m"] < 0.05
    assert set(report["per_joint_median_mm"]) == set(model.joint_names)
    pose = mm.Rig.load(str(tmp_path / "rig.json")).poses[1]
    error = b_to_a.inverse() @ pose
    assert np.linalg.norm(error.translation) < 0.05
    assert pose.rms == pytest.approx(report["sensors"]["1"]["rms_m"])  # the rig records the fit


def test_a_whole_rig_from_ntu_files_numbered_as_replay_numbers_them(tmp_path, model):
    """Three cameras' .skeleton files in one command: the rig's ids are the camera numbers, the ones
    mvmocap replay sends, and each pose is the simulator's (with the literature's small errors: a
    real Kinect's views of the body differ by degrees, which a skeleton fit keeps; bench/real.py)."""
    from mvmocap import sim
    from mvmocap.net.replay import load_tracks
    from mvmocap.sim import ntu_dataset as ntu

    truth = synthetic.walking(150) + [0.0, 0.0, 0.0]
    rig = sim.ring_of_sensors(3, yaw_deg=0.0, arc_deg=90.0, seed=4)
    for sensor in rig:
        sensor.errors = sim.LITERATURE
    files = []
    for o, camera in zip(sim.simulate(truth, rig, seed=5), (2, 1, 3)):
        track = formats.SkeletonTrack(np.arange(150) * 33333, np.where(o.sent, 7, -1)[:, None], o.positions[:, None],
                                      np.where(o.sent[:, None], o.states, 0)[:, None].astype(np.uint8), camera)
        files.append(tmp_path / ntu.NtuName(1, camera, 1, 1, 1).file_name())
        formats.write_ntu_skeleton(files[-1], track)
    files.sort()  # C001 (the middle camera) first: the reference
    out = run("calibrate", "--skeletons", *map(str, files), "--out", str(tmp_path / "rig.json"))
    assert "sensor 2 in sensor 1's frame" in out.stdout and "sensor 3 in sensor 1's frame" in out.stdout
    calibrated = mm.Rig.load(str(tmp_path / "rig.json"))
    assert sorted(calibrated.poses) == sorted(t.sensor_id for t in load_tracks(files)) == [1, 2, 3]
    by_camera = {camera: s.pose for s, camera in zip(rig, (2, 1, 3))}
    for camera in (2, 3):
        truth_pose = by_camera[1].inverse() @ by_camera[camera]
        error = truth_pose.inverse() @ calibrated.poses[camera]
        assert np.linalg.norm(error.translation) < 0.05, camera
        assert calibrated.poses[camera].rms > 0
    err = run("calibrate", "--skeletons", *map(str, files), "--sensor-id", "2", "--out", str(tmp_path / "r.json"),
              expect=2).stderr
    assert "id comes from its file" in err
    err = run("calibrate", "--skeletons", str(files[0]), "--out", str(tmp_path / "r.json"), expect=2).stderr
    assert "a rig needs two or more" in err
