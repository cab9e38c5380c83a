"""The batch re-fusion of whole data sets: the NTU layout and its synthetic data set, the samples'
outputs, resuming, failures, and Dask (a LocalCluster, and a real scheduler with two workers)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import cli, io as formats
from mvmocap.io.ntu import read_ntu_skeleton, write_ntu_skeleton
from mvmocap.io.tracks import SkeletonTrack
from mvmocap.sim import ntu_dataset as ntu
from mvmocap.workflows import batch

from conftest import needs, write_sim_recording

NTU_3VIEW = Path(__file__).resolve().parents[3] / "shared" / "data" / "kinect" / "ntu-3view"
METHODS = ["state", "physical", "robust"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """8 samples in 2 setups; the 5th lacks a camera, the last has a malformed file."""
    folder = tmp_path_factory.mktemp("ntu")
    # lockstep cameras for now: the residual bounds below were set on them (free-running cameras,
    # paired by frame index as NTU's are, add their phases' motion: setup 2 comes out at 82 mm)
    ntu.write_synthetic(folder, setups=2, performers=2, actions=2, frames=60, timing="lockstep")
    return folder


@pytest.fixture(scope="module")
def in_process(dataset, tmp_path_factory):
    """The batch run here, without Dask: the reference the other runs must equal."""
    out = tmp_path_factory.mktemp("in-process")
    return out, batch.run(dataset, out, methods=METHODS, workers=0)


def outputs_of(out: Path) -> dict:
    """Every sample's arrays and summary row (without its timings)."""
    result = {}
    for npz in sorted((out / "samples").rglob("*.npz")):
        with np.load(npz) as z:
            result[npz.stem] = {k: z[k] for k in z.files}
    for js in sorted((out / "samples").rglob("*.json")):
        row = json.loads(js.read_text())
        result[js.stem + ".json"] = {k: v for k, v in row.items() if k not in ("seconds", "fusion_seconds")}
    return result


def assert_same_outputs(a: Path, b: Path) -> None:
    oa, ob = outputs_of(a), outputs_of(b)
    assert oa.keys() == ob.keys()
    for name in oa:
        if name.endswith(".json"):
            assert oa[name] == ob[name], name
        else:
            assert oa[name].keys() == ob[name].keys()
            for key in oa[name]:
                np.testing.assert_array_equal(oa[name][key], ob[name][key], err_msg=f"{name} {key}")


def test_the_ntu_writer_writes_what_the_reader_reads(tmp_path):
    rng = np.random.default_rng(0)
    positions = rng.uniform(-1, 1, (4, 2, 25, 3)) + [0, 0, 3]
    states = rng.integers(0, 3, (4, 2, 25)).astype(np.uint8)
    ids = np.array([[7, 9], [7, -1], [7, 9], [-1, -1]])
    write_ntu_skeleton(tmp_path / "S001C002P003R001A004.skeleton", SkeletonTrack(np.arange(4) * 33333, ids, positions,
                                                                                   states, 2))
    back = read_ntu_skeleton(tmp_path / "S001C002P003R001A004.skeleton")
    assert back.body_ids.tolist() == [[7, 9], [7, -1], [7, 9], [-1, -1]]
    seen = back.body_ids >= 0
    np.testing.assert_array_equal(back.states[seen], states[seen])
    tracked = seen[..., None] & (states > 0)
    np.testing.assert_allclose(back.positions[tracked], positions[tracked], rtol=1e-6)
    assert formats.parse_name("x/S001C002P003R001A004.skeleton") == formats.NtuName(1, 2, 3, 1, 4)
    assert formats.parse_name("S001C002P003R001A004.skeleton").sample == "S001P003R001A004"
    assert formats.parse_name("notes.skeleton") is None


def test_the_synthetic_data_set_has_the_ntu_layout(dataset):
    samples = batch.find_samples(dataset)
    assert [s.name for s in samples][:2] == ["S001P001R001A001", "S001P001R001A002"]
    assert {s.setup for s in samples} == {"S001", "S002"} and len(samples) == 8
    assert sorted(len(s.files) for s in samples) == [2] + [3] * 7  # one sample lacks a camera
    with pytest.raises(ValueError, match=r"S002C003P002R001A002\.skeleton:\d+: "):
        read_ntu_skeleton(dataset / "S002C003P002R001A002.skeleton")


def test_a_batch_fuses_every_sample_and_records_the_failed_one(in_process, dataset):
    out, table = in_process
    assert len(table) == 8 and list(table["sample"]) == sorted(table["sample"])
    failed = table[table["status"] == "failed"]
    assert list(failed["sample"]) == ["S002P002R001A002"]
    assert "S002C003P002R001A002.skeleton" in failed["reason"].iloc[0]
    ok = table[table["status"] == "ok"]
    assert (ok["frames"] == 60).all() and (ok["persons"] == 1).all()
    assert sorted(ok["sensors_used"].tolist()) == [2] + [3] * 6  # the sample without a camera: fused from two
    # The simulator's errors: on the whole, robust keeps the legs steadier than state.
    assert ok["robust_leg_spread_mm"].median() < ok["state_leg_spread_mm"].median()
    # The rig from skeletons: residuals of 70-77 mm (the simulator's view errors), each camera
    # 5-24 cm and 2.3-4.1 degrees from the truth.
    assert ((ok["calibration_residual_mm"] > 60) & (ok["calibration_residual_mm"] < 80)).all()
    for setup in (1, 2):
        rig, true = mm.Rig.load(str(out / "rigs" / f"S00{setup}.json")), dict(zip((2, 1, 3), ntu.synthetic_rig(setup)))
        for camera in (2, 3):
            error = (true[1].pose.inverse() @ true[camera].pose).inverse() @ rig.poses[camera]
            angle = np.degrees(np.arccos(np.clip((np.trace(error.rotation) - 1) / 2, -1, 1)))
            assert np.linalg.norm(error.translation) < 0.30 and angle < 5.0, (setup, camera)
    with np.load(out / "samples" / "S001" / "S001P001R001A001.npz") as z:
        assert z["positions_physical"].shape == (60, 1, 25, 3) and z["states_robust"].shape == (60, 1, 25)
        assert z["sensors"].tolist() == [1, 2, 3] and z["confidence_state"].dtype == np.float32
    # The summary as written: Parquet partitioned by setup, the report and its plot beside it.
    assert sorted(p.name for p in (out / "summary").iterdir()) == ["setup=S001", "setup=S002"]
    back = batch.read_summary(out)
    assert back["sample"].tolist() == table["sample"].tolist()
    np.testing.assert_allclose(back["physical_leg_spread_mm"], table["physical_leg_spread_mm"])
    report = (out / "report.md").read_text()
    assert "8 (7 fused, 1 failed)" in report and "S002P002R001A002" in report
    assert (out / "measures.png").stat().st_size > 1000
    rig = mm.Rig.load(str(out / "rigs" / "S001.json"))
    assert sorted(rig.poses) == [1, 2, 3]
    fits = json.loads((out / "rigs" / "S001.calibration.json").read_text())
    assert fits["reference"] == 1 and len(fits["samples"]) == 4 and fits["cameras"]["2"]["rms_m"] > 0


def test_a_sample_equals_the_same_fusion_done_by_hand(tmp_path):
    """Two takes that start standing (the clip's first frames): the batch's profile comes from the
    views' still frames (BodyProfile.from_views), which here differs from one of every frame."""
    data, out = tmp_path / "ntu", tmp_path / "out"
    data.mkdir()
    for action in (1, 2):
        for camera, track in ntu.synthetic_take(ntu.synthetic_rig(1), action, 1, frames=90, start=0, seed=action).items():
            write_ntu_skeleton(data / formats.NtuName(1, camera, 1, 1, action).file_name(), track)
    assert (batch.run(data, out, methods=["physical"], workers=0)["status"] == "ok").all()
    tracks = {c: read_ntu_skeleton(data / f"S001C00{c}P001R001A001.skeleton", sensor_id=c) for c in (1, 2, 3)}
    rig = mm.Rig.load(str(out / "rigs" / "S001.json"))
    views = np.stack([rig.poses[c].apply(np.nan_to_num(tracks[c].positions[:, 0]).reshape(-1, 3)).reshape(-1, 25, 3)
                      for c in (1, 2, 3)], axis=1)
    states = np.stack([tracks[c].states[:, 0] for c in (1, 2, 3)], axis=1)
    model = mm.kinect_v2()
    profile = mm.BodyProfile.from_views(views, states, model, allow_partial=True)
    every = mm.BodyProfile.measure(np.where(states[..., None] > 0, views, np.nan).reshape(-1, 25, 3),
                                   states.reshape(-1, 25), model, min_frames=10, allow_partial=True)
    knee = model.index("KneeRight")
    assert 0 < profile.bone_frames[knee] < every.bone_frames[knee] / 2  # the standing start only
    assert np.nanmax(np.abs(profile.bone_lengths - every.bone_lengths)) > 0.005
    by_hand = mm.Fuser(model, profile, "physical").fuse_batch(views, states)
    with np.load(out / "samples" / "S001" / "S001P001R001A001.npz") as z:
        np.testing.assert_allclose(z["positions_physical"][:, 0], by_hand.positions, atol=1e-6)
        np.testing.assert_array_equal(z["states_physical"][:, 0], by_hand.states)


def test_a_batch_resumes_where_it_stopped(in_process, dataset, tmp_path):
    out, _ = in_process
    copy = tmp_path / "out"
    subprocess.run(["cp", "-a", str(out), str(copy)], check=True)
    (copy / "samples" / "S001" / "S001P002R001A001.json").unlink()  # as if killed before it was written
    npz = copy / "samples" / "S002" / "S002P001R001A002.npz"
    npz.write_bytes(npz.read_bytes()[:100])  # damaged
    kept = copy / "samples" / "S001" / "S001P001R001A001.json"
    stamp = kept.stat().st_mtime_ns
    lines = []
    batch.run(dataset, copy, methods=METHODS, workers=0, log=lines.append)
    assert lines[0] == "8 samples in 2 setups: 6 done before, 2 to fuse"
    assert kept.stat().st_mtime_ns == stamp
    assert_same_outputs(out, copy)
    # Asking for a method the earlier run did not fuse fuses every sample again, but the failed one.
    lines.clear()
    batch.run(dataset, copy, methods=METHODS + ["average"], workers=0, log=lines.append)
    assert lines[0] == "8 samples in 2 setups: 1 done before, 7 to fuse"
    lines.clear()
    batch.run(dataset, copy, methods=["state"], workers=0, retry_failed=True, log=lines.append)
    assert lines[0] == "8 samples in 2 setups: 7 done before, 1 to fuse"


def test_a_take_whose_views_share_no_body_fails_with_its_reason(dataset):
    tracks = {c: read_ntu_skeleton(dataset / f"S001C00{c}P001R001A001.skeleton", sensor_id=c) for c in (1, 2)}
    far = {1: mm.Transform(), 2: mm.Transform(np.eye(3), [5.0, 0.0, 0.0])}
    with pytest.raises(ValueError, match="no body seen by two sensors at once"):
        batch.fuse_sample(tracks, far, mm.kinect_v2(), ["state"])


def test_two_people_are_fused_apart(dataset):
    """Two bodies in every camera (the second 1 m to the side): two persons, each its own."""
    tracks = {}
    for c in (1, 2, 3):
        t = read_ntu_skeleton(dataset / f"S001C00{c}P001R001A001.skeleton", sensor_id=c)
        shifted = t.positions + [1.0, 0.0, 0.0]
        second = np.where(t.body_ids >= 0, t.body_ids + 1, -1)  # no second body where the frame was dropped
        tracks[c] = SkeletonTrack(t.times_us, np.concatenate([t.body_ids, second], axis=1),
                                  np.concatenate([t.positions, shifted], axis=1), np.concatenate([t.states] * 2, axis=1), c)
    poses = {c: mm.Transform() for c in (1, 2, 3)}  # every camera at the origin: the same views
    result = batch.fuse_sample(tracks, poses, mm.kinect_v2(), ["state"])
    assert result["measures"]["persons"] == 2 and result["arrays"]["person_sensors"].all()
    p = result["arrays"]["positions_state"]
    np.testing.assert_allclose(np.nanmean(p[:, 1] - p[:, 0], axis=(0, 1)), [1.0, 0.0, 0.0], atol=1e-3)


def test_per_take_calibration_writes_a_rig_per_sample(dataset, tmp_path):
    table = batch.run(dataset, tmp_path, methods=["state"], workers=0, calibrate_per="take", limit=2)
    assert len(table) == 2 and (table["status"] == "ok").all()
    assert sorted(p.name for p in (tmp_path / "rigs" / "S001").glob("*.json")) == [
        "S001P001R001A001.calibration.json", "S001P001R001A001.json",
        "S001P001R001A002.calibration.json", "S001P001R001A002.json"]


def test_the_recordings_layout(tmp_path):
    """Server recordings with their rig beside them; a folder without one is calibrated from its
    recordings' skeletons; one whose clouds are bad fails, naming the file, and the others go on."""
    from mvmocap import sim
    from mvmocap.sim import poses as synthetic

    truth = synthetic.walking(40)
    rig = sim.ring_of_sensors(2, seed=1)
    for sensor in rig:
        sensor.errors = sim.LITERATURE  # small errors: the views agree to within 15 cm
    for folder in ("lab/day1", "lab/day2", "lab/day3"):
        (tmp_path / folder).mkdir(parents=True)
        write_sim_recording(tmp_path / folder / "take.rec", sim.simulate(truth, rig, seed=3))
    mm.Rig({s.sensor_id: s.pose for s in rig}).save(str(tmp_path / "lab/day1/rig.json"))
    for s in (0, 1):  # day3's clouds: a few points each, not a depth view
        mm.write_point_cloud(tmp_path / f"lab/day3/cloud-{s}.pcd", np.random.default_rng(s).normal(size=(50, 3)))
    lines = []
    table = batch.run(tmp_path / "lab", tmp_path / "out", layout="recordings", methods=["state", "physical"],
                      workers=0, log=lines.append)
    assert table["sample"].tolist() == ["day1-take", "day2-take", "day3-take"]
    assert table["setup"].tolist() == ["day1", "day2", "day3"]
    given, fitted, failed = table.iloc[0], table.iloc[1], table.iloc[2]
    assert given["status"] == "ok" and given["frames"] == 40 and given["sensors"] == "0,1"
    assert given["view_disagreement_mm"] < 55  # the true rig: the views agree to the simulator's noise (41 mm)
    assert not (tmp_path / "out/rigs/day1.json").exists()  # its own rig served
    # day2: no rig beside it, no clouds: its rig from its skeletons.
    assert fitted["status"] == "ok" and fitted["sensors"] == "0,1"
    report = json.loads((tmp_path / "out/rigs/day2.calibration.json").read_text())
    assert report["method"] == "skeletons" and "clouds" not in report and report["samples"] == ["day2-take"]
    assert fitted["calibration_residual_mm"] == pytest.approx(report["cameras"]["1"]["rms_m"] * 1000)
    assert fitted["view_disagreement_mm"] < given["view_disagreement_mm"] + 20
    assert any(line.startswith("day2: rig from 1 samples' skeletons") for line in lines)
    # day3: its clouds are bad: the setup fails, naming the file.
    assert failed["status"] == "failed" and "calibration failed" in failed["reason"]
    assert str(tmp_path / "lab/day3/cloud-0.pcd") in failed["reason"] and "50 valid points" in failed["reason"]
    assert not (tmp_path / "out/rigs/day3.json").exists()


def test_the_recordings_layout_names_each_sensors_cloud(tmp_path):
    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "take.rec").write_bytes(b"")
    for name in ("cloud-0.pcd", "cloud-12.PLY", "cloud-x.pcd", "clouds-1.pcd", "cloud-3.txt"):
        (folder / name).write_text("")
    sample, = batch.find_samples(folder, "recordings")
    assert sample.rig is None and sample.problem is None
    assert sample.clouds == {0: str(folder / "cloud-0.pcd"), 12: str(folder / "cloud-12.PLY")}
    (folder / "cloud-0.ply").write_text("")  # one sensor, two clouds
    sample, = batch.find_samples(folder, "recordings")
    assert "sensor 0 has two clouds" in sample.problem and "cloud-0.ply" in sample.problem
    (folder / "rig.json").write_text("{}")  # a rig beside it: no calibration, the clouds unused
    sample, = batch.find_samples(folder, "recordings")
    assert sample.rig == str(folder / "rig.json") and sample.clouds == {} and sample.problem is None


def test_the_command_line(dataset, tmp_path, capsys):
    assert cli.main(["batch", str(dataset), "--out", str(tmp_path), "--workers", "0", "--method", "state",
                     "physical", "--limit", "3", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "3 samples: 3 fused, 0 failed" in out and re.search(r"physical\s+\d+\.\d+", out)
    assert cli.main(["batch", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    assert "input: not a folder" in capsys.readouterr().err
    assert cli.main(["batch", str(dataset), "--out", str(tmp_path), "--method", "fastest"]) == 2
    assert "unknown method 'fastest'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_local_cluster_of_two_workers_equals_the_batch_in_process(in_process, dataset, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        table = mm.batch.run(dataset, tmp_path, methods=METHODS, client=client)
    assert list(table["status"]) == list(in_process[1]["status"])
    assert_same_outputs(in_process[0], tmp_path)


@needs(NTU_3VIEW.is_dir(), f"needs the real NTU three-camera takes in {NTU_3VIEW}")
def test_the_real_three_camera_takes(tmp_path):
    """The jump-up triple as a one-sample data set, then both takes of the setup (one rig from both)."""
    one, both = tmp_path / "one", tmp_path / "both"
    for folder, pattern in ((one, "*A027.skeleton"), (both, "*.skeleton")):
        folder.mkdir()
        for path in NTU_3VIEW.glob(pattern):
            (folder / path.name).symlink_to(path)
    jump = batch.run(one, tmp_path / "out-one", methods=METHODS, workers=0).iloc[0]
    assert jump["sample"] == "S001P007R001A027" and jump["status"] == "ok" and jump["frames"] == 65
    assert jump["sensors"] == "1,2,3" and jump["persons"] == 1
    # Calibrated on its own frames, each camera's fit within Kinect noise (the cameras are 3-4 cm apart).
    fits = json.loads((tmp_path / "out-one" / "rigs" / "S001.calibration.json").read_text())
    assert fits["samples"] == ["S001P007R001A027"]
    assert all(10 < fits["cameras"][c]["rms_m"] * 1000 < 60 for c in ("2", "3"))
    # What the fusion does on real Kinect data: robust steadies the legs, state less so.
    assert jump["robust_leg_spread_mm"] < jump["state_leg_spread_mm"] < jump["views_leg_spread_mm"]
    table = batch.run(both, tmp_path / "out-both", methods=METHODS, workers=0)
    assert table["sample"].tolist() == ["S001P007R001A001", "S001P007R001A027"]
    assert (table["status"] == "ok").all() and table["frames"].tolist() == [90, 65]
    fits = json.loads((tmp_path / "out-both" / "rigs" / "S001.calibration.json").read_text())
    assert fits["samples"] == ["S001P007R001A001", "S001P007R001A027"] and fits["cameras"]["2"]["takes"] == 2


def _dask(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, **kwargs)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


@pytest.mark.slow
@pytest.mark.e2e
def test_a_real_scheduler_and_two_workers_survive_a_lost_worker_and_a_killed_client(tmp_path):
    """`dask scheduler` and two `dask worker`s on 127.0.0.1; `mvmocap batch --scheduler` runs through them.
    One worker killed mid-batch: the batch still completes. The client killed mid-batch: the next
    run fuses only what was left. Both equal the batch in process."""
    data = tmp_path / "ntu"
    ntu.write_synthetic(data, setups=2, performers=3, actions=4, frames=100, malformed=False)
    reference = tmp_path / "reference"
    batch.run(data, reference, methods=METHODS, workers=0)
    total = len(batch.find_samples(data))
    scheduler_file = tmp_path / "scheduler.json"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                      str(scheduler_file))
    workers = []
    try:
        _wait_for(scheduler_file.exists, 60, "the scheduler")
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [_dask("worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                         "--name", f"w{i}") for i in range(2)]
        from distributed import Client

        with Client(address) as client:
            client.wait_for_workers(2, timeout=60)
        command = [sys.executable, "-m", "mvmocap.cli", "batch", str(data), "--method", *METHODS, "--scheduler", address,
                   "--quiet"]
        lost = tmp_path / "lost-worker"

        def done(out: Path) -> int:
            # A worker killed mid-write may leave a hidden temporary file: not a row.
            return len([p for p in (out / "samples").rglob("*.json") if not p.name.startswith(".")]) \
                if (out / "samples").exists() else 0

        run = subprocess.Popen(command + ["--out", str(lost)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(lambda: done(lost) >= 4, 120, "the first samples")
        _stop(workers[0])
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
        assert f"{total} samples: {total} fused, 0 failed" in out
        assert done(lost) == total
        assert_same_outputs(reference, lost)

        killed = tmp_path / "killed-client"
        first = subprocess.Popen(command + ["--out", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                 start_new_session=True)
        _wait_for(lambda: done(killed) >= total // 3, 120, "a third of the samples")
        _stop(first)
        time.sleep(1.0)  # a task already running on the worker when its client died may still finish
        finished = {p: p.stat().st_mtime_ns for p in (killed / "samples").rglob("*.json") if not p.name.startswith(".")}
        assert 0 < len(finished) < total
        again = subprocess.run(command + ["--out", str(killed)], capture_output=True, text=True, timeout=300)
        assert again.returncode == 0, again.stderr
        assert f"{total} samples in 2 setups: {len(finished)} done before, {total - len(finished)} to fuse" in again.stderr
        assert all(p.stat().st_mtime_ns == t for p, t in finished.items())  # not fused again
        assert_same_outputs(reference, killed)
    finally:
        for w in workers:
            _stop(w)
        _stop(scheduler)
