"""`mvmocap demo`: the whole system on real optical motion capture, without a single Kinect.

A CMU clip (ground truth) is seen by K virtual Kinect v2 sensors around the walk, a table hiding
the legs from one of them; the body profile is measured from every sensor's frames in which the
person stands still, pooled; the sensors are calibrated from their skeletons, then refined by ICP on
simulated depth views of the room (`mvmocap.depthsim`: Kinect v2 noise, flying pixels at depth
edges, the person in view) and one pose graph, as the paper does; the native server is started and the sensors
stream to it over UDP on 127.0.0.1; the fused frames come back; every fusion method (in process, on
the same calibrated inputs) and each sensor alone are compared against the truth.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from .. import _core, _progress
from .._extras import require
from .._fileio import atomic_path, write_text_atomic
from ..analysis import evaluate
from ..calibration.rig_clouds import refine_rig_with_clouds
from ..calibration.skeleton_rig import fit_skeleton_rig
from ..io.tracks import SkeletonTrack
from ..net.sensor import SensorClient
from ..net.server import Server
from ..sim import depth as depthsim, mocap
from ..sim.sensors import Occluder, ring_of_sensors, simulate, truth_at

FPS = 30.0
START_US = 1_700_000_000_000_000  # the clip's first frame on the server's clock
PROFILE_FROM = ("one", "all", "still")


def build_scene(clip: Path, sensors: int, seed: int, frames: int | None = None, errors=None, timing: str = "free",
                arc_deg: float = 150.0):
    """Truth (F, 25, 3) at 30 Hz centred on the walk, the virtual sensors, the table, their outputs.
    `errors`: the sensors' `mvmocap.sim.sensors.ErrorModel` (default: the one fitted to real Kinect v2s);
    `timing`: "free" (each sensor on its own clock, a random phase) or "lockstep" (`mvmocap.sim.simulate`);
    `arc_deg`: the arc the sensors stand on, centred in front of the person (360 x (K - 1) / K: a
    full circle, e.g. 270 for four sensors in two facing pairs)."""
    bvh = mocap.read_bvh(clip)
    step = max(1, int(round(1.0 / (bvh.frame_time * FPS))))
    truth = mocap.cmu_to_kinect(bvh)[::step][:frames]
    centre = truth[:, 0].mean(axis=0)
    truth = truth - [centre[0], 0.0, centre[2]]
    # The CMU subject walks and faces along +Z: the sensors stand on that side, on a 150 degree arc.
    rig = ring_of_sensors(sensors, radius=2.8, yaw_deg=180.0, arc_deg=arc_deg if sensors > 1 else 0.0, seed=seed)
    for sensor in rig:
        sensor.errors = errors or sensor.errors
    target = rig[len(rig) // 2].pose.translation
    c = target * 0.55  # a table between the middle sensor and the person
    table = Occluder((c[0] - 0.6, 0.0, c[2] - 0.3), (c[0] + 0.6, 0.75, c[2] + 0.3))
    outputs = simulate(truth, rig, fps=FPS, occluders=[table], seed=seed, timing=timing, start_us=START_US)
    return truth, rig, table, outputs


def depth_views(truth, rig, table, seed: int, frame: int = 0, errors=None) -> dict:
    """Every virtual sensor's depth view of the room (the table, furniture along the walls, the
    person as at `frame`) as a cloud in its own camera space: {sensor id: (P, 3)}. The range is what
    a Kinect v2 reports (to 8 m: the far walls lie beyond the 4.5 m it specifies)."""
    room = depthsim.Room(furniture=[
        depthsim.Box(table.lo, table.hi),
        depthsim.Box((2.2, 0.0, -2.9), (2.9, 2.0, -1.9)),     # cupboard in a corner
        depthsim.Box((-1.5, 0.0, -2.95), (-0.3, 1.1, -2.6)),  # low shelf against the far wall
        depthsim.Box((1.2, 0.0, 1.9), (1.5, 3.0, 2.2)),       # pillar
        depthsim.Box((-2.9, 0.0, -2.5), (-2.1, 0.8, -0.9)),   # sofa
    ])
    person = depthsim.person_capsules(truth[frame])
    rng = np.random.default_rng(seed + 7919)
    return {s.sensor_id: depthsim.view_points(room, s.pose, rng, person=person, depth_range=(0.5, 8.0), errors=errors)
            for s in rig}


def _pose_error(truth_pose, pose) -> dict:
    error = truth_pose.inverse() @ pose
    return {"error_deg": float(np.degrees(np.arccos(np.clip((np.trace(error.rotation) - 1) / 2, -1, 1)))),
            "error_m": float(np.linalg.norm(error.translation))}


def profile_and_calibration(truth, outputs, model, profile_from: str = "still", clouds: dict | None = None):
    """The body profile and every sensor calibrated from skeletons into sensor 0's frame (the world).
    profile_from: "one", the paper's way: from the standing start (the first second) as sensor 0
    sees it; "all": that second as every sensor sees it, pooled (bone lengths need no calibration);
    "still": every sensor's frames in which the person stands still, over the whole take
    (BodyProfile.from_views). With `clouds` ({sensor id: (P, 3)}, `depth_views`), the skeleton
    poses are refined by ICP and a pose graph (`refine_rig_with_clouds`). Returns the profile, the
    poses {sensor id: T_world_sensor}, each pose's error against the truth (from skeletons, and
    after ICP: "skeletons" / "icp" entries), and the truth in that world."""
    if profile_from not in PROFILE_FROM:
        raise ValueError(f"profile_from: one of {', '.join(PROFILE_FROM)}, not {profile_from!r}")
    first = outputs[0]
    if profile_from == "still":
        profile = _core.BodyProfile.from_views(
            np.stack([np.nan_to_num(o.positions) for o in outputs], axis=1),
            np.stack([np.where(o.sent[:, None], o.states, 0) for o in outputs], axis=1).astype(np.uint8), model,
            allow_partial=True)
    else:
        seen = outputs if profile_from == "all" else outputs[:1]
        profile = _core.BodyProfile.measure(np.concatenate([np.nan_to_num(o.positions[:30]) for o in seen]),
                                            np.concatenate([o.states[:30] for o in seen]), model,
                                            min_frames=10, allow_partial=True)
    # The sensors' frames are simultaneous: their tracks on the frame clock, dropped frames empty.
    frames = len(first.states)
    take = {o.sensor.sensor_id: SkeletonTrack(np.round(np.arange(frames) * 1e6 / FPS).astype(np.int64),
                                              np.where(o.sent, 0, -1)[:, None], o.positions[:, None],
                                              np.where(o.sent[:, None], o.states, 0)[:, None].astype(np.uint8),
                                              o.sensor.sensor_id) for o in outputs}
    guess = fit_skeleton_rig([take], reference=first.sensor.sensor_id, model=model) if len(outputs) > 1 else None
    poses = guess.poses if guess else {first.sensor.sensor_id: _core.Transform()}
    refined = refine_rig_with_clouds(guess, clouds) if guess and clouds else None
    calibration = {}
    for o in outputs[1:]:
        s = o.sensor.sensor_id
        t = poses[s]
        true_pose = first.sensor.pose.inverse() @ o.sensor.pose
        row = {"rms_m": float(t.rms), **_pose_error(true_pose, t),
               "expected_error_m": guess.report["sensors"][str(s)].get("expected_error_m")}
        if refined:
            row["skeletons"] = _pose_error(true_pose, t)
            after = refined.report["sensors"][str(s)]
            row.update(_pose_error(true_pose, refined.poses[s]), icp=_pose_error(true_pose, refined.poses[s]),
                       status=after["status"], **{k: after[k] for k in ("overlap", "fitness", "rmse_m", "reason")
                                                  if k in after})
        calibration[s] = row
    if refined:
        poses = refined.poses
    truth_world = first.sensor.pose.inverse().apply(truth.reshape(-1, 3)).reshape(truth.shape)
    return profile, poses, calibration, truth_world


def calibrated_inputs(outputs, poses, frames: int | None = None):
    """The sensors' frames moved into the world with the calibrated poses and brought to the clip's
    `frames` frame instants (default: as many as sensor 0 captured) as the server brings them to its
    instants (mvmocap.bodies_at_instants: each sensor interpolated between its own captures; a
    lockstep sensor's frames are themselves), what a sensor did not send NotTracked: positions
    (F, K, N, 3), states (F, K, N), the sensors' positions (K, 3)."""
    frames = frames or len(outputs[0].states)
    n = outputs[0].states.shape[1]
    instants = START_US + np.round(np.arange(frames) * 1e6 / FPS).astype(np.int64)
    world = np.zeros((frames, len(outputs), n, 3))
    states = np.zeros((frames, len(outputs), n), dtype=np.uint8)
    for k, o in enumerate(outputs):
        sent = np.asarray(o.sent, bool)
        p = poses[o.sensor.sensor_id].apply(np.nan_to_num(o.positions[sent]).reshape(-1, 3)).reshape(-1, n, 3)
        world[:, k], states[:, k], _ = _core.bodies_at_instants(o.capture_us[sent], p, o.states[sent].astype(np.uint8),
                                                                instants)
    return world, states, np.array([poses[o.sensor.sensor_id].translation for o in outputs])


def mirrored_frames(outputs, frames: int) -> np.ndarray:
    """(frames,) bool: the clip frames next to a capture in which some sensor tracks the person
    mirrored (both neighbours of a capture between two frames: an instant between them blends it in)."""
    mirrored = np.zeros(frames, bool)
    for o in outputs:
        tf = o.truth_frames(FPS, START_US)[o.mirrored]
        for near in (np.floor(tf), np.ceil(tf)):
            mirrored[np.clip(near.astype(int), 0, frames - 1)] = True
    return mirrored


def run(clip: Path | None = None, sensors: int = 3, seed: int = 0, out: Path | None = None, quiet: bool = False,
        speed: float = 1.0, method: str = "physical", frames: int | None = None, profile_from: str = "still",
        timing: str = "free", clouds: bool = True) -> dict:
    started = time.monotonic()
    clip = Path(clip) if clip else mocap.bundled_clip("cmu_131_01")
    out = Path(out) if out else Path("mvmocap-demo")
    out.mkdir(parents=True, exist_ok=True)
    if sensors < 2:
        raise ValueError("--sensors: fusion needs at least 2")
    if not speed > 0:
        raise ValueError("--speed: must be > 0")
    if frames is not None and frames < 60:
        raise ValueError("--frames: at least 60 (the profile takes the first 30, the plots 50 more)")
    model = _core.kinect_v2()
    truth, rig, table, outputs = build_scene(clip, sensors, seed, frames, timing=timing)
    frames = len(truth)

    views = depth_views(truth, rig, table, seed) if clouds else None
    profile, poses, calibration, truth_world = profile_and_calibration(truth, outputs, model, profile_from, views)
    profile.save(str(out / "profile.json"))
    rig_file = out / "rig.json"
    methods = {s: {"method": "skeletons+icp" if row.get("status") == "refined" else "skeletons",
                   "simulated": True} for s, row in calibration.items()}
    _core.Rig(poses, reference=0, calibrations={0: {"method": "reference"}, **methods}).save(str(rig_file))

    # 3. The live system: the native server, one UDP client per sensor, in real time (x speed).
    recording = out / "demo.rec"
    if recording.exists():
        recording.unlink()
    # Free-running sensors are fused at output instants; lockstep ones (captured together) in groups.
    with Server(rig=rig_file, profile=out / "profile.json", method=method, record=recording, sensor_timeout=2,
                fuse_at="instants" if timing == "free" else "groups", binary=True) as server:
        clients = [SensorClient(*server.address, sensor_id=o.sensor.sensor_id) for o in outputs]
        streaming = _progress.bar("streaming to the server", quiet)
        stream(outputs, clients, speed, progress=streaming)
        fused = list(server.frames(timeout=1.0))
        for c in clients:
            c.close()
    stats = json.loads(server.stats.to_json()) if server.stats else {}

    # 4. What the server sent, frame by frame (its timestamps are capture times on its clock), each
    # against the truth at its own instant (one constant clock shift for the run).
    fused = [fr for fr in fused if fr.positions.shape[0] > 0]
    if fused:
        times = np.array([fr.timestamp_us for fr in fused], dtype=np.int64)
        live = np.stack([fr.positions[0] for fr in fused])
        at = fused_truth_frames(times, live, truth_world, outputs, speed)
        live_truth = truth_at(truth_world, at)
    else:
        live, live_truth = np.full((1, 25, 3), np.nan), np.zeros((1, 25, 3))

    # 5. Every method in process on the same calibrated inputs, and each sensor alone.
    world, states, sensor_positions = calibrated_inputs(outputs, poses, frames)
    fused_by_method: dict = {}
    rows = evaluate.compare_methods(world, states, model, profile, truth_world, fps=FPS,
                                    sensor_positions=sensor_positions, fused=fused_by_method)
    rows[f"server ({method}, live)"] = {
        "mpjpe_mm": evaluate.mpjpe_mm(live, live_truth),
        "leg_bone_error_mm": evaluate.bone_error_mm(live, model, profile, evaluate.LEG_BONES),
        "jitter_mm_s2": evaluate.jitter_mm_s2(live, FPS * len(live) / frames),
        "tracked_fraction": min(1.0, float(np.mean(np.isfinite(live[..., 0]))) * len(live) / frames)}
    plots = _plots(out, fused_by_method, model, profile, truth_world)
    result = {
        "methods": {name: {k: row[k] for k in ("mpjpe_mm", "leg_bone_error_mm", "jitter_mm_s2") if k in row}
                    for name, row in rows.items()},
        "frames": frames, "sensors": sensors, "clip": str(clip), "fused_frames_received": len(fused), "timing": timing,
        "calibration": calibration, "server": {k: stats.get(k) for k in ("fused_frames", "latency_us")},
        "runtime_s": round(time.monotonic() - started, 2),
        "outputs": [str(p) for p in (rig_file, out / "profile.json", recording, *plots)],
    }
    write_text_atomic(out / "result.json", json.dumps(result, indent=2))
    result["outputs"].append(str(out / "result.json"))
    return result


def schedule(outputs, speed: float = 1.0) -> list[tuple[float, int, int]]:
    """When each sensor's frames go out: (seconds after the stream's start, output index, frame),
    in time order, at each frame's send time (its capture instant plus its tracker's latency, on
    the server's clock) scaled by 1 / speed; dropped frames are not sent."""
    start = min(int(o.capture_us[0]) for o in outputs)
    return sorted(((int(o.send_us[f]) - start) / 1e6 / speed, k, f)
                  for k, o in enumerate(outputs) for f in np.nonzero(o.sent)[0].tolist())


def stream(outputs, clients, speed: float = 1.0, progress=None) -> int:
    """Sends every sensor's frames through its client (`clients` beside `outputs`) in real time x
    speed, each at its send time (`schedule`), stamped with its capture instant on the sensor's own
    clock (time after the sensor's first capture scaled as the stream is) and its age at send (the
    tracker's latency, scaled). Returns datagrams sent."""
    events = schedule(outputs, speed)
    t0 = time.monotonic()
    for done, (due, k, f) in enumerate(events):
        delay = t0 + due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        o, client = outputs[k], clients[k]
        client.sequence = f
        keep = o.states[f] > 0
        stamp = o.timestamps_us[0] + (o.timestamps_us[f] - o.timestamps_us[0]) / speed
        # The simulated clock is not the client's: the age at send is the tracker's latency, scaled.
        client.send(np.where(keep[:, None], o.positions[f], 0.0)[None], o.states[f][None], timestamp_us=int(stamp),
                    age_us=int(o.latency_us[f] / speed))
        if progress:
            progress(done + 1, len(events))
    return len(events)


def fused_truth_frames(times_us, positions, truth, outputs, speed: float = 1.0, search_ms: float = 400.0,
                       step_ms: float = 1.0) -> np.ndarray:
    """Each fused frame's instant as a fractional frame of the truth clip (at FPS): its timestamp (a
    capture instant on the server's clock) after the first fused frame's, scaled back by `speed`,
    plus one constant shift for the run, searched within +-search_ms (the first fused frame is not
    necessarily the clip's first, and the server's clock model may be off by a latency): the one
    that puts the fused frames nearest the truth (MPJPE)."""
    first = min(int(o.capture_us[np.nonzero(o.sent)[0][0]]) for o in outputs if o.sent.any())
    rel = (np.asarray(times_us, np.int64) - times_us[0]) * speed + (first - START_US)  # us after the clip's start
    shifts = np.arange(-search_ms, search_ms + step_ms / 2, step_ms) * 1000.0
    sub = slice(None, None, max(1, len(rel) // 300))  # the search on at most ~300 frames
    cost = [np.nanmean(np.linalg.norm(positions[sub] - truth_at(truth, (rel[sub] + d) * 1e-6 * FPS), axis=-1))
            for d in shifts]
    return (rel + shifts[int(np.nanargmin(cost))]) * 1e-6 * FPS


def _plots(out: Path, fused: dict, model, profile, truth) -> list[Path]:
    """The Fig. 10 plot (leg bone lengths over 50 frames) and MPJPE per joint, from each row's fused
    positions (`fused`: name -> (F, N, 3))."""
    require("matplotlib", "the demo's plots").use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    frames = len(truth)
    span = slice(min(60, frames - 50), min(60, frames - 50) + 50)  # 50 frames of walking
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for ax, (a, b) in zip(axes, evaluate.LEG_BONES):
        ia, ib = model.index(a), model.index(b)
        for m in ("state", "bone_length", "physical"):
            if m in fused:
                p = fused[m][span]
                ax.plot(np.linalg.norm(p[:, ib] - p[:, ia], axis=-1) * 100, label=m)
        ax.axhline(profile.bone_lengths[ib] * 100, color="k", linestyle="--", label="pre-measured")
        ax.set_title(f"{a} - {b}")
        ax.set_xlabel("frame")
        ax.set_ylabel("length (cm)")
    axes[0].legend()
    fig.suptitle("Fused leg bone lengths (cf. the paper's Fig. 10)")
    fig.tight_layout()
    paths.append(out / "fig10_leg_bones.png")
    with atomic_path(paths[-1]) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(13, 4.5))
    width = 0.8 / len(fused)
    for i, (m, p) in enumerate(fused.items()):
        ax.bar(np.arange(25) + i * width, evaluate.mpjpe_mm(p, truth, per_joint=True), width, label=m)
    ax.set_xticks(np.arange(25) + 0.4, model.joint_names, rotation=70, fontsize=8)
    ax.set_ylabel("MPJPE (mm)")
    ax.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    paths.append(out / "mpjpe_per_joint.png")
    with atomic_path(paths[-1]) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
    return paths


def print_table(result: dict, stream=sys.stdout) -> None:
    print(f"{Path(result['clip']).name}: {result['frames']} frames, {result['sensors']} virtual sensors, "
          f"{result['fused_frames_received']} fused frames from the server, {result['runtime_s']} s", file=stream)
    print(f"{'method':<26}{'MPJPE mm':>10}{'leg bone err mm':>17}{'jitter mm/s^2':>15}", file=stream)
    for name, row in result["methods"].items():
        print(f"{name:<26}{row.get('mpjpe_mm', float('nan')):>10.1f}{row.get('leg_bone_error_mm', float('nan')):>17.1f}"
              f"{row.get('jitter_mm_s2', float('nan')):>15.0f}", file=stream)
    rows = result["calibration"].items()
    if any("icp" in v for _, v in rows):
        cal = ", ".join(f"sensor {k}: {v['skeletons']['error_deg']:.2f} deg {v['skeletons']['error_m'] * 100:.1f} cm"
                        for k, v in rows)
        print(f"calibration from skeletons (error against the truth): {cal}", file=stream)
        cal = ", ".join(f"sensor {k}: {v['icp']['error_deg']:.2f} deg {v['icp']['error_m'] * 100:.2f} cm"
                        + ("" if v["status"] == "refined" else f" ({v['status']}: {v.get('reason', '')})")
                        for k, v in rows)
        print(f"after ICP on the depth views and the pose graph: {cal}", file=stream)
    else:
        cal = ", ".join(f"sensor {k}: {v['error_deg']:.1f} deg {v['error_m'] * 100:.1f} cm"
                        for k, v in rows)
        print(f"calibration from skeletons (error against the truth): {cal}", file=stream)
    print("outputs: " + ", ".join(result["outputs"]), file=stream)
