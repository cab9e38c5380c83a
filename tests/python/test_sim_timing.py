"""The virtual sensors' time: each captures on its own clock (phase, rate, capture jitter), hands its
frames over a tracker latency later, stamps them on its own clock; what it reports is the truth at
its own capture instant."""

import dataclasses

import numpy as np
import pytest

import mvmocap as mm
from mvmocap import sim
from mvmocap.sim import depth as depthsim, poses as synthetic

FPS = 30.0
START = 1_700_000_000_000_000
ZERO = {g: 0.0 for g in ("torso", "arms", "hands", "knees", "ankles", "feet")}
#: No error at all: the sensor reports the truth in its camera space.
EXACT = dataclasses.replace(sim.KINECT_V2, root_offset_m=0.0, root_drift_m=0.0, offset_rad=ZERO, drift_rad=ZERO,
                            jitter_m=ZERO, bone_stretch=0.0, inferred_rate=ZERO, inferred_stretch=0.0,
                            lost_probability=0.0)


def walk(frames=90):
    """A person walking on the spot at the origin, facing -Z: every joint moves from frame to frame."""
    return synthetic.walking(frames, cadence_hz=1.2)


def sensor(sensor_id=0, **timing):
    s = sim.VirtualSensor(depthsim.look_at((0.6 * sensor_id - 0.6, 1.0, -2.8), (0.0, 0.9, 0.0)), sensor_id=sensor_id,
                          drop_probability=0.0, errors=EXACT, clock_offset_us=1_000_000 * (sensor_id + 1), **timing)
    return s


def world(o):
    return o.sensor.pose.apply(o.positions.reshape(-1, 3)).reshape(o.positions.shape)


def assert_truth_at_its_own_timestamps(o, truth):
    """The pose reported is the truth at the instant its timestamp names (its clock offset taken off)."""
    at = (o.timestamps_us - o.sensor.clock_offset_us - START) * 1e-6 * FPS
    expected = sim.truth_at(truth, at)
    seen = np.isfinite(o.positions[..., 0])
    assert seen.mean() > 0.9
    np.testing.assert_allclose(world(o)[seen], expected[seen], atol=2e-6)


def test_free_running_sensors_capture_at_their_own_phases_and_report_the_truth_there():
    truth = walk()
    rig = [sensor(k) for k in range(3)]
    outs = sim.simulate(truth, rig, seed=4)
    phases = [o.capture_us[0] - START for o in outs]
    assert all(-2000 < p < 33_334 + 2000 for p in phases) and len(set(phases)) == 3  # within one frame interval
    for o in outs:
        assert len(o.timestamps_us) == len(truth)
        assert_truth_at_its_own_timestamps(o, truth)
        # its clock: the server's plus its offset; the capture instants 1/30 s apart, a little jitter
        np.testing.assert_array_equal(o.timestamps_us - o.capture_us, o.sensor.clock_offset_us)
        steps = np.diff(o.capture_us)
        assert abs(np.median(steps) - 33_333) < 300 and 100 < np.std(steps) < 1000
    # the phases come from the seed: the same seed, the same phases; another, others
    again = sim.simulate(truth, rig, seed=4)
    other = sim.simulate(truth, rig, seed=5)
    np.testing.assert_array_equal(outs[1].capture_us, again[1].capture_us)
    assert not np.array_equal(outs[1].capture_us, other[1].capture_us)
    # a frame 10 ms after the clip's frame differs from that frame by the motion in 10 ms
    assert np.abs(world(outs[0]) - truth).max() > 1e-3


def test_lockstep_captures_every_sensor_at_the_clip_s_frames():
    truth = walk(30)
    outs = sim.simulate(truth, [sensor(k, latency_us=60_000) for k in range(2)], timing="lockstep")
    for o in outs:
        np.testing.assert_array_equal(o.capture_us, START + np.round(np.arange(30) * 1e6 / FPS).astype(np.int64))
        np.testing.assert_allclose(world(o), truth, atol=2e-6)
        assert_truth_at_its_own_timestamps(o, truth)
    with pytest.raises(ValueError, match="timing"):
        sim.simulate(truth, [sensor()], timing="synchronous")


def test_an_explicit_phase_and_offset_place_the_captures():
    truth = walk(30)
    o = sim.simulate(truth, [sensor(capture_phase_us=10_000, capture_offset_us=2_000, capture_jitter_us=0.0)])[0]
    np.testing.assert_array_equal(o.capture_us - START, np.round(12_000 + np.arange(30) * 1e6 / FPS).astype(np.int64))
    assert_truth_at_its_own_timestamps(o, truth)
    # in lockstep the phase is 0, the offset still applies: a sensor captured late on purpose
    o = sim.simulate(truth, [sensor(capture_phase_us=10_000, capture_offset_us=2_000)], timing="lockstep")[0]
    assert o.capture_us[0] - START == 2_000
    assert_truth_at_its_own_timestamps(o, truth)


@pytest.mark.parametrize("rate", [15.0, 5.0])
def test_a_slower_sensor_captures_fewer_frames_over_the_same_clip(rate):
    truth = walk(90)  # 3 s
    fast, slow = sim.simulate(truth, [sensor(0), sensor(1, rate_hz=rate)], seed=1)
    assert len(fast.timestamps_us) == 90 and len(slow.timestamps_us) == int(np.floor(89 / FPS * rate)) + 1
    assert abs(np.median(np.diff(slow.capture_us)) - 1e6 / rate) < 300
    assert slow.positions.shape == (len(slow.timestamps_us), 25, 3) and slow.states.shape[0] == len(slow.sent)
    assert_truth_at_its_own_timestamps(slow, truth)


def test_the_tracker_latency_delays_the_send_not_the_capture():
    truth = walk(30)
    rig = [sensor(0, latency_us=sim.KINECT_V2_LATENCY_US), sensor(1, latency_us=sim.AZURE_KINECT_LATENCY_US)]
    quick, slow = sim.simulate(truth, rig, seed=2)
    np.testing.assert_array_equal(quick.latency_us, 90_000)
    np.testing.assert_array_equal(slow.send_us - slow.capture_us, 250_000)
    no_latency = sim.simulate(truth, [sensor(0), sensor(1)], seed=2)
    for a, b in zip((quick, slow), no_latency):  # the same captures, the same poses
        np.testing.assert_array_equal(a.capture_us, b.capture_us)
        np.testing.assert_array_equal(a.positions, b.positions)


def test_clock_offset_and_timestamp_jitter_move_the_stamps_not_the_poses():
    truth = walk(60)
    base = sim.simulate(truth, [sensor(0)], seed=3)[0]
    shifted = sim.simulate(truth, [dataclasses.replace(sensor(0), clock_offset_us=-7_000_000, clock_jitter_us=400.0)],
                           seed=3)[0]
    np.testing.assert_array_equal(base.capture_us, shifted.capture_us)
    np.testing.assert_array_equal(base.positions, shifted.positions)
    read = shifted.timestamps_us - shifted.capture_us + 7_000_000
    assert 100 < np.std(read) < 1000 and abs(np.mean(read)) < 200


def test_capture_times_match_what_simulate_uses():
    rig = [sensor(k, rate_hz=r) for k, r in enumerate((30.0, 15.0, 5.0))]
    times = sim.capture_times_us(rig, 90, FPS, seed=7)
    outs = sim.simulate(walk(90), rig, seed=7)
    for t, o in zip(times, outs):
        np.testing.assert_array_equal(o.capture_us - START, np.round(t).astype(np.int64))


def test_the_demo_sends_each_frame_at_its_capture_plus_its_latency():
    from mvmocap.workflows import demo

    truth = walk(30)
    outs = sim.simulate(truth, [sensor(0, latency_us=60_000), sensor(1, latency_us=250_000, rate_hz=15.0)], seed=1)
    events = demo.schedule(outs, speed=2.0)
    assert len(events) == sum(int(o.sent.sum()) for o in outs)
    start = min(int(o.capture_us[0]) for o in outs)
    for due, k, f in events:
        assert due == pytest.approx((outs[k].send_us[f] - start) / 1e6 / 2.0)
    assert [e[0] for e in events] == sorted(e[0] for e in events)
    # the slow tracker's first frame goes out 190 ms (less a phase) after the quick one's first
    assert [k for _, k, _ in events[:5]] == [0] * 5


def test_replay_keeps_phases_with_clock_offsets_and_sends_after_the_latency():
    import socket

    from mvmocap import io as formats
    from mvmocap.net.replay import replay

    inbox = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    inbox.bind(("127.0.0.1", 0))
    inbox.settimeout(2.0)
    frames = 4
    body = walk(frames)
    tracks = [formats.SkeletonTrack(offset + 20_000 * k + np.arange(frames) * 33_333,
                                    np.zeros((frames, 1), np.int64), body[:, None],
                                    np.full((frames, 1, 25), 2, np.uint8), k)
              for k, offset in ((0, 5_000_000), (1, -3_000_000))]
    sent = replay(tracks, *inbox.getsockname(), clock_offsets_us={0: 5_000_000, 1: -3_000_000},
                  latency_us={0: 100_000.0, 1: 0.0})
    order = []
    for _ in range(sent):
        frame = mm.decode_frame(inbox.recv(65536))
        order.append((frame.sensor_id, frame.timestamp_us))
    inbox.close()
    # sensor 1 captures 20 ms after sensor 0 and its tracker answers at once: all its frames but the
    # last are out before sensor 0's first (100 ms late)
    assert [s for s, _ in order] == [1, 1, 1, 0, 1, 0, 0, 0]
    stamps = {k: [t for s, t in order if s == k] for k in (0, 1)}
    assert stamps[1][0] - stamps[0][0] == pytest.approx(20_000, abs=1000)  # the capture instants, phases kept
    with pytest.raises(ValueError, match="latency_us"):
        replay(tracks, *("127.0.0.1", 9), latency_us={0: 1.0})

