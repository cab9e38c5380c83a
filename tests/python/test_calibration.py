"""Calibration: point clouds, PCL ICP, skeleton-based calibration, the floor, depth capture."""

from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import depth as depthsim, poses as synthetic

from conftest import needs, needs_dummy_device, random_rotation

DATA = Path(__file__).resolve().parents[1] / "data" / "pointclouds"
SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "pointclouds"
needs_shared = needs(SHARED.is_dir(), "needs ../shared/data/pointclouds (real OpenNI frames)")


def angle_deg(t):
    return float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))


def rotation_about(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    th = np.radians(deg)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k


def test_point_cloud_files_round_trip(tmp_path):
    bunny = mm.read_point_cloud(DATA / "bun0.pcd")
    assert bunny.shape == (397, 3) and np.isfinite(bunny).all()
    for name in ("b.pcd", "b.ply"):
        mm.write_point_cloud(str(tmp_path / name), bunny)
        np.testing.assert_allclose(mm.read_point_cloud(str(tmp_path / name)), bunny, atol=1e-6)
    with pytest.raises(OSError, match="cannot open"):
        mm.read_point_cloud(str(tmp_path / "missing.pcd"))
    with pytest.raises(OSError, match=".pcd or .ply"):
        mm.read_point_cloud(str(tmp_path / "cloud.xyz"))
    assert len(mm.voxel_downsample(bunny, 0.01)) < len(bunny)


@pytest.mark.parametrize("method", ["point_to_plane", "point_to_point"])
def test_icp_recovers_a_known_motion_of_the_bunny(method):
    bunny = mm.read_point_cloud(DATA / "bun0.pcd")
    motion = mm.Transform(rotation_about((1, 2, 3), 5.0), [0.01, -0.005, 0.008])
    moved = motion.apply(bunny)
    r = mm.icp(bunny, moved, method=method, voxel_size=0.0, max_correspondence_distance=0.05, max_iterations=100)
    error = motion.inverse() @ r.T_target_source
    assert r.converged and r.fitness > 0.99
    assert angle_deg(error) < 0.05 and np.linalg.norm(error.translation) < 5e-4


def test_icp_aligns_the_two_real_bunny_scans():
    r = mm.icp(mm.read_point_cloud(DATA / "bun4.pcd"), mm.read_point_cloud(DATA / "bun0.pcd"), voxel_size=0.0,
               max_correspondence_distance=0.01, max_iterations=100)
    assert r.fitness > 0.85 and r.rmse < 0.004


def test_icp_refuses_clouds_that_do_not_overlap():
    bunny = mm.read_point_cloud(DATA / "bun0.pcd")
    with pytest.raises(mm.CalibrationError, match="overlap too little"):
        mm.icp(bunny, bunny + [1.0, 0.0, 0.0], voxel_size=0.0, max_correspondence_distance=0.05)
    with pytest.raises(ValueError, match="source"):
        mm.icp(bunny[:, :2], bunny)
    with pytest.raises(ValueError, match="method"):
        mm.icp(bunny, bunny, method="magic")
    with pytest.raises(ValueError, match="at least 30"):
        mm.icp(bunny[:10], bunny, voxel_size=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_icp_on_a_noisy_synthetic_room_pair_from_10_degrees_and_10_cm(seed):
    # Full-resolution Kinect v2 views (every pixel a reading, up to the 8 m the sensor reports),
    # depth noise growing with distance: the target is 0.1 degree and 2 mm.
    room = depthsim.default_room()
    ta = depthsim.look_at((-1.0, 1.8, 2.5), (1.5, 0.5, -2.0))
    tb = depthsim.look_at((1.5, 1.7, 2.5), (1.8, 0.6, -2.2))
    rng = np.random.default_rng(seed)
    a = depthsim.view_points(room, ta, rng, depth_range=(0.3, 8.0))
    b = depthsim.view_points(room, tb, rng, depth_range=(0.3, 8.0))
    assert len(a) == len(b) == 512 * 424
    truth = ta.inverse() @ tb
    init = truth @ mm.Transform(rotation_about((1, 2, 0.5), 10.0), [0.06, -0.05, 0.06])  # 10 deg, 9.9 cm
    r = mm.icp(b, a, init=init)
    error = truth.inverse() @ r.T_target_source
    assert angle_deg(error) < 0.1 and np.linalg.norm(error.translation) < 0.002


def test_depth_to_points_geometry():
    k = (300.0, 300.0, 99.5, 79.5)
    wall = np.full((160, 200), 2000, dtype=np.uint16)  # a wall 2 m ahead
    wall[0, 0] = 0  # no reading
    p = mm.depth_to_points(wall, k)
    assert len(p) == 160 * 200 - 1
    np.testing.assert_allclose(p[:, 2], 2.0)
    # Kinect camera space: the image's left column is at +x (the sensor's left), its top row at +y.
    assert p[0, 0] > 0 and p[0, 1] > 0
    q = mm.depth_to_points(wall, k, convention="optical")
    np.testing.assert_allclose(q[:, :2], -p[:, :2])
    with pytest.raises(ValueError, match="intrinsics"):
        mm.depth_to_points(wall, None)
    with pytest.raises(ValueError, match="convention"):
        mm.depth_to_points(wall, k, convention="ros")


def test_median_depth_cuts_noise():
    rng = np.random.default_rng(0)
    frames = (2000 + rng.normal(0, 10, (9, 40, 50))).astype(np.uint16)
    frames[3, 5, 5] = 0  # a missing reading does not count
    med = mm.median_depth(frames).astype(float)
    assert np.std(med - 2000) < 0.6 * np.std(frames[0].astype(float) - 2000)


@needs_shared
def test_the_raw_depth_image_converts_to_the_sensors_own_cloud():
    from PIL import Image

    depth = np.array(Image.open(SHARED / "frame_20121214T142255.814212_depth.tiff"))
    ours = mm.depth_to_points(depth, (525.0, 525.0, 319.5, 239.5), 0.1, 10.0, convention="optical")
    theirs = mm.read_point_cloud(SHARED / "frame_20121214T142255.814212.pcd")
    assert ours.shape == theirs.shape  # the same pixels have readings, in the same order
    np.testing.assert_allclose(ours[:, 2], theirs[:, 2], atol=1e-6)  # depth: millimetres exactly
    # x, y: the grabber's intrinsics are within a fraction of a pixel of the nominal ones.
    assert np.percentile(np.abs(ours[:, :2] - theirs[:, :2]), 99) < 0.003


@needs_shared
def test_icp_on_two_consecutive_frames_of_a_real_sensor():
    a = mm.read_point_cloud(SHARED / "frame_20121214T142255.814212.pcd")
    b = mm.read_point_cloud(SHARED / "frame_20121214T142256.068683.pcd")
    r = mm.icp(b, a)
    assert r.converged and r.fitness > 0.95 and r.rmse < 0.01
    assert angle_deg(r.T_target_source) < 3.0 and np.linalg.norm(r.T_target_source.translation) < 0.05  # 0.25 s apart


def test_skeleton_calibration_with_kinect_like_noise():
    rng = np.random.default_rng(4)
    walk = synthetic.walking(300) + [0.0, 0.0, 2.5]
    b_to_a = mm.Transform(random_rotation(rng), [1.5, 0.1, 0.8])
    pos_a = walk + rng.normal(0, 0.025, walk.shape)
    pos_b = b_to_a.inverse().apply(walk.reshape(-1, 3)).reshape(walk.shape) + rng.normal(0, 0.025, walk.shape)
    pos_b[::7, 9] += [0.4, 0.0, 0.0]  # a badly tracked elbow now and then
    states = np.full((300, 25), 2)
    states[rng.random(states.shape) < 0.2] = 1  # Inferred joints are not used
    t = mm.calibrate_from_skeletons(pos_a, states, pos_b, states)
    error = b_to_a.inverse() @ t
    assert angle_deg(error) < 2.0 and np.linalg.norm(error.translation) < 0.05
    assert 0.02 < t.rms < 0.06 and t.num_inliers < len(t.inliers)
    with pytest.raises(ValueError, match="too few joints"):
        mm.calibrate_from_skeletons(pos_a, np.zeros_like(states), pos_b, states)


def test_floor_and_floor_aligned_world():
    room = depthsim.default_room()
    pose = depthsim.look_at((0.5, 1.6, 2.4), (0.0, 0.4, -1.0))
    cloud = depthsim.view_points(room, pose, rng=np.random.default_rng(1))
    normal, offset, inliers = mm.find_floor(cloud)
    assert inliers > 1000
    np.testing.assert_allclose(normal, pose.rotation.T @ [0.0, 1.0, 0.0], atol=0.01)  # world up, in the camera
    assert abs(offset - 1.6) < 0.01  # the sensor's height
    world = mm.floor_aligned_world(normal, offset)
    np.testing.assert_allclose(world.apply(np.zeros(3)), [0.0, 1.6, 0.0], atol=0.01)
    floor_points = world.apply(cloud)[np.abs(cloud @ normal + offset) < 0.01]
    assert np.abs(floor_points[:, 1]).max() < 0.02


@needs_dummy_device
def test_depth_capture_from_openni2_dummy_device(tmp_path):
    camera = mm.DepthCamera("Dummy")
    assert (camera.width, camera.height) == (320, 240)
    assert camera.intrinsics is None  # the test device reports no field of view
    camera.start_recording(str(tmp_path / "dummy.oni"))
    frames = [camera.read() for _ in range(6)]
    camera.stop_recording()
    assert all(depth.shape == (240, 320) and depth.dtype == np.uint16 for depth, _ in frames)
    times = [t for _, t in frames]
    assert np.all(np.diff(times) > 0)
    assert (tmp_path / "dummy.oni").stat().st_size > 10_000
    assert camera.recorded_frames == -1
    del camera

    # Played back through OpenNI2's own file player: the same frames, in order, none lost.
    playback = mm.DepthCamera(str(tmp_path / "dummy.oni"))  # the recording opens as a device
    assert (playback.width, playback.height) == (320, 240)
    count = playback.recorded_frames
    played = [playback.read()[0] for _ in range(count)]
    # Every frame read while recording is in it, bit for bit (OpenNI2's 16z codec is lossless)
    # and in order; the frame in flight when recording started may be missing, and frames the
    # stream made between two reads are in it too.
    where = [next((j for j, again in enumerate(played) if np.array_equal(again, depth)), None) for depth, _ in frames]
    assert None not in where[1:], where
    found = [j for j in where if j is not None]
    assert found == sorted(set(found)) and len(found) >= len(frames) - 1
    assert len(frames) - 1 <= count <= len(frames) + 2
    with pytest.raises(RuntimeError, match=f"end of recording .* {count} depth frames"):
        playback.read()
    with pytest.raises(RuntimeError, match="cannot open depth device"):
        mm.DepthCamera("no-such-device")
