"""The virtual Kinect v2 sensors' visibility and state logic, on hand-made poses."""

import dataclasses

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import sim
from mvmocap.sim import depth as depthsim, poses as synthetic


def standing(frames=20):
    """A person standing at the origin facing -Z (right side at +X), (F, 25, 3)."""
    return np.repeat(synthetic.place(synthetic.pose(), position=(0.0, 0.95, 0.0))[None], frames, axis=0)


def quiet(sensor):
    """No random failures and the literature's small white noise, so that only the geometry decides."""
    sensor.drop_probability = 0.0
    sensor.errors = dataclasses.replace(sim.LITERATURE, bone_stretch=0.0, lost_probability=0.0)
    return sensor


def sensor_at(position, target=(0.0, 0.9, 0.0), sensor_id=0):
    return quiet(sim.VirtualSensor(depthsim.look_at(position, target), sensor_id=sensor_id))


def test_a_sensor_in_front_tracks_everything_in_its_own_camera_space(model):
    truth = standing()
    front = sensor_at((0.0, 1.0, -2.5))
    out = sim.simulate(truth, [front])[0]
    assert (out.states == 2).mean() > 0.9 and not out.mirrored.any()
    # Reported in the sensor's camera space: back to the world, within the noise.
    world = front.pose.apply(out.positions.reshape(-1, 3)).reshape(out.positions.shape)
    ok = out.states > 0
    assert np.median(np.linalg.norm(world - truth, axis=-1)[ok]) < 0.03
    # Kinect camera space: the person's right hand is on the sensor's left (+x) when facing it.
    right_hand = out.positions[:, model.index("HandRight"), 0]
    assert np.all(right_hand > 0)


def test_a_sensor_behind_reports_a_mirrored_skeleton(model):
    truth = standing()
    behind = sensor_at((0.0, 1.0, 2.5))
    out = sim.simulate(truth, [behind])[0]
    assert out.mirrored.all() and (out.states == 2).all()
    world = behind.pose.apply(out.positions.reshape(-1, 3)).reshape(out.positions.shape)
    # Left and right swapped: its "HandLeft" is where the right hand is.
    d = np.linalg.norm(world[:, model.index("HandLeft")] - truth[:, model.index("HandRight")], axis=-1)
    assert np.median(d) < 0.05


def test_field_of_view_and_range(model):
    truth = standing()
    away = sensor_at((0.0, 1.0, -2.5), target=(0.0, 0.9, -6.0))
    far = sensor_at((0.0, 1.0, -6.0))
    for out in sim.simulate(truth, [away, far]):
        assert (out.states == 0).all() and np.isnan(out.positions).all()
    close = sensor_at((0.0, 1.0, -1.0))  # the head and the feet fall outside the view
    states = sim.simulate(truth, [close])[0].states
    assert states[:, model.index("SpineMid")].all() and not states[:, model.index("FootLeft")].any()


def test_a_table_hides_the_legs_from_one_sensor(model):
    truth = standing()
    table = sim.Occluder((-0.6, 0.0, -1.0), (0.6, 0.75, -0.5))
    front, side = sensor_at((0.0, 1.0, -2.5), sensor_id=0), sensor_at((2.5, 1.0, 0.0), sensor_id=1)
    out_front, out_side = sim.simulate(truth, [front, side], occluders=[table])
    legs = [model.index(j) for j in ("KneeLeft", "AnkleLeft", "FootLeft", "KneeRight", "AnkleRight", "FootRight")]
    assert (out_front.states[:, legs] == 1).all()  # hidden, guessed: Inferred
    assert (out_front.states[:, model.index("SpineShoulder")] == 2).all()
    assert (out_side.states[:, legs] > 0).all()
    # Guessed legs come out too long.
    shin = np.linalg.norm(out_front.positions[:, model.index("AnkleLeft")] - out_front.positions[:, model.index("KneeLeft")], axis=-1)
    true_shin = np.linalg.norm(truth[0, model.index("AnkleLeft")] - truth[0, model.index("KneeLeft")])
    assert np.median(shin) > 1.1 * true_shin


def test_clocks_failures_and_determinism():
    truth = standing(300)
    sensors = sim.ring_of_sensors(3, seed=1)
    a = sim.simulate(truth, sensors, seed=5)
    b = sim.simulate(truth, sensors, seed=5)
    c = sim.simulate(truth, sensors, seed=6)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.positions, y.positions)
        np.testing.assert_array_equal(x.timestamps_us, y.timestamps_us)
    assert not np.array_equal(a[0].states, c[0].states) or not np.allclose(a[0].positions, c[0].positions, equal_nan=True)
    offsets = [o.timestamps_us[0] - a[0].timestamps_us[0] for o in a]
    assert len({round(x / 1e5) for x in offsets}) == 3  # clocks seconds apart
    for o in a:
        assert np.all(np.diff(o.timestamps_us) > 20_000)  # 30 Hz with jitter, still in order
        assert 0.95 < o.sent.mean() < 1.0  # about 1 % dropped
        assert (o.states == 0).mean() < 0.1  # out of view only: the fitted model loses no joint
        assert 0.0 < (o.states == 1).mean() < 0.3  # Inferred spells


def test_the_range_of_motion_sees_a_mirrored_sensor_by_its_feet(model):
    """A sensor behind the person reports a front-facing skeleton whose feet point backwards: the
    physical confidence takes its legs (knee to foot) from the sensor in front; state cannot."""
    truth = standing()
    front, behind = sensor_at((0.0, 1.0, -2.5), sensor_id=0), sensor_at((0.0, 1.0, 2.5), sensor_id=1)
    outs = sim.simulate(truth, [front, behind])
    assert outs[1].mirrored.all() and not outs[0].mirrored.any()
    world = np.stack([o.sensor.pose.apply(o.positions.reshape(-1, 3)).reshape(o.positions.shape) for o in outs], axis=1)
    states = np.stack([o.states for o in outs], axis=1)
    world[states == 0] = 0.0
    profile = mm.BodyProfile.measure(np.nan_to_num(world[:, 0]), states[:, 0], model, min_frames=10, allow_partial=True)
    legs = [model.index(f"{j}{side}") for j in ("Knee", "Ankle", "Foot") for side in ("Left", "Right")]
    state = mm.Fuser(model, profile, method="state").fuse_batch(world, states, outputs=["weights"])
    physical = mm.Fuser(model, profile, method="physical").fuse_batch(world, states, outputs=["weights"])
    assert np.allclose(state.weights[:, 1, legs], 0.5)
    assert np.all(physical.weights[:, 1, legs] < 0.1)  # state's: 0.5
    error = {name: np.linalg.norm(out.positions[:, legs] - truth[:, legs], axis=-1).mean()
             for name, out in (("state", state), ("physical", physical))}
    assert error["physical"] < 0.5 * error["state"]


def test_depth_views_show_the_person_and_flying_pixels_at_edges():
    room = depthsim.default_room()
    pose = depthsim.look_at((0.0, 1.0, 2.8), (0.0, 0.9, 0.0))
    person = depthsim.person_capsules(synthetic.place(synthetic.pose(), position=(0.0, 0.95, 1.5)))
    exact = depthsim.render_depth(room, pose, noise=False).astype(float)
    with_person = depthsim.render_depth(room, pose, noise=False, person=person).astype(float)
    nearer = (with_person > 0) & (with_person < exact - 100)
    assert nearer.sum() > 2000  # the person stands 1.3 m in front of the table
    assert np.all(np.abs(with_person[nearer] - 1300) < 500)
    flying = depthsim.render_depth(room, pose, np.random.default_rng(0), person=person,
                                   errors=depthsim.DepthErrors(noise=False)).astype(float)
    changed = np.abs(flying - with_person) > 20
    # Only pixels at depth edges fly, about half of them, to depths between the two surfaces.
    assert 200 < changed.sum() < 0.05 * changed.size
    padded = np.pad(with_person, 1, mode="edge")
    stack = np.stack([padded[i:i + depthsim.HEIGHT, j:j + depthsim.WIDTH] for i in range(3) for j in range(3)])
    inside = changed & (stack.min(0) > 0)  # away from readings beyond the range (0)
    assert inside.sum() > 1000
    assert np.all((flying[inside] >= stack.min(0)[inside] - 1) & (flying[inside] <= stack.max(0)[inside] + 1))
    # A depth bias scales every reading.
    biased = depthsim.render_depth(room, pose, np.random.default_rng(0),
                                   errors=depthsim.DepthErrors(noise=False, flying_pixels=0.0, bias_per_m=0.01))
    ok = (exact > 0) & (biased > 0)
    assert np.median(biased[ok] / exact[ok]) == pytest.approx(1.01, abs=1e-3)


def test_depthsim_is_importable_by_its_name():
    import mvmocap.depthsim

    assert mvmocap.depthsim is mm.depthsim is depthsim
