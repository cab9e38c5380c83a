"""`mvmocap demo` end to end at reduced size, and its determinism."""

import json
import subprocess
import sys

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.analysis import evaluate
from mvmocap.sim import mocap
from mvmocap.workflows import demo

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # the real binaries over real sockets


def test_the_demo_end_to_end(tmp_path):
    # Lockstep sensors for now: the server fuses the frames captured within --sync-window of each
    # other, so free-running sensors come out fused a sensor at a time (bench/timing.py), unlike
    # the in-process fusion of the same inputs that this test compares with.
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "demo", "--frames", "90", "--speed", "2",
                           "--timing", "lockstep", "--out", str(tmp_path / "out"), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert set(result) == {"methods", "frames", "runtime_s", "calibration", "outputs"} and result["frames"] == 90
    # The paper's two steps: every sensor from its skeletons, then ICP on the simulated depth views.
    for sensor, row in result["calibration"].items():
        assert row["status"] == "refined", (sensor, row)
        assert row["icp"]["error_m"] < 0.01 and row["icp"]["error_deg"] < 0.5, (sensor, row)
        assert row["skeletons"]["error_m"] > row["icp"]["error_m"]
    assert "after ICP" in done.stderr
    assert "MPJPE" in done.stderr  # the table goes to stderr with --json
    methods = result["methods"]
    assert {"state", "bone_length", "physical", "sensor 0", "server (physical, live)"} <= set(methods)
    for row in methods.values():
        assert row["mpjpe_mm"] > 0 and row["jitter_mm_s2"] > 0
    # What came back over UDP from the native server is the in-process fusion of the same inputs
    # (to float32 on the wire; a frame the server fused without a late sensor would differ).
    assert abs(methods["server (physical, live)"]["mpjpe_mm"] - methods["physical"]["mpjpe_mm"]) < 2.0
    for path in result["outputs"]:
        assert (tmp_path / "out").as_posix() in path
    outputs = {p.rsplit("/", 1)[1] for p in result["outputs"]}
    assert {"rig.json", "profile.json", "demo.rec", "fig10_leg_bones.png", "mpjpe_per_joint.png"} <= outputs
    rec = mm.read_recording(tmp_path / "out" / "demo.rec")
    assert rec.damage is None and (rec.sensor_ids == mm.FUSED_SENSOR_ID).sum() >= 85
    assert mm.Rig.load(str(tmp_path / "out" / "rig.json")).poses.keys() == {0, 1, 2}
    # `mvmocap evaluate` on the recording (no ground truth) sees the same fused leg bones.
    ev = subprocess.run([sys.executable, "-m", "mvmocap.cli", "evaluate", str(tmp_path / "out" / "demo.rec"),
                         "--profile", str(tmp_path / "out" / "profile.json"), "--rig", str(tmp_path / "out" / "rig.json"),
                         "--json"],
                        capture_output=True, text=True, timeout=60)
    assert ev.returncode == 0, ev.stderr
    rows = json.loads(ev.stdout)["methods"]
    assert set(rows) == {"fused", "sensor 0", "sensor 1", "sensor 2"}
    live = methods["server (physical, live)"]["leg_bone_error_mm"]
    assert abs(rows["fused"]["leg_bone_error_mm"] - live) < 0.5
    # The three views of the person, grouped and moved into the world as the server did, lie about
    # 19 cm apart on average (seed 0: 194 mm): the views' own errors, the table-occluded legs and
    # the mirrored views. The rig from skeletons alone, which minimises exactly this disagreement by
    # hiding part of the views' errors in the poses, gave 12 cm (122.7 mm); a broken grouping or rig
    # would move it far.
    report = json.loads(ev.stdout)
    assert report["disagreement_sensors"] == [0, 1, 2] and 150.0 < report["disagreement_mm"] < 240.0
    assert {row["model"] for row in rows.values()} == {"kinect_v2"}


def test_the_scene_is_determined_by_the_seed():
    clip = mocap.bundled_clip()
    a = demo.build_scene(clip, 3, seed=4, frames=60)[3]
    b = demo.build_scene(clip, 3, seed=4, frames=60)[3]
    c = demo.build_scene(clip, 3, seed=5, frames=60)[3]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.positions, y.positions)
        np.testing.assert_array_equal(x.timestamps_us, y.timestamps_us)
    assert not np.allclose(np.nan_to_num(a[0].positions), np.nan_to_num(c[0].positions))


def test_a_profile_from_every_sensor_is_closer_to_the_truth():
    """Each sensor's view of the body puts its bone lengths off; pooled over the sensors they
    average: the standing start pooled, or every still frame of the take pooled (the default, which
    needs no standing start), beats the paper's one sensor."""
    model = mm.kinect_v2()
    errors = {"one": [], "all": [], "still": []}
    for seed in range(4):
        truth, _, _, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), 3, seed)
        for how in errors:
            profile, _, _, truth_world = demo.profile_and_calibration(truth, outputs, model, profile_from=how)
            errors[how].append(evaluate.bone_error_mm(truth_world, model, profile))
    assert np.mean(errors["all"]) < 0.9 * np.mean(errors["one"])
    assert np.mean(errors["still"]) < np.mean(errors["one"])
    with pytest.raises(ValueError, match="profile_from: one of still, one, all|profile_from: one of one, all, still"):
        demo.profile_and_calibration(truth, outputs, model, profile_from="first")
