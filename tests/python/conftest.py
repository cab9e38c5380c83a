import contextlib
import glob
import os

import numpy as np
import pytest

import mvmocap as mm
from mvmocap.sim import poses as synthetic


@pytest.fixture(scope="session")
def model():
    return mm.kinect_v2()


@pytest.fixture(scope="session")
def standing():
    """A standing Kinect v2 skeleton (25, 3), world frame, 2.5 m in front of the origin."""
    return synthetic.place(synthetic.pose(), position=(0.0, 0.95, 2.5))


@pytest.fixture(scope="session")
def profile(model, standing):
    """The exact body profile of the synthetic body."""
    lengths = np.full(25, np.nan)
    for parent, child in model.bones:
        lengths[child] = np.linalg.norm(standing[child] - standing[parent])
    return mm.BodyProfile(model, lengths)


def tracked(*shape):
    return np.full(shape, int(mm.TrackingState.TRACKED), dtype=np.uint8)


def random_rotation(rng):
    """A uniformly random proper rotation (3, 3), from a random unit quaternion."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


#: The skip reasons of prerequisites that `scripts/bootstrap.sh --test` installs (compilers, wine,
#: Chromium, Blender, OpenNI2's Dummy device, pyk4a-bundle) or that `../shared/data` beside the
#: checkout provides. On a user's machine such a test skips with its reason; in CI (CI set) the
#: skip fails the run, naming the test: there the prerequisite must be present.
PROVIDED_IN_CI: set = set()


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() not in ("", "0", "false", "no")


def needs(present: bool, reason: str):
    """A skipif mark for a prerequisite provided in CI (see PROVIDED_IN_CI)."""
    PROVIDED_IN_CI.add(reason)
    return pytest.mark.skipif(not present, reason=reason)


def skip_unless(present: bool, reason: str) -> None:
    """The same, called inside a test or a fixture."""
    PROVIDED_IN_CI.add(reason)
    if not present:
        pytest.skip(reason)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and in_ci() and isinstance(report.longrepr, tuple):
        reason = report.longrepr[2].removeprefix("Skipped: ")
        if reason in PROVIDED_IN_CI:
            report.outcome = "failed"
            report.longrepr = f"{item.nodeid} skipped in CI, where its prerequisite must be present: {reason}"


# OpenNI2's test device (Debian's libopenni2-0 ships it): without it the capture tests cannot run.
needs_dummy_device = needs(
    bool(glob.glob("/usr/lib/*/OpenNI2/Drivers/libDummyDevice.so*") + glob.glob("/usr/lib/OpenNI2/Drivers/libDummyDevice.so*")),
    "OpenNI2's Dummy device driver (libDummyDevice, from Debian's libopenni2-0) is not installed")


def azure_walk(frames=60, cadence_hz=0.9) -> np.ndarray:
    """A walking body in Azure Kinect's 32 joints, metres: Kinect v2's joints by name, the face's
    and the clavicles near the head and shoulders."""
    kv2, azure = mm.kinect_v2(), mm.azure_kinect()
    walk = synthetic.walking(frames, cadence_hz=cadence_hz) + [0.0, 0.0, 2.5]
    out = np.zeros((frames, azure.num_joints, 3))
    near = {"PELVIS": "SpineBase", "SPINE_NAVEL": "SpineMid", "SPINE_CHEST": "SpineShoulder", "CLAVICLE_LEFT":
            "ShoulderLeft", "CLAVICLE_RIGHT": "ShoulderRight", "NOSE": "Head", "EYE_LEFT": "Head", "EAR_LEFT": "Head",
            "EYE_RIGHT": "Head", "EAR_RIGHT": "Head"}
    for j, name in enumerate(azure.joint_names):
        out[:, j] = walk[:, kv2.index(near.get(name, name))]
        if name in near:
            out[:, j] += 0.02 * np.sin(j + np.arange(3))  # apart from the joint it is near
    return out


class RunningServer:
    port: str
    log: str = ""  # its stderr, once it has stopped


@contextlib.contextmanager
def running_server(*args, native=False):
    """`mvmocap serve --listen 127.0.0.1:0 ARGS` (with `native`, the mvmocap-server binary itself),
    as a user starts it: yields it with .port once it listens; on leaving, SIGINT, a clean exit
    asserted, and its stderr in .log."""
    import signal
    import subprocess
    import sys

    command = [mm.net.server_binary()] if native else [sys.executable, "-m", "mvmocap.cli", "serve"]
    server = subprocess.Popen([*command, "--listen", "127.0.0.1:0", *map(str, args)], stderr=subprocess.PIPE, text=True)
    running = RunningServer()
    try:
        line = server.stderr.readline()
        assert "listening on 127.0.0.1:" in line, line
        running.port = line.split("listening on 127.0.0.1:")[1].split()[0]
        yield running
    finally:
        server.send_signal(signal.SIGINT)
        _, running.log = server.communicate(timeout=20)
    assert server.returncode == 0, running.log


def serve_and_replay(server_args, replay_args, timeout=60):
    """`mvmocap serve --listen 127.0.0.1:0 SERVER_ARGS`, then `mvmocap replay REPLAY_ARGS --to` it,
    then SIGINT: as a user runs them. Returns replay's stdout; asserts both exit cleanly."""
    import subprocess
    import sys
    import time

    with running_server(*server_args) as server:
        done = subprocess.run([sys.executable, "-m", "mvmocap.cli", "replay", *replay_args, "--to",
                               f"127.0.0.1:{server.port}", "--quiet"], capture_output=True, text=True, timeout=timeout)
        assert done.returncode == 0, done.stderr
        time.sleep(0.2)
    return done.stdout


def write_sim_recording(path, outputs):
    """The simulator's sensor outputs as a server recording: each frame's datagram, received 2 ms
    after its sensor sent it (its capture instant plus its tracker's latency) on the server's clock."""
    with mm.RecordingWriter(str(path)) as w:
        for o in outputs:
            for f in range(len(o.states)):
                keep = o.states[f] > 0
                w.append(mm.encode_frame(o.sensor.sensor_id, f, int(o.timestamps_us[f]),
                                         np.where(keep[:, None], o.positions[f], 0.0)[None], o.states[f][None]),
                         int(o.send_us[f] + 2000))


def truth_at_own_timestamps(fused_times_us, truth_times_us, within_us=8333):
    """For each fused frame, the index of the truth frame captured at that frame's own timestamp:
    one constant clock shift for the whole run (the sender's clock against the file's times),
    chosen as the one that puts the most fused frames within `within_us` of a truth frame; then
    every fused frame must land on one. The server's clock-offset estimate settles as the least
    delayed datagrams arrive, so its stamps move by the network delay's spread (milliseconds on a
    loaded machine): the default tolerance is a quarter of a 30 fps frame, which still tells each
    frame from its neighbours. Returns an int array, one index per fused frame."""
    fused = np.asarray(fused_times_us, dtype=np.int64)
    truth = np.asarray(truth_times_us, dtype=np.int64)
    best, best_hits = None, -1
    for shift in fused[0] - truth:  # the first fused frame is one of the truth frames
        at = np.clip(np.searchsorted(truth, fused - shift), 1, len(truth) - 1)
        nearer = np.where(np.abs(truth[at - 1] - (fused - shift)) < np.abs(truth[at] - (fused - shift)), at - 1, at)
        hits = int((np.abs(truth[nearer] - (fused - shift)) <= within_us).sum())
        if hits > best_hits:
            best, best_hits = (shift, nearer), hits
    shift, index = best
    off = np.abs(truth[index] - (fused - shift))
    assert (off <= within_us).all(), f"fused frames not at a capture instant (us off): {off[off > within_us]}"
    return index
