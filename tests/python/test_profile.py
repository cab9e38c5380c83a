import json

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic

from conftest import tracked


def test_measure_from_frames(model, standing):
    rng = np.random.default_rng(0)
    frames = standing + rng.normal(0, 0.005, size=(120, 25, 3))
    states = tracked(120, 25)
    states[:40, model.index("FootLeft")] = int(mm.TrackingState.INFERRED)
    profile = mm.BodyProfile.measure(frames, states, model)
    truth = np.array([np.nan] + [np.linalg.norm(standing[c] - standing[p]) for p, c in model.bones])
    assert np.isnan(profile.bone_lengths[0])
    np.testing.assert_allclose(profile.bone_lengths[1:], truth[1:], atol=0.006)
    assert profile.bone_frames[model.index("FootLeft")] == 80
    assert profile.bone_frames[model.index("KneeLeft")] == 120
    assert np.all(profile.bone_spread[1:] < 0.01)


def test_measure_refuses_too_few_frames(model, standing):
    states = tracked(8, 25)
    with pytest.raises(ValueError, match=r"too few frames .*need 10"):
        mm.BodyProfile.measure(np.broadcast_to(standing, (8, 25, 3)), states, model)
    with pytest.raises(ValueError, match=r"positions: expected shape \(F, N, 3\)"):
        mm.BodyProfile.measure(np.zeros((8, 24, 3)), states, model)


def test_save_load_is_human_readable(tmp_path, profile):
    p = mm.BodyProfile(profile.model, profile.bone_lengths)
    p.set_angle_range("knee_right_flexion", -5, 140)
    path = tmp_path / "me.profile.json"
    p.save(str(path))
    doc = json.loads(path.read_text())
    assert doc["model"] == "kinect_v2"
    assert doc["bones"]["KneeRight"]["parent"] == "HipRight"
    assert doc["range_of_motion"]["knee_right_flexion"] == {"min_deg": -5.0, "max_deg": 140.0}
    q = mm.BodyProfile.load(str(path))
    np.testing.assert_array_equal(q.bone_lengths, p.bone_lengths)
    assert q.angle_ranges["knee_right_flexion"] == (-5.0, 140.0)
    assert not (tmp_path / "me.profile.json.tmp").exists()


def test_bad_profile_files(tmp_path, model):
    with pytest.raises(OSError, match="cannot open body profile"):
        mm.BodyProfile.load(str(tmp_path / "missing.json"))
    path = tmp_path / "bad.json"
    path.write_text('{"format": "mvmocap-body-profile", "version": 1, "model": "kinect_v2", "bones": {"Tail": {}}}')
    with pytest.raises(OSError, match="unknown joint 'Tail'"):
        mm.BodyProfile.load(str(path))
    path.write_text("not json")
    with pytest.raises(OSError, match="not valid JSON"):
        mm.BodyProfile.load(str(path))
    with pytest.raises(ValueError, match="must be a positive"):
        mm.BodyProfile(model).set_bone_length("KneeRight", -0.4)


def test_profile_from_walking_sequence(model):
    truth = synthetic.walking(90)
    profile = mm.BodyProfile.measure(truth, tracked(90, 25), model)
    assert abs(profile.bone_lengths[model.index("AnkleRight")] - 0.40) < 1e-9


def test_a_profile_from_any_take_from_every_sensor_s_still_frames(model):
    """BodyProfile.from_views on the simulator's sensors (each in its own frame) watching a walk that
    starts and ends standing: the still frames are found and pooled; the lengths are near the truth."""
    from mvmocap.workflows import demo
    from mvmocap.sim import mocap

    truth, _, _, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), 3, seed=0)
    positions = np.stack([np.nan_to_num(o.positions) for o in outputs], axis=1)
    states = np.stack([np.where(o.sent[:, None], o.states, 0) for o in outputs], axis=1).astype(np.uint8)
    profile = mm.BodyProfile.from_views(positions, states, model)
    true = np.array([np.median(np.linalg.norm(truth[:, c] - truth[:, p], axis=-1)) for p, c in model.bones])
    got = np.array([profile.bone_lengths[c] for _, c in model.bones])
    assert np.all(np.isfinite(got))
    # Each view's constant per-joint offsets (centimetres, as a real Kinect's) bias its lengths;
    # pooled over three views they leave 4-7 mm (seeds 0-3; this one 6.8 mm).
    assert np.median(np.abs(got - true)) < 0.010
    # Fewer frames than the walk has: they come from the standing start and end, not from all of them.
    assert 0 < profile.bone_frames[model.index("KneeRight")] < states.shape[0] * states.shape[1]
    with pytest.raises(ValueError, match="allow_partial"):
        mm.BodyProfile.from_views(positions[:3], states[:3], model)  # 9 views: too few
    partial = mm.BodyProfile.from_views(positions[:3], states[:3], model, allow_partial=True)
    assert np.isnan(partial.bone_lengths[model.index("SpineMid")])
    with pytest.raises(ValueError, match=r"\(F, K, N, 3\)"):
        mm.BodyProfile.from_views(positions[:, 0], states[:, 0], model)
