"""The whole rig from skeletons and depth clouds: the pose graph, the rig's calibration records,
`mvmocap calibrate --skeletons ... --clouds ...` on a simulated scene against its truth, and the
bad inputs it must refuse."""

import json

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.calibration import rig_clouds
from mvmocap.cli import main
from mvmocap.io.ntu import write_ntu_skeleton
from mvmocap.io.tracks import SkeletonTrack
from mvmocap.sim import mocap
from mvmocap.workflows import demo
from mvmocap.workflows.calibrate import calibrate_rig


def angle_deg(t):
    return float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))


def test_pose_graph_closes_a_loop_and_weighs_edges_by_information():
    yaw = np.array([[np.cos(0.3), 0, np.sin(0.3)], [0, 1, 0], [-np.sin(0.3), 0, np.cos(0.3)]])
    truth = [mm.Transform(), mm.Transform(np.eye(3), [1.0, 0.0, 0.0]), mm.Transform(yaw, [1.0, 0.0, 1.0])]
    eye = np.eye(6)
    edges = [(0, 1, truth[1], eye), (1, 2, truth[1].inverse() @ truth[2], eye), (0, 2, truth[2], eye)]
    start = [truth[0], mm.Transform(np.eye(3), [1.1, 0.05, 0.0]), mm.Transform(np.eye(3), [0.9, 0.0, 1.1])]
    r = mm.optimize_pose_graph(start, [0], edges)
    for got, want in zip(r["poses"], truth):
        assert np.allclose(got.matrix, want.matrix, atol=1e-6)
    assert r["final_cost"] < 1e-10 < r["initial_cost"]
    # Two measurements of one edge: the 100 x more informative one dominates.
    shifted = mm.Transform(np.eye(3), [1.2, 0.0, 0.0])
    r = mm.optimize_pose_graph(start[:2], [0], [(0, 1, truth[1], 100 * eye), (0, 1, shifted, eye)])
    assert r["poses"][1].translation[0] == pytest.approx(1.0 + 0.2 / 101, abs=1e-6)
    with pytest.raises(ValueError, match="unconstrained"):
        mm.optimize_pose_graph(start[:2], [0], [(0, 1, truth[1], np.diag([1, 1, 1, 0, 1, 1.0]))])


def test_the_rig_file_keeps_how_each_sensor_was_calibrated(tmp_path):
    rig = mm.Rig({0: mm.Transform(), 1: mm.Transform(np.eye(3), [1.0, 0, 0])}, reference=0,
                 calibrations={1: {"method": "skeletons+icp", "fitness": 0.9, "pairs": 2}})
    path = tmp_path / "rig.json"
    rig.save(str(path))
    loaded = mm.Rig.load(str(path))
    assert loaded.calibrations == {1: {"method": "skeletons+icp", "fitness": 0.9, "pairs": 2}}
    assert json.loads(path.read_text())["sensors"][1]["calibration"]["method"] == "skeletons+icp"
    text = path.read_text().replace('"calibration": {', '"calibration": ["x"], "old": {')
    path.write_text(text)
    with pytest.raises(OSError, match="calibration"):
        mm.Rig.load(str(path))
    with pytest.raises(ValueError, match="calibrations: sensor 5 has no pose"):
        mm.Rig({0: mm.Transform()}, calibrations={5: {"method": "skeletons"}})


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """Three virtual Kinect v2 (the demo's: skeleton errors fitted to real ones) on a 150 degree arc,
    their skeletons as NTU files, their depth views of the room with the person as .pcd files; the
    true poses in sensor 0's frame."""
    d = tmp_path_factory.mktemp("rig")
    truth, rig, table, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), 3, seed=0, frames=150,
                                                  timing="lockstep")
    files = []
    for o in outputs:
        track = SkeletonTrack(np.round(np.arange(len(o.states)) * 1e6 / 30).astype(np.int64),
                              np.where(o.sent, 0, -1)[:, None], np.nan_to_num(o.positions)[:, None],
                              np.where(o.sent[:, None], o.states, 0)[:, None].astype(np.uint8), o.sensor.sensor_id)
        path = d / f"S900C{o.sensor.sensor_id:03d}P001R001A001.skeleton"
        write_ntu_skeleton(path, track)
        files.append(path)
    views = demo.depth_views(truth, rig, table, seed=0)
    clouds = {}
    for s, points in views.items():
        clouds[s] = d / f"s{s}.pcd"
        mm.write_point_cloud(clouds[s], points)
    true_poses = {s.sensor_id: rig[0].pose.inverse() @ s.pose for s in rig}
    return {"dir": d, "skeletons": files, "clouds": clouds, "views": views, "truth": true_poses, "rig": rig,
            "truth_frames": truth, "table": table}


def cloud_args(clouds):
    return [f"{s}={p}" for s, p in clouds.items()]


@pytest.mark.slow
def test_calibrate_puts_every_sensor_within_a_centimetre_from_skeletons_and_clouds(scene, capsys):
    out = scene["dir"] / "rig.json"
    assert main(["calibrate", "--skeletons", *map(str, scene["skeletons"]), "--clouds", *cloud_args(scene["clouds"]),
                 "--floor", "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    rig = mm.Rig.load(str(out))
    # The world on the floor: the reference sensor stands 1 m above it, level with its view.
    assert rig.world == "floor"
    assert rig.poses[0].translation[1] == pytest.approx(1.0, abs=0.02)
    for s in (1, 2):
        guess_error = scene["truth"][s].inverse() @ (rig.poses[0].inverse() @ rig.poses[s])
        assert np.linalg.norm(guess_error.translation) < 0.01, s
        assert angle_deg(guess_error) < 0.5, s
        row = report["clouds"]["sensors"][str(s)]
        assert row["status"] == "refined"
        # What ICP accepts: fitness, RMSE within two thirds of the final distance (twice the grid).
        assert row["fitness"] >= mm.IcpOptions().min_fitness and row["overlap"] >= rig_clouds.MIN_OVERLAP
        assert row["rmse_m"] < 2 / 3 * 2 * rig_clouds.RIG_VOXEL_M
        # The skeleton guess was centimetres off: ICP moved it that far.
        skeleton_error = np.linalg.norm(np.array(report["sensors"][str(s)]["translation_m"]) -
                                        scene["truth"][s].translation)
        assert row["moved_m"] > 0.02 or skeleton_error < 0.02
        record = rig.calibrations[s]
        assert record["method"] == "skeletons+icp" and record["cloud"] == f"s{s}.pcd"
    assert rig.calibrations[0]["method"] == "reference"


def test_skeletons_alone_report_their_expected_error_and_say_clouds_would_fix_it(scene):
    result = calibrate_rig(scene["skeletons"])
    for s in (1, 2):
        row = result.skeletons.report["sensors"][str(s)]
        true_error = np.linalg.norm((scene["truth"][s].inverse() @ result.skeletons.poses[s]).translation)
        # Honest: the expected error is of the size of the true one (within a factor of three here).
        assert true_error / 3 < row["expected_error_m"] < 3 * true_error + 0.02, (s, true_error, row)
        assert result.rig.calibrations[s]["method"] == "skeletons"
        assert result.rig.calibrations[s]["expected_error_m"] == pytest.approx(row["expected_error_m"], abs=1e-4)
    assert any("clouds would fix it" in w for w in result.warnings)


def write_ascii_pcd(path, points):
    """An ASCII .pcd as a sensor writes an organized cloud: NaN where the depth had no reading."""
    rows = "\n".join(" ".join("nan" if not np.isfinite(v) else f"{v:.4f}" for v in p) for p in points)
    path.write_text("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                    f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\nDATA ascii\n{rows}\n")


def run_fails(argv, capsys):
    assert main(argv) != 0
    return capsys.readouterr().err


def test_bad_clouds_get_an_error_naming_the_file_and_leave_the_rig_alone(scene, capsys, tmp_path):
    out = tmp_path / "rig.json"
    mm.Rig({0: mm.Transform(), 7: mm.Transform()}, reference=0).save(str(out))
    before = out.read_bytes()
    skeletons = [str(p) for p in scene["skeletons"]]
    for name, points in (("nan.pcd", np.full((500, 3), np.nan)), ("empty.pcd", np.zeros((0, 3)))):
        write_ascii_pcd(tmp_path / name, points)
        err = run_fails(["calibrate", "--skeletons", *skeletons, "--clouds", f"0={scene['clouds'][0]}",
                         f"1={tmp_path / name}", "--out", str(out)], capsys)
        assert f"{name} (sensor 1's cloud)" in err and ("all NaN" in err or "no points" in err), err
    optical = tmp_path / "optical.pcd"
    mm.write_point_cloud(optical, scene["views"][1] * [-1.0, -1.0, 1.0])
    err = run_fails(["calibrate", "--skeletons", *skeletons, "--clouds", f"0={scene['clouds'][0]}", f"1={optical}",
                     "--out", str(out)], capsys)
    assert "optical.pcd" in err and "the cloud is in the optical convention (x right, y down)" in err, err
    err = run_fails(["calibrate", "--skeletons", *skeletons, "--clouds", f"0={scene['clouds'][0]}",
                     f"1={tmp_path / 'missing.pcd'}", "--out", str(out)], capsys)
    assert "missing.pcd" in err and "no such file" in err
    other = tmp_path / "S002C003P001R001A001.skeleton"
    other.write_bytes(scene["skeletons"][2].read_bytes())
    err = run_fails(["calibrate", "--skeletons", *skeletons[:2], str(other), "--out", str(out)], capsys)
    assert other.name in err and "another rig" in err
    assert out.read_bytes() == before


def test_a_cloud_in_its_skeletons_optical_convention_is_accepted(scene):
    # Azure Kinect and Femto: skeletons and clouds both in the depth camera's axes (y down).
    feet = calibrate_rig(scene["skeletons"]).skeletons.feet[1] * [-1.0, -1.0, 1.0]
    optical = scene["views"][1] * [-1.0, -1.0, 1.0]
    normal, offset = rig_clouds.check_cloud(optical, "s1.pcd", 1, feet, convention="optical")
    assert normal[1] < -0.99 and offset == pytest.approx(1.0, abs=0.03)  # the floor 1 m below, y down
    # A Kinect-space cloud for such a sensor: its ceiling would pass for a floor, its feet tell.
    with pytest.raises(ValueError, match="in Kinect camera space .x left, y up., its skeletons in the optical"):
        rig_clouds.check_cloud(scene["views"][1], "s1.pcd", 1, feet, convention="optical")


def test_swapped_clouds_are_named_and_leave_the_rig_alone(scene, capsys, tmp_path):
    out = tmp_path / "rig.json"
    mm.Rig({0: mm.Transform(), 7: mm.Transform()}, reference=0).save(str(out))
    before = out.read_bytes()
    err = run_fails(["calibrate", "--skeletons", *map(str, scene["skeletons"]), "--clouds", f"0={scene['clouds'][0]}",
                     f"1={scene['clouds'][2]}", f"2={scene['clouds'][1]}", "--out", str(out)], capsys)
    assert ("s2.pcd (sensor 1's cloud): it looks like sensor" in err or
            "s1.pcd (sensor 2's cloud): it looks like sensor" in err), err
    assert out.read_bytes() == before


@pytest.mark.slow
def test_a_sensor_moved_beyond_its_guess_uncertainty_is_refused_and_keeps_its_guess(scene):
    # A precise guess (the truth, 1 cm / 0.3 deg expected), but sensor 2 was moved 20 cm to its
    # side before its cloud was captured: ICP finds where its cloud is, beyond what the guess allows.
    from mvmocap.calibration.skeleton_rig import RigCalibration
    moved = scene["rig"][2].pose @ mm.Transform(np.eye(3), [0.2, 0.0, 0.0])
    sensor = type("Moved", (), {"sensor_id": 2, "pose": moved})()
    clouds = dict(scene["views"])
    clouds[2] = demo.depth_views(scene["truth_frames"], [sensor], scene["table"], seed=1)[2]
    precise = np.diag([np.radians(0.3) ** 2 / 3] * 3 + [0.01**2 / 3] * 3)
    guess = RigCalibration(0, dict(scene["truth"]),
                           {"sensors": {str(s): {"expected_error_m": 0.01, "expected_error_deg": 0.3} for s in (1, 2)}},
                           covariance={1: precise, 2: precise})
    result = rig_clouds.refine_rig_with_clouds(guess, clouds)
    row = result.report["sensors"]["2"]
    assert row["status"] == "skeletons only", row
    assert "beyond what the skeleton fit's uncertainty allows" in row["reason"]
    assert result.methods[2]["method"] == "skeletons" and result.methods[2]["icp"].startswith("refused")
    assert np.allclose(result.poses[2].matrix, scene["truth"][2].matrix)
    assert any("sensor 2: ICP refused" in w for w in result.warnings)
    # Sensor 1, solved again without it, stays where it is.
    assert result.report["sensors"]["1"]["status"] == "refined"
    error = scene["truth"][1].inverse() @ result.poses[1]
    assert np.linalg.norm(error.translation) < 0.01 and angle_deg(error) < 0.5


def test_too_little_overlap_is_refused(scene):
    result = calibrate_rig(scene["skeletons"], scene["views"], min_overlap=0.9)
    for s in (1, 2):
        row = result.refinement.report["sensors"][str(s)]
        assert row["status"] == "skeletons only" and "overlaps the others' by" in row["reason"]
        assert np.allclose(result.rig.poses[s].matrix, result.skeletons.poses[s].matrix)
        assert result.rig.calibrations[s]["method"] == "skeletons"


def test_a_pair_sharing_the_floor_and_one_wall_is_weakest_along_the_line_where_they_meet():
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(-2, 2, 500), np.full(500, -1.0), rng.uniform(1, 5, 500)]
    wall = np.c_[np.full(500, -2.0), rng.uniform(-1, 2, 500), rng.uniform(1, 5, 500)]
    info = np.zeros((6, 6))
    for points, normal in ((floor, [0.0, 1.0, 0.0]), (wall, [1.0, 0.0, 0.0])):
        # point-to-plane rows under a left perturbation [w, v]: n . (w x p + v) = (p x n) . w + n . v
        rows = np.c_[np.cross(points, normal), np.tile(normal, (len(points), 1))]
        info += rows.T @ rows / 0.005**2
    direction, sigma = rig_clouds.weakest_translation(info)
    assert abs(direction[2]) == pytest.approx(1.0, abs=1e-6)  # along z, where floor and wall meet
    assert sigma > 1e3  # free there
    info[5, 5] += 1.0 / 0.01**2  # something pins z to 1 cm
    direction, sigma = rig_clouds.weakest_translation(info)
    assert abs(direction[2]) > 0.99 and sigma == pytest.approx(0.01, rel=0.05)


def test_mixed_pixels_between_an_edge_and_the_background_are_found():
    # A view (z forward): a wall 4 m away, a board 2 m away covering the left half; at the board's
    # edge, rays that report a depth between the two (time-of-flight mixed pixels).
    rng = np.random.default_rng(1)
    u, v = np.meshgrid(np.linspace(-0.6, 0.6, 240), np.linspace(-0.5, 0.5, 200))
    u, v = u.ravel(), v.ravel()
    depth = np.where(u < 0.0, 2.0, 4.0) + rng.normal(0, 0.002, u.shape)
    edge = np.abs(u) < 0.006
    veil = edge & (rng.random(u.shape) < 0.5)
    depth[veil] = rng.uniform(2.3, 3.7, veil.sum())
    points = np.c_[u * depth, v * depth, depth]  # depth along z
    found = rig_clouds.veil_points(points)
    assert found[veil].mean() > 0.9
    assert found[~veil].mean() < 0.002
    # Thinned at random to a quarter, as the rig's clouds are: still found.
    keep = rng.random(len(points)) < 0.25
    found = rig_clouds.veil_points(points[keep])
    assert found[veil[keep]].mean() > 0.8 and found[~veil[keep]].mean() < 0.005
