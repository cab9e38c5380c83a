"""Rigs that mix sensor models: a rig entry's "model", the server mapping each sensor's frames into
its output model by joint names (Kinect v2's 25 joints, Azure Kinect's 32), end to end over UDP on
127.0.0.1 through the real server; and `mvmocap calibrate --skeletons` across the two models."""

import json
import subprocess
import sys

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import io as formats
from mvmocap.sim import poses as synthetic

from conftest import azure_walk, running_server, serve_and_replay, skip_unless, truth_at_own_timestamps
from test_azure_json import write_offline_json

KV2, AZURE = mm.kinect_v2(), mm.azure_kinect()
ALIASES = {"SpineBase": "PELVIS", "SpineMid": "SPINE_NAVEL", "SpineShoulder": "SPINE_CHEST"}
# Sensor 1 (the Azure Kinect) a quarter turn round and 2 m to the side of sensor 0.
T_0_1 = mm.Transform(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), [2.0, 0.0, 2.0])


def test_joint_mapping_by_names_and_the_spine_aliases():
    to_azure = mm.joint_mapping(KV2, AZURE)
    assert to_azure.shape == (32,)
    for kv2_name, azure_name in {**ALIASES, "KneeLeft": "KNEE_LEFT", "ThumbRight": "THUMB_RIGHT"}.items():
        assert to_azure[AZURE.index(azure_name)] == KV2.index(kv2_name)
    assert sorted(AZURE.joint_names[n] for n in np.flatnonzero(to_azure < 0)) == [
        "CLAVICLE_LEFT", "CLAVICLE_RIGHT", "EAR_LEFT", "EAR_RIGHT", "EYE_LEFT", "EYE_RIGHT", "NOSE"]
    assert (mm.joint_mapping(AZURE, KV2) >= 0).all()


def test_a_rig_names_its_sensors_models(tmp_path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "mine.json").write_text(AZURE.to_json())
    rig = mm.Rig({0: mm.Transform(), 1: T_0_1, 2: mm.Transform()}, reference=0,
                 models={1: "azure_kinect", 2: "models/mine.json"})
    rig.save(str(tmp_path / "rig.json"))
    doc = json.loads((tmp_path / "rig.json").read_text())
    assert [s.get("model") for s in doc["sensors"]] == [None, "azure_kinect", "models/mine.json"]
    back = mm.Rig.load(str(tmp_path / "rig.json"))
    assert back.models == {1: "azure_kinect", 2: str(tmp_path / "models" / "mine.json")}  # from the rig's folder
    with pytest.raises(ValueError, match="models: sensor 4 has no pose"):
        mm.Rig({0: mm.Transform()}, models={4: "kinect_v2"})
    doc["sensors"][1]["model"] = 25
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(OSError, match=r"sensors\[1\]: \"model\" must be a skeleton model's name"):
        mm.Rig.load(str(tmp_path / "bad.json"))


def views(frames=40):
    """The truth in each model (metres, sensor 0's frame): Kinect v2's walk, and Azure Kinect's of
    the same body (its spine joints and face a little apart from Kinect v2's, as trackers differ)."""
    kv2 = synthetic.walking(frames) + [0.0, 0.0, 2.5]
    return kv2, azure_walk(frames)


def write_mixed_take(folder, frames=40):
    """Sensor 0 a Kinect v2 (CSV), sensor 1 an Azure Kinect (offline-processor JSON), one walk."""
    kv2, azure = views(frames)
    times = np.arange(frames) * 33333
    formats.write_skeleton_csv(folder / "kv2.csv", [formats.SkeletonTrack(
        times, np.zeros((frames, 1), np.int64), kv2[:, None], np.full((frames, 1, 25), 2, np.uint8), 0)],
        KV2.joint_names)
    seen_by_1 = T_0_1.inverse().apply(azure.reshape(-1, 3)).reshape(azure.shape)
    write_offline_json(folder / "azure.json", seen_by_1, times)
    return kv2, azure


def expected(kv2, azure, model):
    """The fused truth in `model`: a joint both models have, the mean of the two views; one only
    Azure Kinect has, its view alone."""
    other, own = (kv2, azure) if model is AZURE else (azure, kv2)
    other_model = KV2 if model is AZURE else AZURE
    mapping = mm.joint_mapping(other_model, model)
    out = own.copy()
    have = mapping >= 0
    out[:, have] = 0.5 * (own[:, have] + other[:, mapping[have]])
    return out


@pytest.mark.slow
@pytest.mark.e2e
@pytest.mark.parametrize("output", ["azure_kinect", "kinect_v2"])
def test_a_kinect_v2_and_an_azure_kinect_fuse_into_either_model(tmp_path, output):
    kv2, azure = write_mixed_take(tmp_path)
    mm.Rig({0: mm.Transform(), 1: T_0_1}, reference=0, models={0: "kinect_v2", 1: "azure_kinect"}).save(
        str(tmp_path / "rig.json"))
    # --latency 500: every frame of a replay that a loaded machine delays is in by then, none predicted
    out = serve_and_replay(["--model", output, "--rig", str(tmp_path / "rig.json"), "--method", "state",
                            "--latency", "500", "--record", str(tmp_path / "out.rec")],
                           [str(tmp_path / "kv2.csv"), str(tmp_path / "azure.json")])
    assert "sent 80 datagrams" in out
    times, _, positions, states = mm.read_recording(tmp_path / "out.rec").stack()
    model = AZURE if output == "azure_kinect" else KV2
    truth = expected(kv2, azure, model)
    assert positions.shape[2] == model.num_joints
    both = [f for f in range(len(positions)) if (states[f, 0] == 2).all()]
    assert len(both) >= 36
    # Each fused frame against the truth at its own timestamp: the two views it fused were captured then.
    at = truth_at_own_timestamps(times[both], np.arange(len(truth)) * 33333)
    error = np.abs(positions[both, 0] - truth[at]).max(axis=(1, 2))
    assert (error < 2e-4).all(), error  # float32 on the wire
    if model is AZURE:  # the face and clavicles: from the Azure Kinect alone
        only = [AZURE.index(n) for n in ("NOSE", "EYE_LEFT", "EAR_RIGHT", "CLAVICLE_LEFT")]
        np.testing.assert_allclose(positions[both][:, 0][:, only], azure[at][:, only], atol=2e-4)


@pytest.mark.slow
@pytest.mark.e2e
def test_a_sensor_sending_another_model_than_the_rig_says_is_rejected_and_named(tmp_path):
    write_mixed_take(tmp_path, frames=10)
    mm.Rig({0: mm.Transform(), 1: T_0_1}, reference=0, models={1: "kinect_v2"}).save(str(tmp_path / "rig.json"))
    with running_server("--rig", tmp_path / "rig.json", native=True) as server:
        done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "replay", str(tmp_path / "kv2.csv"),
                               str(tmp_path / "azure.json"), "--to", f"127.0.0.1:{server.port}", "--quiet"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
    assert "sensor 1: frames rejected (32 joints, its model 'kinect_v2' in the rig has 25)" in server.log


def test_calibrate_skeletons_across_models_writes_each_sensor_s_model(tmp_path):
    kv2, azure = write_mixed_take(tmp_path, frames=90)
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "calibrate", "--skeletons", str(tmp_path / "kv2.csv"),
                           str(tmp_path / "azure.json"), "--out", str(tmp_path / "rig.json")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "sensor models (fitted on the joints they share; the rig names each): 0 kinect_v2, 1 azure_kinect" in done.stdout
    rig = mm.Rig.load(str(tmp_path / "rig.json"))
    assert rig.models == {0: "kinect_v2", 1: "azure_kinect"}
    error = T_0_1.inverse() @ rig.poses[1]
    assert np.linalg.norm(error.translation) < 0.02
    assert np.degrees(np.arccos(np.clip((np.trace(error.rotation) - 1) / 2, -1, 1))) < 1.0


@pytest.mark.slow
@pytest.mark.e2e
def test_a_kinect_v2_client_and_an_azure_kinect_through_mvmocap_sensor(tmp_path):
    """The mixed rig as it runs: a Kinect v2 PC's client (`mm.SensorClient`) and an Azure Kinect
    PC's `mvmocap-sensor` (over the tests' fake SDK), one person standing, into the real server.
    Both capture at the same moments (the fake's epoch): the server groups only frames captured
    within --sync-window of each other."""
    import os
    import threading
    import time

    import fake_sdk

    skip_unless(fake_sdk.CC is not None, "needs a C compiler (cc or gcc) to build the fake SDK")
    sdk = fake_sdk.build(tmp_path / "sdk")
    frames = 90
    kv2, azure = views(1)
    T_world_1 = fake_sdk.k4a_pose(T_0_1)  # the Azure Kinect's own axes
    epoch = time.monotonic_ns() + 1_500_000_000
    script = fake_sdk.write_script(tmp_path / "s.txt", [
        ("frame", 1000 + i * 33333, [(5, fake_sdk.camera_mm(T_world_1, azure[0]), np.full(32, 2))])
        for i in range(frames)], epoch_ns=epoch)
    mm.Rig({0: mm.Transform(), 1: T_world_1}, reference=0, models={0: "kinect_v2", 1: "azure_kinect"}).save(
        str(tmp_path / "rig.json"))
    def kinect_v2_pc(port):
        with mm.SensorClient("127.0.0.1", int(port), 0) as client:
            for i in range(frames):
                due = epoch + i * 33_333_000
                time.sleep(max(0.0, (due - time.monotonic_ns()) / 1e9))
                client.send(kv2, np.full((1, 25), 2, np.uint8), timestamp_us=due // 1000)

    with running_server("--rig", tmp_path / "rig.json", "--model", "azure_kinect", "--method", "state", "--record",
                        tmp_path / "out.rec", native=True) as server:
        sensor = subprocess.Popen([mm.net.native_binary("mvmocap-sensor"), "--source", "k4a", "--sdk-dir", str(sdk),
                                   "--to", f"127.0.0.1:{server.port}", "--sensor-id", "1", "--frames", str(frames)],
                                  stderr=subprocess.PIPE, text=True,
                                  env=dict(os.environ, MVMOCAP_FAKE_K4A_SCRIPT=str(script)))
        client = threading.Thread(target=kinect_v2_pc, args=(server.port,))
        client.start()
        client.join(timeout=60)
        _, err = sensor.communicate(timeout=60)
        assert sensor.returncode == 0, err
        time.sleep(0.3)
    assert "rejected 0" in server.log
    _, _, positions, _ = mm.read_recording(tmp_path / "out.rec").stack()
    assert len(positions) >= frames - 3
    # The two sensors' mean where both models have the joint; the face and clavicles the Azure
    # Kinect's alone. (The first frames may come before both sensors have joined.)
    np.testing.assert_allclose(positions[3:, 0], np.repeat(expected(kv2, azure, AZURE), len(positions) - 3, 0),
                               atol=2e-4)
