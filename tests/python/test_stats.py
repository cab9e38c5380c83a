"""mvmocap.stats and `mvmocap stats`: real sensors' error statistics, checked on takes whose errors
are known (made by hand or by the simulator), and on the real NTU takes where they are present."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import sim
from mvmocap.analysis import stats
from mvmocap.sim import ntu_dataset as ntu, poses as synthetic

from conftest import needs, write_sim_recording

NTU_3VIEW = Path(__file__).resolve().parents[3] / "shared" / "data" / "kinect" / "ntu-3view"


def still_take(frames=40, sensors=3):
    """A person standing 3 m in front of `sensors` sensors that all sit at the origin (identity
    poses): every view is the same skeleton, every joint Tracked."""
    body = synthetic.place(synthetic.pose(), position=(0.0, 0.0, 3.0))
    positions = np.repeat(np.repeat(body[None, None], frames, axis=0), sensors, axis=1).astype(float)
    states = np.full(positions.shape[:3], 2, np.uint8)
    return stats.TakeViews(positions, states, list(range(sensors)), [mm.Transform()] * sensors)


def test_states_shares_and_spells_are_counted(model):
    take = still_take(frames=50)
    wrist = model.index("WristLeft")
    take.states[10:14, 0, wrist] = 1   # a spell of 4 frames
    take.states[30:32, 0, wrist] = 1   # and one of 2
    take.states[5:8, 1, wrist] = 0     # lost for 3 frames on another sensor
    out = stats.measure(take, model)["states"]["WristLeft"]
    assert out["inferred"] == pytest.approx(6 / 150)
    assert out["inferred_run_frames"] == pytest.approx(3.0)
    assert out["not_tracked"] == pytest.approx(3 / 150) and out["not_tracked_run_frames"] == pytest.approx(3.0)
    assert stats.measure(take, model)["states"]["Head"]["inferred"] == 0.0


def test_a_view_off_by_a_known_amount_and_a_swapped_view_are_measured(model):
    take = still_take()
    take.positions[:, 2] += [0.05, 0.0, 0.0]         # sensor 2 places everything 5 cm to the side
    mirror = model.mirror_joints()
    take.positions[:10, 1] = take.positions[:10, 1][:, mirror]   # sensor 1 swaps left and right at first
    out = stats.measure(take, model)
    assert out["swaps"]["1"]["swapped"] == pytest.approx(10 / 40)
    assert out["swaps"]["0"]["swapped"] == 0.0 and out["swaps"]["2"]["swapped"] == 0.0
    # Sensor 2 is 50 mm from the others' median, sensors 0 and 1 25 mm from theirs (the median of
    # two views is their mean): the spine's median over the three, 25 mm.
    assert out["spread_mm"]["by_joint"]["SpineMid"] == pytest.approx(25.0, abs=1e-6)
    assert out["spread_mm"]["by_distance"][3][3] > 0   # 3.0-3.5 m: where the person is
    # The bones keep their lengths: no spread, no stretch.
    assert out["bones"]["HipLeft-KneeLeft"]["tracked_spread_mm"] == pytest.approx(0.0, abs=1e-9)


def test_a_longer_inferred_bone_is_seen_as_stretched(model):
    take = still_take()
    knee, ankle = model.index("KneeLeft"), model.index("AnkleLeft")
    shin = take.positions[:20, :, ankle] - take.positions[:20, :, knee]
    take.positions[:20, :, ankle] = take.positions[:20, :, knee] + 1.1 * shin
    take.states[:20, :, ankle] = 1
    row = stats.measure(take, model)["bones"]["KneeLeft-AnkleLeft"]
    assert row["inferred_stretch"] == pytest.approx(0.10, abs=1e-9)


def test_the_fitted_simulator_is_slow_where_the_literature_s_is_white(model):
    """Frame to frame, the fitted model's joints move a few mm (as a real Kinect's) while the
    literature's white noise jumps by centimetres; between views the fitted model's hands and feet
    lie farther apart than its torso, as real ones do."""
    def take(errors):
        rig = ntu.synthetic_rig(1)
        for s in rig:
            s.errors = errors
        return stats.summary(stats.of_take(ntu.synthetic_take(rig, 1, 1, frames=75, seed=3, start=0)))

    fitted, white = take(sim.KINECT_V2), take(sim.LITERATURE)
    assert fitted["jitter torso, mm"] < 0.2 * white["jitter torso, mm"]
    assert fitted["spread feet, mm"] > 1.5 * fitted["spread torso, mm"]
    assert white["spread feet, mm"] < 1.3 * white["spread torso, mm"]


def test_one_sensor_gives_the_single_view_figures_only(model):
    take = still_take(sensors=1)
    out = stats.measure(take, model)
    assert "spread_mm" not in out and "swaps" not in out and "jitter_mm" in out


def run(*args, expect=0):
    done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "stats", *args], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == expect, done.stderr
    return done


def test_the_command_line(tmp_path, model):
    ntu.write_synthetic(tmp_path / "set", setups=1, performers=1, actions=2, frames=60, missing_every=0,
                        malformed=False)
    out = run(str(tmp_path / "set"), "--json", str(tmp_path / "stats.json")).stdout
    assert "== S001P001R001A001 (calibrated on its own skeletons)" in out and "== all 2 takes pooled" in out
    assert "spread between views" in out and "left/right swapped" in out and "KneeLeft-AnkleLeft" in out
    doc = json.loads((tmp_path / "stats.json").read_text())
    assert set(doc["takes"]) == {"S001P001R001A001", "S001P001R001A002"} and "pooled" in doc
    assert doc["summary"]["spread between views, mm"] > 0
    # One file: one sensor's figures.
    one = sorted((tmp_path / "set").glob("*.skeleton"))[0]
    assert "(one sensor)" in run(str(one)).stdout
    # With a rig that lacks a sensor, and bad inputs: one line each.
    mm.Rig({1: mm.Transform(), 2: mm.Transform()}).save(str(tmp_path / "rig.json"))
    err = run(str(tmp_path / "set"), "--rig", str(tmp_path / "rig.json"), expect=2).stderr
    assert "no pose for sensor(s) 3" in err
    assert "not found" in run(str(tmp_path / "nothing.skeleton"), expect=2).stderr
    (tmp_path / "notes.txt").write_text("x")
    assert "not an NTU .skeleton file or a .rec recording" in run(str(tmp_path / "notes.txt"), expect=2).stderr


def test_a_recording_with_its_rig_beside_it(tmp_path):
    """A server recording of two sensors: measured in the rig beside it (`<name>.rig.json`)."""
    rig = sim.ring_of_sensors(2, seed=1)
    write_sim_recording(tmp_path / "take.rec", sim.simulate(synthetic.walking(60), rig, seed=3))
    mm.Rig({s.sensor_id: s.pose for s in rig}).save(str(tmp_path / "take.rig.json"))
    out = run(str(tmp_path / "take.rec"), "--json", str(tmp_path / "s.json")).stdout
    assert "== take (in its rig)" in out and "60 frames, sensors 0, 1" in out
    assert json.loads((tmp_path / "s.json").read_text())["summary"]["spread between views, mm"] > 0


@needs(NTU_3VIEW.is_dir(), f"needs the real NTU three-camera takes in {NTU_3VIEW}")
def test_the_real_takes(model):
    """What real Kinect v2s do: joints steady frame to frame, centimetres apart between views, hands
    and feet the worst; a fifth of the ankles and feet Inferred; nobody's view swapped."""
    from mvmocap.workflows import batch

    results = [stats.of_take(batch.read_tracks(s)[0]) for s in batch.find_samples(NTU_3VIEW)]
    real = stats.summary(stats.pool(results))
    assert real["jitter torso, mm"] < 10 and real["spread torso, mm"] > 20
    assert real["spread hands, mm"] > real["spread torso, mm"] and real["spread feet, mm"] > real["spread torso, mm"]
    assert 0.1 < real["inferred share, ankles and feet"] < 0.3
    assert real["left/right swapped, worst sensor"] == 0.0
