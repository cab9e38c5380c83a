import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mvmocap as mm
from mvmocap.analysis import reference
from mvmocap.sim import poses as synthetic

from conftest import random_rotation, tracked

ALL = mm.methods()
ALL_OUTPUTS = ["positions", "states", "weights", "confidence"]


def fuser(model, profile, method, sensors=3, **kw):
    if method in ("best_view", "robust") and "sensor_positions" not in kw:
        kw["sensor_positions"] = sensor_ring(sensors)
    return mm.Fuser(model, profile if mm.method_needs_profile(method) or kw.get("rigid") else None, method, **kw)


def sensor_ring(k, radius=2.5):
    yaw = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.c_[radius * np.sin(yaw), np.full(k, 1.0), 2.5 - radius * np.cos(yaw)]


def scene(seed, frames=5, sensors=3):
    """Walking ground truth seen by noisy sensors, some joints Inferred or lost."""
    rng = np.random.default_rng(seed)
    truth = synthetic.walking(frames)
    pos, states = synthetic.noisy_views(truth, sensors, noise_m=0.02, seed=seed)
    states[rng.random(states.shape) < 0.15] = 1
    states[rng.random(states.shape) < 0.05] = 0
    pos[states == 0] = np.nan
    return pos, states


def test_equation_2_by_hand(model):
    pos = np.stack([np.ones((25, 3)), 2 * np.ones((25, 3))])
    st_ = tracked(2, 25)
    st_[1, 3] = 1
    out = mm.Fuser(model, method="state").fuse(pos, st_)
    assert out.positions.shape == (25, 3) and out.states.shape == (25,) and out.weights.shape == (2, 25)
    np.testing.assert_allclose(out.positions[0], 1.5)
    np.testing.assert_allclose(out.positions[3], (0.7 * 1 + 0.3 * 2) / 1.0)
    np.testing.assert_allclose(out.weights[:, 3], [0.7, 0.3])
    # each fused joint's confidence: the sensors' confidences weighted as in the fusion
    np.testing.assert_allclose(out.confidence[[0, 3]], [0.7, 0.7 * 0.7 + 0.3 * 0.3])
    np.testing.assert_allclose(out.weights.sum(axis=0), 1.0)


def test_a_joint_nobody_sees_is_not_tracked(model, standing):
    pos = np.stack([standing, standing])
    st_ = tracked(2, 25)
    st_[:, 7] = 0
    pos[:, 7] = np.nan
    for method in ["average", "state", "motion"]:
        out = mm.Fuser(model, method=method).fuse(pos, st_)
        assert out.states[7] == 0 and np.all(np.isnan(out.positions[7]))
        assert np.all(out.weights[:, 7] == 0)


@pytest.mark.parametrize("method", ["average", "state", "bone_length", "physical"])
def test_matches_the_numpy_reference(model, profile, method):
    pos, states = scene(1, frames=40)
    ours = mm.Fuser(model, profile if method in ("bone_length", "physical") else None, method).fuse_batch(
        pos, states, outputs=["states", "weights"])
    ref_pos, ref_states, ref_w = reference.fuse_batch(model, profile, method, pos, states)
    np.testing.assert_allclose(ours.positions, ref_pos, atol=1e-12)
    np.testing.assert_array_equal(ours.states, ref_states)
    np.testing.assert_allclose(ours.weights, ref_w, atol=1e-12)


@pytest.mark.parametrize("method", ALL)
def test_batch_equals_frame_by_frame(model, profile, method):
    pos, states = scene(2, frames=6)
    batch = fuser(model, profile, method).fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    single = fuser(model, profile, method)
    for f in range(6):
        one = single.fuse(pos[f], states[f])
        np.testing.assert_array_equal(one.positions, batch.positions[f])
        np.testing.assert_array_equal(one.weights, batch.weights[f])
        np.testing.assert_array_equal(one.confidence, batch.confidence[f])


def random_rigid(rng):
    return random_rotation(rng), rng.normal(size=3) * 3


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), method=st.sampled_from(ALL))
def test_fusion_commutes_with_a_change_of_world_frame(model, profile, seed, method):
    rng = np.random.default_rng(seed)
    pos, states = scene(seed, frames=4)
    rot, trans = random_rigid(rng)
    moved = pos @ rot.T + trans
    ring = sensor_ring(3)
    a = fuser(model, profile, method, sensor_positions=ring).fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    b = fuser(model, profile, method, sensor_positions=ring @ rot.T + trans).fuse_batch(moved, states,
                                                                                    outputs=ALL_OUTPUTS)
    np.testing.assert_allclose(b.weights, a.weights, atol=1e-9)
    np.testing.assert_allclose(b.positions, a.positions @ rot.T + trans, atol=1e-9)
    np.testing.assert_array_equal(a.states, b.states)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), method=st.sampled_from(ALL), order=st.permutations([0, 1, 2]))
def test_fusion_does_not_depend_on_sensor_order(model, profile, seed, method, order):
    pos, states = scene(seed, frames=4)
    ring = sensor_ring(3)
    a = fuser(model, profile, method, sensor_positions=ring).fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    b = fuser(model, profile, method, sensor_positions=ring[order]).fuse_batch(pos[:, order], states[:, order],
                                                                              outputs=ALL_OUTPUTS)
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(b.weights, a.weights[:, order], atol=1e-12)


def stretched_shin(standing, model, by=0.10):
    bad = standing.copy()
    knee, ankle, foot = (model.index(n) for n in ("KneeRight", "AnkleRight", "FootRight"))
    direction = (bad[ankle] - bad[knee]) / np.linalg.norm(bad[ankle] - bad[knee])
    bad[[ankle, foot]] += by * direction
    return bad


def test_stretched_shin_gets_less_weight_under_bone_length(model, profile, standing):
    pos = np.stack([standing, standing + 0.01, stretched_shin(standing, model)])
    states = tracked(3, 25)
    w_state = mm.Fuser(model, method="state").fuse(pos, states).weights
    w_bone = mm.Fuser(model, profile, "bone_length").fuse(pos, states).weights
    for name in ("AnkleRight", "FootRight"):
        j = model.index(name)
        assert w_bone[2, j] < w_state[2, j] / 5, name
    j = model.index("KneeRight")
    assert w_bone[2, j] == pytest.approx(w_state[2, j])


def test_knee_bent_the_impossible_way_gets_less_weight_under_physical(model, profile):
    good = synthetic.place(synthetic.pose(knee_flexion=(20, 20)), position=(0, 0.95, 2.5))
    bad = synthetic.place(synthetic.pose(knee_flexion=(20, -45)), position=(0, 0.95, 2.5))
    pos, states = np.stack([good, bad]), tracked(2, 25)
    angles = mm.joint_angles(bad, states[1], model)
    assert angles[model.angle_names.index("knee_right_flexion")] == pytest.approx(-45)
    w_bone = mm.Fuser(model, profile, "bone_length").fuse(pos, states).weights
    w_phys = mm.Fuser(model, profile, "physical").fuse(pos, states).weights
    for name in ("KneeRight", "AnkleRight", "FootRight"):
        j = model.index(name)
        assert w_phys[1, j] < 0.2 < w_bone[1, j] == pytest.approx(0.5), name
    terms = mm.confidence_terms(pos, states, model, profile)
    assert set(terms) == {"state", "bone_length", "range_of_motion", "total"}
    assert terms["range_of_motion"][1, model.index("KneeRight")] < 0.2
    assert terms["range_of_motion"][0].min() == 1.0
    np.testing.assert_allclose(terms["total"], terms["state"] * terms["bone_length"] * terms["range_of_motion"])


def test_sensor_confidence_is_multiplied_in(model, standing):
    pos = np.stack([standing, standing + 0.1])
    out = mm.Fuser(model, method="state").fuse(pos, tracked(2, 25), confidence=np.c_[[1.0] * 25, [3.0] * 25].T)
    np.testing.assert_allclose(out.weights[:, 0], [0.25, 0.75])


@pytest.mark.slow
def test_fuse_batch_releases_the_gil(model, profile):
    pos, states = scene(3, frames=20000)
    f = mm.Fuser(model, profile, "physical")
    ticks = []
    worker = threading.Thread(target=lambda: f.fuse_batch(pos, states))
    worker.start()
    while worker.is_alive():
        ticks.append(1)
        worker.join(0.001)
    assert len(ticks) > 3  # the main thread kept running Python while the batch was fused


@pytest.mark.parametrize("kwargs, message", [
    (dict(method="median"), "unknown fusion method 'median'"),
    (dict(method="physical", profile=None), "needs a body profile"),
    (dict(method="bone_length", profile=None), "needs a body profile"),
    (dict(method="best_view"), "sensor_positions"),
    (dict(method="state", bone_scale=0.0), "bone_scale"),
    (dict(method="state", bone_kernel="linear"), "unknown kernel"),
    (dict(method="state", state_weights=[0, 1]), "state_weights"),
    (dict(method="physical", profile="me.json"), "profile: expected a BodyProfile"),
    (dict(method="state", profile=None, rigid=True), "rigid: needs a body profile"),
    (dict(method="state", rigid_iterations=-1), "rigid_iterations"),
])
def test_bad_fuser_arguments(model, kwargs, message):
    with pytest.raises(ValueError, match=message):
        mm.Fuser(model, **kwargs)


def test_bad_fuse_arguments(model, standing):
    f = mm.Fuser(model, method="state")
    pos, states = np.stack([standing, standing]), tracked(2, 25)
    with pytest.raises(ValueError, match=r"positions: expected shape \(K, N, 3\), got \(2, 24, 3\)"):
        f.fuse(pos[:, :24], states)
    with pytest.raises(ValueError, match=r"states: expected shape \(2, 25\)"):
        f.fuse(pos, states[:1])
    with pytest.raises(ValueError, match="states: expected an integer array"):
        f.fuse(pos, states.astype(float))
    with pytest.raises(ValueError, match="positions: expected an array of real numbers"):
        f.fuse(pos.astype(complex), states)
    bad = states.copy()
    bad[1, 4] = 7
    with pytest.raises(ValueError, match=r"states\[1, 4\] = 7 is not a tracking state"):
        f.fuse(pos, bad)
    nan = pos.copy()
    nan[0, 5, 1] = np.nan
    with pytest.raises(ValueError, match=r"positions\[0, 5\] \(joint ElbowLeft\) is NaN or inf but its state is Tracked"):
        f.fuse(nan, states)
    with pytest.raises(ValueError, match=r"positions: expected shape \(F, K, N, 3\)"):
        f.fuse_batch(pos, states)
    states_nan_ok = states.copy()
    states_nan_ok[0, 5] = 0
    assert f.fuse(nan, states_nan_ok).states[5] == 2


def test_the_numpy_reference_measures_every_angle_as_the_core_does(model, standing):
    # Large random perturbations: every kind of angle far from standing, past its range and
    # undefined (thighs above the horizontal, arms out sideways), some joints NotTracked.
    rng = np.random.default_rng(7)
    poses = standing + rng.normal(0.0, 0.25, (400, 25, 3))
    states = np.where(rng.random((400, 25)) < 0.05, 0, 2).astype(np.uint8)
    ours = mm.joint_angles(poses, states, model)
    ref = np.degrees(reference.joint_angles_rad(poses, states, reference._ModelData(model)))
    np.testing.assert_allclose(ours, ref, atol=1e-9, equal_nan=True)
    assert np.isfinite(ours).mean() > 0.5
    for side in ("left", "right"):  # an inclination: within +-90 whatever the thigh does
        assert np.nanmax(np.abs(ours[:, model.angle_index(f"hip_{side}_abduction")])) <= 90.0


def test_fuse_batch_computes_only_the_outputs_asked_for(model, profile):
    pos, states = scene(3, frames=8)
    f = mm.Fuser(model, profile, "physical")
    default = f.fuse_batch(pos, states)
    assert default.states is not None and default.weights is None and default.confidence is None
    only = f.fuse_batch(pos, states, outputs=["positions"])
    assert only.states is None and only.weights is None
    every = f.fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    np.testing.assert_array_equal(only.positions, every.positions)
    np.testing.assert_array_equal(default.states, every.states)
    assert every.weights.shape == (8, 3, 25) and every.confidence.shape == (8, 25)
    with pytest.raises(ValueError, match="outputs: unknown output 'weight'"):
        f.fuse_batch(pos, states, outputs=["weight"])


def test_fuse_batch_writes_into_the_arrays_of_out(model, profile):
    pos, states = scene(4, frames=8)
    f = mm.Fuser(model, profile, "physical")
    first = f.fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    expected = {name: getattr(first, name).copy() for name in ALL_OUTPUTS}
    for name in ALL_OUTPUTS:
        getattr(first, name)[...] = 7
    again = f.fuse_batch(pos, states, outputs=ALL_OUTPUTS, out=first)
    for name in ALL_OUTPUTS:
        assert getattr(again, name) is getattr(first, name)  # the same arrays, written again
        np.testing.assert_array_equal(getattr(again, name), expected[name])
    with pytest.raises(ValueError, match="out.positions: its shape .* does not fit"):
        f.fuse_batch(pos[:4], states[:4], out=first)
    with pytest.raises(ValueError, match="out.weights: the result given as out has no weights"):
        f.fuse_batch(pos, states, outputs=["weights"], out=f.fuse_batch(pos, states))
    with pytest.raises(ValueError, match="out: expected a FusionResult"):
        f.fuse_batch(pos, states, out={"positions": first.positions})


def test_options_are_the_cores_and_settings_override_them(model, profile):
    pos, states = scene(5, frames=6)
    opts = mm.FuserOptions()
    opts.confidence.bone_scale = 0.05
    a = mm.Fuser(model, profile, "physical", options=opts)
    b = mm.Fuser(model, profile, "physical", bone_scale=0.05)
    c = mm.Fuser(model, profile, "physical", options=opts, bone_scale=mm.ConfidenceOptions().bone_scale)  # overrides
    d = mm.Fuser(model, profile, "physical")
    assert a.options.confidence.bone_scale == b.options.confidence.bone_scale == 0.05
    assert c.options.confidence.bone_scale == d.options.confidence.bone_scale == mm.ConfidenceOptions().bone_scale
    np.testing.assert_array_equal(a.fuse_batch(pos, states).positions, b.fuse_batch(pos, states).positions)
    np.testing.assert_array_equal(c.fuse_batch(pos, states).positions, d.fuse_batch(pos, states).positions)
    assert not np.array_equal(a.fuse_batch(pos, states).positions, d.fuse_batch(pos, states).positions)
    with pytest.raises(TypeError, match=r"Fuser: unknown option 'bone_scal' \(known: .*bone_scale"):
        mm.Fuser(model, profile, "physical", bone_scal=0.05)
    terms = mm.confidence_terms(pos[0], states[0], model, profile, bone_scale=0.05)
    same = mm.confidence_terms(pos[0], states[0], model, profile, options=opts.confidence)
    np.testing.assert_array_equal(terms["bone_length"], same["bone_length"])
    with pytest.raises(TypeError, match="confidence_terms: unknown option 'motion_scale'"):
        mm.confidence_terms(pos[0], states[0], model, profile, motion_scale=1.0)


@pytest.mark.parametrize("method", ALL)
def test_rigid_output_has_the_profile_s_bones_for_every_method(model, profile, method):
    """rigid=True, any method: every bone of every fused frame at the profile's length, frame by frame
    as in a batch, and near the unconstrained fusion (the views here are noisy copies of the body)."""
    pos, states = scene(3, frames=8)
    rigid = fuser(model, profile, method, rigid=True).fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    loose = fuser(model, profile, method).fuse_batch(pos, states, outputs=ALL_OUTPUTS)
    for parent, child in model.bones:
        both = (rigid.states[:, parent] > 0) & (rigid.states[:, child] > 0)
        lengths = np.linalg.norm(rigid.positions[both, child] - rigid.positions[both, parent], axis=-1)
        np.testing.assert_allclose(lengths, profile.bone_lengths[child], atol=1e-9)
    np.testing.assert_array_equal(rigid.states, loose.states)
    np.testing.assert_array_equal(rigid.weights, loose.weights)  # what is fused is unchanged; only where
    ok = rigid.states > 0
    assert np.mean(np.linalg.norm(rigid.positions - loose.positions, axis=-1)[ok]) < 0.05
    single = fuser(model, profile, method, rigid=True)
    for f in range(8):
        np.testing.assert_array_equal(single.fuse(pos[f], states[f]).positions, rigid.positions[f])
