"""The batch's recordings layout with the sensors' depth clouds beside the recordings: the setup's
rig from skeletons and clouds (mvmocap.calibrate_rig), against the simulated truth, and its report."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import mocap
from mvmocap.workflows import batch, demo

from conftest import write_sim_recording

POINTS = 30000  # per cloud: a thinned depth view keeps the test short


def angle_deg(t) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """Three virtual Kinect v2 (the demo's scene) recorded by the server, their depth views of the
    room as ``cloud-<id>.pcd`` beside the recording; the true poses in sensor 0's frame."""
    folder = tmp_path_factory.mktemp("lab") / "studio"
    folder.mkdir()
    truth, rig, table, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), 3, seed=0, frames=150,
                                                  timing="lockstep")
    write_sim_recording(folder / "walk.rec", outputs)
    rng = np.random.default_rng(0)
    for s, view in demo.depth_views(truth, rig, table, seed=0).items():
        mm.write_point_cloud(folder / f"cloud-{s}.pcd", view[rng.choice(len(view), POINTS, replace=False)])
    return folder, {s.sensor_id: rig[0].pose.inverse() @ s.pose for s in rig}


@pytest.mark.slow
def test_a_setup_with_clouds_is_calibrated_from_skeletons_and_clouds(lab, tmp_path):
    folder, truth = lab
    table = batch.run(folder, tmp_path, layout="recordings", methods=["state"], workers=0)
    row = table.iloc[0]
    assert row["status"] == "ok" and row["sensors"] == "0,1,2"
    rig = mm.Rig.load(str(tmp_path / "rigs" / "studio.json"))
    report = json.loads((tmp_path / "rigs" / "studio.calibration.json").read_text())
    assert report["method"] == "skeletons+clouds" and report["reference"] == 0
    assert report["clouds"]["files"] == {str(s): str(folder / f"cloud-{s}.pcd") for s in (0, 1, 2)}
    for s in (1, 2):
        error = truth[s].inverse() @ rig.poses[s]
        assert np.linalg.norm(error.translation) < 0.01, s
        assert angle_deg(error) < 0.5, s
        icp = report["clouds"]["sensors"][str(s)]
        assert icp["status"] == "refined" and icp["pairs"] >= 1
        assert icp["fitness"] >= mm.IcpOptions().min_fitness and icp["sigma_m"] > 0
        assert rig.calibrations[s]["method"] == "skeletons+icp"
        # The skeleton fit (its rows kept in the report) left the sensor centimetres off: ICP moved it.
        assert report["cameras"][str(s)]["expected_error_m"] > 0.02 and icp["moved_m"] > 0.02
    registered = [p for p in report["clouds"]["pairs"] if p["status"] == "registered"]
    assert registered
    for p in registered:  # where each pair is least sure, and how much
        assert np.linalg.norm(p["weak_direction"]) == pytest.approx(1.0, abs=0.01) and 0 < p["weak_sigma_m"] < 0.05
    assert all(report["clouds"]["sensors"][str(s)]["veil_points"] > 0 for s in (0, 1, 2))  # mixed pixels left out


def test_a_cloud_of_another_sensor_fails_its_setup_naming_the_file(lab, tmp_path):
    folder, _ = lab
    swapped = tmp_path / "in" / "studio"
    swapped.mkdir(parents=True)
    (swapped / "walk.rec").write_bytes((folder / "walk.rec").read_bytes())
    (swapped / "cloud-0.pcd").write_bytes((folder / "cloud-0.pcd").read_bytes())
    # Sensor 1's cloud turned into the optical convention (x and y negated): its floor above it.
    points = mm.read_point_cloud(str(folder / "cloud-1.pcd")) * [-1.0, -1.0, 1.0]
    mm.write_point_cloud(swapped / "cloud-1.pcd", points)
    table = batch.run(tmp_path / "in", tmp_path / "out", layout="recordings", methods=["state"], workers=0)
    row = table.iloc[0]
    assert row["status"] == "failed"
    assert f"{swapped / 'cloud-1.pcd'} (sensor 1's cloud)" in row["reason"] and "convention" in row["reason"]
    assert not (tmp_path / "out" / "rigs" / "studio.json").exists()
