"""A whole rig from skeletons (mvmocap.calibration.skeleton_rig.fit_skeleton_rig): time offsets, pooled takes,
joint refinement and its report, on the simulator's NTU-like rigs whose true poses are known."""

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import io as formats
from mvmocap import sim
from mvmocap.sim import ntu_dataset as ntu
from mvmocap.workflows import calibrate

CAMERAS = (2, 1, 3)  # the synthetic rig's sensors, left to right
VOLUME = np.random.default_rng(0).uniform([-0.5, 0.0, -0.5], [0.5, 1.8, 0.5], (200, 3))  # where people are


def rig_of(setup=1, errors=sim.LITERATURE, capture_offsets_us=(0, 0, 0)):
    rig = ntu.synthetic_rig(setup)
    for sensor, offset in zip(rig, capture_offsets_us):  # phase 0: only the offsets set here
        sensor.errors, sensor.capture_offset_us, sensor.capture_phase_us = errors, offset, 0.0
    return rig


def pose_error_mm(fit, rig) -> dict:
    """Per calibrated camera, the median distance by which its pose misplaces points where people
    stand (world points seen from it)."""
    poses = {c: s.pose for s, c in zip(rig, CAMERAS)}
    out = {}
    for c in (2, 3):
        truth = poses[1].inverse() @ poses[c]
        seen = poses[c].inverse().apply(VOLUME)
        out[c] = float(np.median(np.linalg.norm(fit.poses[c].apply(seen) - truth.apply(seen), axis=-1)) * 1000)
    return out


def test_each_sensor_s_time_offset_is_found_and_removed():
    """C002 captures 12 ms after C001, C003 8 ms before: found within 4 ms (the shift that matches
    its frames to the reference's is the opposite), and the pose comes out nearer than without."""
    rig = rig_of(capture_offsets_us=(12_000, 0, -8_000))
    take = ntu.synthetic_take(rig, action=2, performer=1, frames=120, seed=1, start=0)  # a hop: fast legs
    fit = calibrate.fit_skeleton_rig([take], reference=1)
    offsets = {s: r["time_offset_ms"][0] for s, r in fit.report["sensors"].items()}
    assert offsets["2"] == pytest.approx(-12.0, abs=4.0) and offsets["3"] == pytest.approx(8.0, abs=4.0)
    unshifted = calibrate.fit_skeleton_rig([take], reference=1, max_offset_ms=0.0)
    assert sum(pose_error_mm(fit, rig).values()) < sum(pose_error_mm(unshifted, rig).values())


def test_a_person_standing_still_shows_no_time_offset(standing):
    """Without motion a time shift changes nothing: it is left at 0, not guessed."""
    rig = rig_of(capture_offsets_us=(12_000, 0, -8_000))
    body = standing - [0.0, 0.0, 2.5]
    outputs = sim.simulate(np.repeat(body[None], 90, axis=0), rig, seed=2)
    take = {c: formats.SkeletonTrack(np.arange(90) * 33333, np.zeros((90, 1), np.int64), o.positions[:, None],
                                     o.states[:, None], c) for o, c in zip(outputs, CAMERAS)}
    fit = calibrate.fit_skeleton_rig([take], reference=1)
    assert all(r["time_offset_ms"] == [0.0] for r in fit.report["sensors"].values())


def test_pooling_takes_beats_one_take_with_a_real_kinect_s_errors():
    """A real Kinect's view of a body is off by a different few degrees in every take, and a
    skeleton fit keeps what it sees: four takes pooled put the cameras nearer than one does."""
    one, pooled = [], []
    for setup in (1, 2, 3):
        rig = rig_of(setup, errors=sim.KINECT_V2)
        takes = [ntu.synthetic_take(rig, 1 + t % 2, 1 + t % 3, frames=75, seed=40 * setup + t, start=(0, 120)[t % 2])
                 for t in range(4)]
        one += pose_error_mm(calibrate.fit_skeleton_rig(takes[:1], reference=1), rig).values()
        pooled += pose_error_mm(calibrate.fit_skeleton_rig(takes, reference=1), rig).values()
    assert np.mean(pooled) < 0.8 * np.mean(one)


@pytest.mark.slow
def test_three_sensors_jointly_beat_pairs_with_the_reference():
    """Each sensor refitted to all the others' consensus: nearer, over eight rigs, than each fitted
    to the reference alone (with a real Kinect's errors)."""
    errors = {True: [], False: []}
    for setup in range(1, 9):
        rig = rig_of(setup, errors=sim.KINECT_V2)
        takes = [ntu.synthetic_take(rig, 1 + t % 2, 1 + t, frames=75, seed=7 * setup + t, start=(0, 120, 0)[t])
                 for t in range(3)]
        for jointly in errors:
            errors[jointly] += pose_error_mm(calibrate.fit_skeleton_rig(takes, reference=1, jointly=jointly),
                                             rig).values()
    assert np.mean(errors[True]) < np.mean(errors[False])


def test_the_report_and_a_sensor_that_cannot_be_fitted(model):
    rig = rig_of()
    takes = [ntu.synthetic_take(rig, 1, 1, frames=60, seed=s) for s in (1, 2)]
    lonely = dict(takes[1])
    lonely[9] = formats.SkeletonTrack(lonely[2].times_us, lonely[2].body_ids, lonely[2].positions, lonely[2].states, 9)
    del lonely[1]  # sensor 9 is never in a take with the reference
    fit = calibrate.fit_skeleton_rig(takes + [lonely], reference=1, skip_failed=True)
    assert set(fit.poses) == {1, 2, 3} and "never in a take with the reference" in fit.report["sensors"]["9"]["error"]
    row = fit.report["sensors"]["2"]
    assert row["takes"] == 2 and len(row["time_offset_ms"]) == 2  # the takes with the reference
    assert row["rms_m"] == pytest.approx(fit.poses[2].rms)
    assert 0 < row["rms_m"] < 0.06 and row["used"] <= row["correspondences"]
    assert set(fit.report["per_joint_median_mm"]) == set(model.joint_names)
    with pytest.raises(ValueError, match="sensor 9 is never in a take with the reference sensor 1"):
        calibrate.fit_skeleton_rig(takes + [lonely], reference=1)
    with pytest.raises(ValueError, match="no take with two sensors or more"):
        calibrate.fit_skeleton_rig([{1: takes[0][1]}])


def test_files_are_grouped_into_takes(tmp_path):
    rig = rig_of()
    paths = []
    for action in (1, 2):
        for camera, track in ntu.synthetic_take(rig, action, 1, frames=30, seed=action).items():
            paths.append(tmp_path / ntu.NtuName(1, camera, 1, 1, action).file_name())
            formats.write_ntu_skeleton(paths[-1], track)
    takes = calibrate.takes_of_files(paths)
    assert [sorted(t) for t in takes] == [[1, 2, 3], [1, 2, 3]]
    # Other files: one take until a sensor repeats.
    model = mm.kinect_v2()
    for name, sensor in (("a0", 0), ("a1", 1), ("b0", 0), ("b1", 1)):
        track = ntu.synthetic_take(rig, 1, 1, frames=30, seed=3)[1]
        formats.write_skeleton_csv(tmp_path / f"{name}.csv", [formats.SkeletonTrack(
            track.times_us, track.body_ids, track.positions, track.states, sensor)], model.joint_names)
    takes = calibrate.takes_of_files([tmp_path / f"{n}.csv" for n in ("a0", "a1", "b0", "b1")])
    assert [sorted(t) for t in takes] == [[0, 1], [0, 1]]
