"""The server's engine from Python: datagrams in at the times a test chooses, no socket, no clock."""

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic

PERIOD_US = 33_333


def settings(**options):
    s = mm.ServerSettings()
    for name, value in options.items():
        s.apply(name.replace("_", "-"), str(value))
    return s


def test_the_engine_fuses_on_the_times_it_is_given(model):
    engine = mm.Engine(settings(method="average", max_wait=30))
    pose = synthetic.place(synthetic.pose(), position=(0.0, 0.95, 2.5))
    fused = []
    for f in range(5):
        t = 1_000_000 + f * PERIOD_US
        for sensor in (0, 1):
            data = mm.encode_frame(sensor, f, t, (pose + [0.01 * sensor, 0, 0])[None], np.full((1, 25), 2))
            out = engine.receive(data, t + 500, "127.0.0.1:4000")
            assert out.accepted
            fused += out.fused
        fused += engine.tick(t + 1000).fused
    fused += engine.flush(2_000_000).fused
    assert len(fused) == 5
    for f in fused:
        frame = mm.decode_frame(f.datagram)
        assert frame.sensor_id == mm.FUSED_SENSOR_ID and frame.positions.shape == (1, 25, 3)
        np.testing.assert_allclose(frame.positions[0], pose + [0.005, 0, 0], atol=1e-6)
        np.testing.assert_array_equal(f.frame.body_ids, frame.body_ids)
    stats = engine.stats()
    assert stats.sensor(0).received == 5 and stats.fused_frames == 5
    assert engine.next_deadline == 2**63 - 1  # nothing waits


def test_the_engine_counts_and_logs_what_it_drops():
    engine = mm.Engine(settings())
    out = engine.receive(b"not a datagram", 1000)
    assert not out.accepted and out.fused == []
    first = engine.receive(mm.encode_frame(4, 0, 0, np.zeros((1, 25, 3)), np.full((1, 25), 2)), 2000)
    assert first.accepted and "sensor 4 joined" in first.log
    again = engine.receive(mm.encode_frame(4, 0, 0, np.zeros((1, 25, 3)), np.full((1, 25), 2)), 3000)
    assert not again.accepted  # the same sequence number: a duplicate
    stats = engine.stats()
    assert stats.malformed_unattributed == 1 and stats.sensor(4).duplicate == 1
    with pytest.raises(ValueError, match="is not an IP address"):
        engine.receive(b"", 4000, "somewhere")


def test_statistics_read_back_from_their_json():
    engine = mm.Engine(settings())
    engine.receive(mm.encode_frame(2, 0, 0, np.zeros((1, 25, 3)), np.full((1, 25), 2)), 1000)
    stats = engine.stats()
    back = mm.ServerStats.from_json(stats.to_json())
    assert back.to_json() == stats.to_json() and back.sensor(2).received == 1
    assert "sensor     2 live" in str(back)


def test_two_trackers_of_different_latency_are_fused_at_their_capture_instants():
    """A Kinect v2 (60 ms from capture to send) and an Azure Kinect (250 ms), clocks 4 s apart, one
    person walking at 1 m/s: with the age at send (protocol version 2) both sensors' frames of one
    instant are fused together, where the person was then; the offsets hold no latency."""
    engine = mm.Engine(settings(method="average", max_wait=300))
    pose = synthetic.place(synthetic.pose(), position=(0.0, 0.95, 2.5))
    latency, clock_minus_server = {0: 60_000, 1: 250_000}, {0: 0, 1: 4_000_000}
    events = sorted((f * PERIOD_US + latency[s] + 1000, s, f) for f in range(60) for s in (0, 1))
    fused = []
    for arrival, s, f in events:
        capture = f * PERIOD_US
        moved = pose + [capture * 1e-6, 0, 0]  # where the person was at the capture
        data = mm.encode_frame(s, f, capture + clock_minus_server[s], moved[None], np.full((1, 25), 2),
                               age_us=latency[s])
        fused += engine.receive(data, arrival).fused
        fused += engine.tick(arrival).fused
    fused += engine.flush(10_000_000).fused
    stats = engine.stats()
    for s in (0, 1):
        assert abs(stats.sensor(s).clock_offset_us - (1000 - clock_minus_server[s])) <= 100
        assert stats.sensor(s).latency_p50_us == latency[s] and stats.sensor(s).latency_p99_us == latency[s]
        assert stats.sensor(s).protocol_version == 2
    frames = [mm.decode_frame(f.datagram) for f in fused]
    assert len(frames) >= 55
    # The fused frame's timestamp is the capture (+ the 1 ms least delay); its position is where the
    # person was then. Pairing by arrival would put the views 190 ms (19 cm) apart.
    good = [abs(fr.positions[0, 0, 0] - pose[0, 0] - (fr.timestamp_us - 1000) * 1e-6) < 2e-4 for fr in frames]
    assert sum(good) >= 55


def test_a_version_1_sensor_is_said_once_to_have_its_latency_in_its_offset():
    engine = mm.Engine(settings())
    said = []
    for f in range(5):
        data = mm.encode_frame(2, f, f * PERIOD_US, np.zeros((1, 25, 3)), np.full((1, 25), 2), version=1)
        said += engine.receive(data, f * PERIOD_US + 80_000).log
    assert sum("sensor 2 sends protocol version 1" in line for line in said) == 1
    s = engine.stats().sensor(2)
    assert s.protocol_version == 1 and s.latency_p50_us == -1 and s.clock_offset_us == 80_000

def _walk(engine, sensors, seconds=2.0, silent=lambda sensor, t: False):
    """Sensors (rate Hz, phase us) see a standing person walking along x at 1 m/s; each datagram
    arrives 1 ms after its capture; the engine is ticked every ms. Returns the fused frames."""
    pose = synthetic.place(synthetic.pose(), position=(0.0, 0.95, 2.5))
    start = 1_000_000
    events = []
    for sensor, (rate, phase) in enumerate(sensors):
        f = 0
        while (t := start + phase + round(f * 1e6 / rate)) < start + seconds * 1e6:
            if not silent(sensor, t):
                events.append((t + 1000, sensor, f, t))
            f += 1
    events.sort()
    fused, now = [], start
    for arrival, sensor, f, t in events:
        while now + 1000 < arrival:
            now += 1000
            fused += engine.tick(now).fused
        now = arrival
        x = (t - start) * 1e-6
        fused += engine.receive(mm.encode_frame(sensor, f, t, (pose + [x, 0, 0])[None], np.full((1, 25), 2)),
                                arrival, "127.0.0.1:4000").fused
    for _ in range(200):
        now += 1000
        fused += engine.tick(now).fused
    return pose, start, fused


def _check_exact(pose, start, fused):
    for f in fused:
        x = (f.frame.timestamp_us - 1000 - start) * 1e-6  # the offset takes the 1 ms delay for the clock's
        np.testing.assert_allclose(f.frame.positions[0], pose + [x, 0, 0], atol=1e-5)
    steps = np.diff([f.frame.timestamp_us for f in fused])
    return steps


@pytest.mark.parametrize("rates", [(30, 30, 30), (30, 30, 15)])
def test_free_running_sensors_fuse_once_per_instant_and_exactly(rates):
    engine = mm.Engine(settings(method="average", fuse_at="instants"))
    sensors = [(rates[0], 0), (rates[1], 11_000), (rates[2], 22_000)]
    pose, start, fused = _walk(engine, sensors)
    assert 58 <= len(fused) <= 61  # one per instant at 30 Hz, not one per sensor frame
    steps = _check_exact(pose, start, fused)
    assert np.all(np.abs(steps - 33_333) <= 1)


def test_a_silent_sensor_drops_out_and_the_instants_go_on():
    engine = mm.Engine(settings(method="average", fuse_at="instants"))
    sensors = [(30, 0), (30, 11_000), (30, 22_000)]
    pose, start, fused = _walk(engine, sensors, silent=lambda s, t: s == 1 and 1_500_000 <= t < 2_000_000)
    assert 58 <= len(fused) <= 61
    steps = _check_exact(pose, start, fused)
    assert np.all(np.abs(steps - 33_333) <= 1)
    assert engine.stats().sensor(1).buffered <= 64


def test_predictions_stop_one_interval_after_the_last_frame():
    engine = mm.Engine(settings(method="average", fuse_at="instants", latency=0))
    pose, start, fused = _walk(engine, [(30, 0)], seconds=1.0)
    last_capture = start + round(29e6 / 30) + 1000
    assert last_capture < fused[-1].frame.timestamp_us <= last_capture + 33_334
    _check_exact(pose, start, fused)


def test_bodies_at_instants_brings_arrays_to_instants_as_the_engine_does():
    capture = 10_000 + np.round(np.arange(10) * 1e6 / 30).astype(np.int64)
    positions = np.zeros((10, 2, 3))
    positions[:, :, 0] = np.arange(10)[:, None]
    states = np.full((10, 2), 2, np.uint8)
    states[5, 1] = 1
    at, st, kind = mm.bodies_at_instants(capture, positions, states, np.arange(45) * 10_000)
    assert at.shape == (45, 2, 3) and st.shape == (45, 2) and kind.shape == (45,)
    assert kind[0] == 0 and kind[1] == 1 and kind[32] == 2 and kind[35] == 0
    np.testing.assert_allclose(at[3, 0, 0], 0.6, atol=1e-4)  # between the first two frames
    assert st[17, 1] == 1  # between frames 4 and 5: the lower state
    # the same as a lockstep capture: at its own instants every frame is itself
    same, _, _ = mm.bodies_at_instants(capture, positions, states, capture + 300)
    np.testing.assert_array_equal(same, positions)
    with pytest.raises(ValueError, match="capture_us: not increasing at frame 1"):
        mm.bodies_at_instants([2, 1], np.zeros((2, 2, 3)), np.zeros((2, 2), np.uint8), [0])
    with pytest.raises(ValueError, match="positions"):
        mm.bodies_at_instants([1, 2], np.zeros((3, 2, 3)), np.zeros((3, 2), np.uint8), [0])
