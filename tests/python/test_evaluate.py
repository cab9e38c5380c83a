"""Measures of fused sequences, checked by hand and on a simulated scene."""

import json
import subprocess
import sys

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import sim
from mvmocap.analysis import evaluate
from mvmocap.sim import poses as synthetic


def test_measures_by_hand(model, standing, profile):
    truth = np.repeat(standing[None], 4, axis=0)
    shifted = truth + [0.0, 0.003, 0.004]  # 5 mm everywhere
    assert evaluate.mpjpe_mm(shifted, truth) == pytest.approx(5.0)
    per_joint = evaluate.mpjpe_mm(shifted, truth, per_joint=True)
    assert per_joint.shape == (25,) and np.allclose(per_joint, 5.0)
    assert evaluate.bone_error_mm(truth, model, profile) == pytest.approx(0.0, abs=1e-9)
    long_shin = truth.copy()
    long_shin[:, model.index("AnkleRight")] += [0.0, -0.02, 0.0]
    long_shin[:, model.index("FootRight")] += [0.0, -0.02, 0.0]
    bones = evaluate.bone_error_mm(long_shin, model, profile, per_bone=True)
    assert bones[("KneeRight", "AnkleRight")][0] == pytest.approx(20.0, abs=0.5)
    assert evaluate.bone_error_mm(long_shin, model, profile, evaluate.LEG_BONES) == pytest.approx(10.0, abs=0.3)
    # A joint moving with constant acceleration a: jitter = |a|.
    t = np.arange(10) / 30.0
    track = np.zeros((10, 25, 3))
    track[:, :, 0] = 0.5 * 2.0 * t[:, None] ** 2  # 2 m/s^2
    assert evaluate.jitter_mm_s2(track, 30.0) == pytest.approx(2000.0)
    two = np.stack([truth, shifted], axis=1)
    assert evaluate.disagreement_mm(two, np.full((4, 2, 25), 2)) == pytest.approx(5.0)


def test_compare_methods_on_a_simulated_scene(model, profile):
    walk = synthetic.walking(90)
    table = sim.Occluder((-0.6, 0.0, -1.3), (0.6, 0.75, -0.9))
    sensors = sim.ring_of_sensors(3, radius=2.5)
    out = sim.simulate(walk, sensors, occluders=[table], seed=3)
    world = np.stack([o.sensor.pose.apply(np.nan_to_num(o.positions).reshape(-1, 3)).reshape(o.positions.shape)
                      for o in out], axis=1)
    states = np.stack([o.states for o in out], axis=1)
    rows = evaluate.compare_methods(world, states, model, profile, truth=walk,
                                    methods=["average", "state", "physical"])
    assert set(rows) == {"average", "state", "physical", "sensor 0", "sensor 1", "sensor 2"}
    for row in rows.values():
        assert row["mpjpe_mm"] > 0 and row["jitter_mm_s2"] > 0 and 0 < row["tracked_fraction"] <= 1
    # Fusing three views beats the view whose legs the table hides (the middle one).
    assert rows["state"]["mpjpe_mm"] < rows["sensor 1"]["mpjpe_mm"]
    assert rows["physical"]["leg_bone_error_mm"] < rows["sensor 1"]["leg_bone_error_mm"]


@pytest.mark.parametrize("errors, gain", [("LITERATURE", 0.75), ("KINECT_V2", 0.95)])
def test_robust_fixes_what_confidence_cannot_see(model, profile, errors, gain):
    """Four sensors, one of them behind the person: it reports a mirrored skeleton all along. With
    the literature's white noise robust cuts the error by a quarter or more; with the errors of real
    Kinects (slow, a constant error per view that no weighting removes) by 5 % or more."""
    walk = synthetic.walking(90)
    sensors = sim.ring_of_sensors(3, radius=2.5) + sim.ring_of_sensors(1, radius=2.5, yaw_deg=180.0)
    sensors[-1].sensor_id = 3
    for s in sensors:
        s.errors = getattr(sim, errors)
    out = sim.simulate(walk, sensors, seed=2)
    assert out[-1].mirrored.all()
    world = np.stack([o.sensor.pose.apply(np.nan_to_num(o.positions).reshape(-1, 3)).reshape(o.positions.shape)
                      for o in out], axis=1)
    states = np.stack([o.states for o in out], axis=1)
    rows = evaluate.compare_methods(world, states, model, profile, truth=walk,
                                    methods=["state", "physical", "robust"], single_sensors=False)
    assert rows["robust"]["mpjpe_mm"] < gain * rows["physical"]["mpjpe_mm"]
    assert rows["robust"]["mpjpe_mm"] < gain * rows["state"]["mpjpe_mm"]
    if errors == "LITERATURE":  # with a real Kinect's errors robust's view switching makes it jumpier here
        # than state (not so in the demo's walk: half of state's jitter)
        assert rows["robust"]["jitter_mm_s2"] < rows["state"]["jitter_mm_s2"]
    # It needs no sensor positions; given, they change nothing.
    positions = np.array([o.sensor.pose.translation for o in out])
    given = evaluate.compare_methods(world, states, model, profile, truth=walk, sensor_positions=positions,
                                     methods=["robust"], single_sensors=False)
    assert given["robust"] == rows["robust"]


def test_recording_views_group_the_sensors_by_capture_time_and_move_them_into_the_world(tmp_path):
    """Two sensors with clocks seconds apart, sensor 1 a metre to the side in the rig and 1 cm off
    in its own estimate: 10 mm disagreement, every fused frame matched with both."""
    walk = synthetic.walking(20) + [0.0, 0.0, 2.5]
    st = np.full((1, 25), 2, np.uint8)
    rig = mm.Rig({0: mm.Transform(), 1: mm.Transform(np.eye(3), [1.0, 0.0, 0.0])}, reference=0)
    path = tmp_path / "two.rec"
    t0 = 1_700_000_000_000_000
    with mm.RecordingWriter(str(path)) as w:
        for f in range(20):
            capture = t0 + f * 33_333
            w.append(mm.encode_frame(0, f, capture - 5_000_000, walk[f][None], st), capture + 2_000)
            w.append(mm.encode_frame(1, f, capture + 7_000_000, walk[f][None] - [0.99, 0, 0], st), capture + 2_500)
            w.append(mm.encode_frame(mm.FUSED_SENSOR_ID, f, capture + 2_000, walk[f][None], st), capture + 3_000)
    rec = mm.read_recording(path)
    views, states, sensors = evaluate.recording_views(rec, rig)
    assert sensors == [0, 1] and views.shape == (20, 2, 25, 3)
    assert (states > 0).all()
    np.testing.assert_allclose(views[:, 0], walk, atol=1e-5)
    assert evaluate.disagreement_mm(views, states) == pytest.approx(10.0, abs=0.01)
    rig.save(str(tmp_path / "rig.json"))
    mm.BodyProfile.measure(walk, np.full((20, 25), 2, np.uint8), mm.kinect_v2()).save(str(tmp_path / "p.json"))
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "evaluate", str(path), "--rig", str(tmp_path / "rig.json"),
                           "--profile", str(tmp_path / "p.json"), "--json"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["disagreement_mm"] == pytest.approx(10.0, abs=0.01) and report["disagreement_sensors"] == [0, 1]


def test_a_recording_is_measured_in_each_sensor_s_own_model(tmp_path, capsys):
    """An Azure Kinect recording (32 joints, fused and sensor frames) against a Kinect v2 profile:
    measured on the joints of the same names, not on Kinect v2's indices; a sensor that never saw a
    body is a row of its own, not a traceback; positions of another model are refused."""
    from conftest import azure_walk
    from mvmocap import cli

    azure, kv2 = mm.azure_kinect(), mm.kinect_v2()
    walk = azure_walk(30)
    states = np.full((1, azure.num_joints), 2, np.uint8)
    with mm.RecordingWriter(str(tmp_path / "azure.rec")) as w:
        for f in range(30):
            t = 1_000_000 + f * 33333
            w.append(mm.encode_frame(0, f, t, walk[f][None], states), t + 2000)
            w.append(mm.encode_frame(1, f, t, np.zeros((0, azure.num_joints, 3)), np.zeros((0, azure.num_joints),
                                                                                          np.uint8)), t + 2000)
            w.append(mm.encode_frame(mm.FUSED_SENSOR_ID, f, t, walk[f][None], states), t + 3000)
    lengths = np.full(kv2.num_joints, np.nan)
    in_azure = mm.joint_mapping(azure, kv2)  # each Kinect v2 joint's Azure Kinect joint of the same name
    for parent, child in kv2.bones:  # the walk's own lengths, by name: 0 mm for every bone both models have
        lengths[child] = np.linalg.norm(walk[0, in_azure[child]] - walk[0, in_azure[parent]])
    mm.BodyProfile(kv2, lengths).save(str(tmp_path / "kv2.profile.json"))
    assert cli.main(["evaluate", str(tmp_path / "azure.rec"), "--profile", str(tmp_path / "kv2.profile.json"),
                     "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["methods"]
    assert rows["fused"]["model"] == rows["sensor 0"]["model"] == "azure_kinect"
    assert rows["fused"]["leg_bone_error_mm"] == pytest.approx(0.0, abs=1e-3)
    assert rows["sensor 1"]["note"] == "never saw a body" and np.isnan(rows["sensor 1"]["leg_bone_error_mm"])
    with pytest.raises(ValueError, match="positions: 32 joints per body, but the model 'kinect_v2' has 25"):
        evaluate.bone_error_mm(walk, kv2, mm.BodyProfile(kv2, lengths))
    with pytest.raises(ValueError, match="profile: a profile of 'kinect_v2' for positions of 'azure_kinect'"):
        evaluate.bone_error_mm(walk, azure, mm.BodyProfile(kv2, lengths))
