import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import cli


def run(*args):
    return subprocess.run([sys.executable, "-m", "mvmocap.cli", *args], capture_output=True, text=True, timeout=120)


COMMANDS = [command.__name__.rsplit(".", 1)[1] for command in cli.COMMANDS]


@pytest.mark.parametrize("command", ["mvmocap", *COMMANDS])
def test_every_command_has_help_with_an_example(command, capfd):
    argv = ([] if command == "mvmocap" else [command]) + ["--help"]
    try:
        code = cli.main(argv)
    except SystemExit as done:
        code = done.code
    out = capfd.readouterr().out
    assert code == 0
    assert "usage: mvmocap" in out and "example" in out.lower(), out
    example = out[out.lower().rindex("example"):]  # the last example section: the command's own
    assert ("mvmocap " if command == "mvmocap" else f"mvmocap {command} ") in example, example


def test_every_command_is_in_the_top_level_help(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert all(command in out for command in COMMANDS)


def test_mvmocap_entry_point_is_installed():

    exe = str(Path(sys.executable).with_name("mvmocap"))
    r = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and mm.__version__ in r.stdout


def test_fuse_the_bundled_scene_as_json():
    r = run("fuse", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["frames"] == 150 and report["sensors"] == 3
    assert set(report["methods"]) == set(mm.methods())
    rows = report["methods"]
    # The sample's faults (stretched shins, a knee bent forwards) are what the physical terms see.
    assert rows["physical"]["leg_bone_error_mm"] < rows["state"]["leg_bone_error_mm"]
    assert rows["physical"]["mpjpe_mm"] < rows["state"]["mpjpe_mm"]


def test_fuse_table_and_save(tmp_path):
    out = tmp_path / "fused.npz"
    r = run("fuse", "--methods", "state,physical", "--save", str(out))
    assert r.returncode == 0, r.stderr
    assert "physical" in r.stdout and "MPJPE mm" in r.stdout
    with np.load(out) as data:
        assert data["fused_physical"].shape == (150, 25, 3)


def test_fuse_with_rigid_output(tmp_path):
    out = tmp_path / "fused.npz"
    r = run("fuse", "--methods", "state,robust", "--rigid", "--json", "--save", str(out))
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["methods"]
    assert list(rows) == ["state", "state rigid", "robust", "robust rigid"]
    assert rows["robust rigid"]["bone_error_mm"] < 1e-6 < rows["robust"]["bone_error_mm"]
    with np.load(out) as data:
        assert data["fused_state_rigid"].shape == (150, 25, 3)


def test_profile_command(tmp_path):
    from mvmocap.cli.common import bundled_scene
    out = tmp_path / "me.json"
    r = run("profile", str(bundled_scene()), "--out", str(out))
    assert r.returncode == 0, r.stderr
    profile = mm.BodyProfile.load(str(out))
    assert abs(profile.bone_lengths[mm.kinect_v2().index("AnkleRight")] - 0.40) < 0.01
    # Every sensor's frames pooled: each bone from (nearly) three times the frames.
    r = run("profile", str(bundled_scene()), "--sensor", "all", "--out", str(out))
    assert r.returncode == 0, r.stderr
    pooled = mm.BodyProfile.load(str(out))
    assert abs(pooled.bone_lengths[mm.kinect_v2().index("AnkleRight")] - 0.40) < 0.01
    assert sum(pooled.bone_frames) > 2 * sum(profile.bone_frames)
    for sensor, message in (("left", "--sensor: a sensor number or 'all', not 'left'"),
                            ("7", "--sensor: 7 is not a sensor of this scene (0..2)")):
        r = run("profile", str(bundled_scene()), "--sensor", sensor, "--out", str(tmp_path / "x.json"))
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
        assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("args, message", [
    (["fuse", "/nonexistent.npz"], "scene file not found"),
    (["fuse", "--methods", "median"], "unknown method 'median'"),
    (["fuse", "--profile", "/nonexistent.json"], "cannot open body profile"),
    (["profile", "/nonexistent.npz", "--out", "x.json"], "scene file not found"),
])
def test_errors_are_one_clear_line(args, message):
    r = run(*args)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_scene_file(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, positions=np.zeros((3, 25, 3)))
    r = run("fuse", str(bad))
    assert r.returncode == 2 and "'states'" in r.stderr


def test_evaluate_a_scene_against_its_truth():
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "evaluate", str(mm_sample()), "--json"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)["methods"]
    assert {"state", "physical", "sensor 0", "sensor 1", "sensor 2"} <= set(rows)
    # The table-occluded sensor alone is the worst at the legs; fusion with physical terms the best.
    assert rows["sensor 2"]["leg_bone_error_mm"] > rows["physical"]["leg_bone_error_mm"]
    assert rows["physical"]["mpjpe_mm"] < rows["state"]["mpjpe_mm"]


def mm_sample():
    from mvmocap.cli.common import bundled_scene

    return bundled_scene()


def test_replay_and_evaluate_refuse_files_without_frames(tmp_path):
    """A CSV with only its header, an NTU file of no frames, an empty recording: one clear line each."""
    model = mm.kinect_v2()
    header = ["sensor_id", "timestamp_us", "body_id"] + [f"{j}_{a}" for j in model.joint_names
                                                          for a in ("x", "y", "z", "state")]
    (tmp_path / "empty.csv").write_text(",".join(header) + "\n")
    (tmp_path / "S001C001P001R001A001.skeleton").write_text("0\n")
    mm.RecordingWriter(str(tmp_path / "empty.rec")).close()
    (tmp_path / "p.json").write_text(mm.BodyProfile(model, np.full(25, 0.3)).to_json())
    for name in ("empty.csv", "S001C001P001R001A001.skeleton"):
        r = run("replay", str(tmp_path / name), "--to", "127.0.0.1:9", "--quiet")
        assert r.returncode == 2 and f"{name}: holds no frames, nothing to send" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    r = run("evaluate", str(tmp_path / "empty.rec"), "--profile", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "the recording holds no frames" in r.stderr and "Traceback" not in r.stderr
