"""Fusion at output instants against grouping by capture time, measured with the server's engine.

Three sensors see one person (the bundled CMU walk, cmu_131_01, moved to 2.5 m in front of them),
each joint with its own Gaussian error (--noise, 10 mm per axis), all Tracked, in the world frame
(no rig). Each sensor captures at its own rate and phase; its datagram arrives 2 to 5 ms after the
capture (uniform). Fed to mm.Engine (no socket) with the arrival times, ticked every millisecond;
each fused frame is compared with the truth at its own timestamp (less the 2 ms minimum delay,
which the clock offset takes for the sensor's clock). Rigs:

- free-running: 30 fps each, phases 0 / 11 / 22 ms (sensors without a sync cable);
- wired: 30 fps each, phases 0 / 0.3 / 0.6 ms (sync cable, the subordinates' delays);
- mixed: 30 / 30 / 15 fps, phases 0 / 11 / 22 ms.

Printed per rig and setting: the fused frames, the MPJPE (mm, mean over frames and joints) and the
fused frame's median age when it goes out (ms after its timestamp).

Beside the engine's settings, the other way to bring free-running sensors to one instant: a
per-joint Kalman filter (constant velocity, white-noise acceleration of spectral density q, in
m^2/s^3) updated asynchronously at each sensor frame's own capture time, with the measurement
noise the sensors' (--noise; all joints Tracked, so every joint's covariance is the same), as
Malaguti, Carraro et al. (arXiv 1907.12112) do. At an output instant t released at t + latency
it uses the frames arrived by then: the filter predicted to t (latency 0), or smoothed back to t
(Rauch-Tung-Striebel) from the frames after it. q is swept (--q) and each value printed, so that
the filter is shown at its best.

Last, the same two on free-running virtual Kinect v2s with the errors fitted to real ones (the
demo's walk, the true rig), each at the clip's frame instants: the engine's rule
(mm.bodies_at_instants) followed by `state`, and the smoother at a 40 ms latency.

Run: .venv/bin/python bench/fuse_at.py [--seconds 4] [--latencies 0,10,20,33,40,50,70]
[--q 1,10,100] [--seeds 3]
"""

from __future__ import annotations

import argparse

import numpy as np

import mvmocap as mm
from mvmocap.sim import mocap
from mvmocap.workflows import demo

MIN_DELAY_US = 2000
START_US = 1_000_000
RIGS = {
    "free-running": [(30.0, 0.0), (30.0, 11.0), (30.0, 22.0)],
    "wired": [(30.0, 0.0), (30.0, 0.3), (30.0, 0.6)],
    "mixed 30/30/15": [(30.0, 0.0), (30.0, 11.0), (15.0, 22.0)],
}


def truth_clip():
    bvh = mocap.read_bvh(mocap.bundled_clip("cmu_131_01"))
    joints = mocap.cmu_to_kinect(bvh)
    joints = joints - joints[0, 0] + np.array([0.0, 0.95, 2.5])
    return joints, 1.0 / bvh.frame_time if hasattr(bvh, "frame_time") else 120.0


def truth_at(clip, fps, t_s):
    x = t_s * fps
    i = int(np.floor(x))
    i = min(max(i, 0), len(clip) - 2)
    w = x - i
    return (1 - w) * clip[i] + w * clip[i + 1]


def sensor_frames(rig, seconds, noise_m, seed=0):
    """Each sensor frame as (arrival, sensor, index, capture, pose), in arrival order."""
    rng = np.random.default_rng(seed)
    clip, fps = truth_clip()
    seconds = min(seconds, (len(clip) - 2) / fps - 0.1)
    events = []
    for sensor, (rate, phase_ms) in enumerate(rig):
        period = 1e6 / rate
        f = 0
        while (c := f * period + phase_ms * 1000) < seconds * 1e6:
            capture = START_US + int(round(c))
            arrival = capture + MIN_DELAY_US + int(rng.uniform(0, 3000))
            pose = truth_at(clip, fps, (capture - START_US) / 1e6) + rng.normal(0, noise_m, (25, 3))
            events.append((arrival, sensor, f, capture, pose))
            f += 1
    events.sort(key=lambda e: e[0])
    return events, clip, fps, seconds


def score(fused, clip, fps, seconds, delay_us):
    """MPJPE (mm) against the truth at each fused frame's instant (`delay_us` is the clock offset's
    share of the sensors' delay: the frame at t shows the body at t - delay), and the median age (ms)."""
    errors, ages = [], []
    for ts, positions, out_at in fused:
        t = (ts - delay_us - START_US) / 1e6
        if positions.shape[0] != 1 or not 0.2 < t < seconds - 0.2:
            continue
        errors.append(np.linalg.norm(positions[0] - truth_at(clip, fps, t), axis=1).mean())
        ages.append((out_at - ts + delay_us) / 1000.0)
    return len(fused), 1000 * float(np.mean(errors)), float(np.median(ages))


def run(rig, options, seconds, noise_m, seed=0):
    events, clip, fps, seconds = sensor_frames(rig, seconds, noise_m, seed)
    s = mm.ServerSettings()
    s.apply("method", "average")
    for k, v in options.items():
        s.apply(k, str(v))
    engine = mm.Engine(s)
    fused = []

    def take(out, now):
        for f in out.fused:
            fused.append((f.frame.timestamp_us, f.frame.positions, now))

    tracked = np.full((1, 25), 2)
    now = events[0][0]
    for arrival, sensor, f, capture, pose in events:
        while now + 1000 < arrival:
            now += 1000
            take(engine.tick(now), now)
        now = arrival
        take(engine.receive(mm.encode_frame(sensor, f, capture, pose[None], tracked), arrival, "127.0.0.1:4000"), now)
    for _ in range(200):
        now += 1000
        take(engine.tick(now), now)
    return score(fused, clip, fps, seconds, MIN_DELAY_US)


def _cv(dt_s, q):
    """Constant velocity over dt: the transition and the process noise (2 x 2)."""
    f = np.array([[1.0, dt_s], [0.0, 1.0]])
    return f, q * np.array([[dt_s**3 / 3, dt_s**2 / 2], [dt_s**2 / 2, dt_s]])


def kalman_smoother(frames, instants, latency_us, q, r):
    """The per-joint asynchronous Kalman filter over every sensor's frames, each an update at its
    own capture instant. frames: [(arrival, capture, positions (N, 3), states (N,))]; a joint's
    measurement variance r / its state weight (Tracked 0.7, Inferred 0.3, as `state` weighs them),
    NotTracked not measured. At instant t, released at t + latency_us: predicted to t from the
    frames captured before it, then smoothed back to t (Rauch-Tung-Striebel) from the frames
    arrived by then. Returns [(t, positions (N, 3) or None, release)]."""
    frames = sorted(frames, key=lambda e: e[1])
    n = frames[0][2].shape[0]
    weight = np.array([0.0, 0.3, 0.7]) / 0.7
    x = np.zeros((n, 3, 2))
    p = np.tile(np.diag([1e4, 1.0]), (n, 1, 1))
    at = frames[0][1]
    filtered = []  # (capture, x, P, predicted x, predicted P)
    for _, capture, z, st in frames:
        f, qm = _cv((capture - at) * 1e-6, q)
        xp = x @ f.T
        pp = f @ p @ f.T + qm
        seen = st > 0
        rj = r / np.where(seen, weight[st], 1.0)
        k = pp[:, :, 0] / (pp[:, 0, 0] + rj)[:, None]  # (N, 2)
        k[~seen] = 0.0
        x = xp + k[:, None, :] * (z - xp[..., 0])[..., None]
        p = pp - k[:, :, None] * pp[:, 0, None, :]
        at = capture
        filtered.append((capture, x, p, xp, pp))
    captures = np.array([e[1] for e in frames])
    arrivals = np.array([e[0] for e in frames])
    out = []
    for t in instants:
        release = t + latency_us
        i = int(np.searchsorted(captures, t, side="right")) - 1  # the last frame captured by t
        if i < 0:
            out.append((t, None, release))
            continue
        m = i
        while m + 1 < len(frames) and arrivals[m + 1] <= release:
            m += 1  # (frames sorted by capture: those arrived in order)
        ci, xi, pi = filtered[i][:3]
        f, qm = _cv((t - ci) * 1e-6, q)
        xt, pt = xi @ f.T, f @ pi @ f.T + qm
        if m > i:
            xs, ps = filtered[m][1], filtered[m][2]
            for j in range(m - 1, i, -1):
                cj, xj, pj = filtered[j][:3]
                fj, _ = _cv((filtered[j + 1][0] - cj) * 1e-6, q)
                g = pj @ fj.T @ np.linalg.inv(filtered[j + 1][4])
                xs = xj + np.einsum("nab,ncb->nca", g, xs - filtered[j + 1][3])
                ps = pj + g @ (ps - filtered[j + 1][4]) @ np.transpose(g, (0, 2, 1))
            fn, qn = _cv((filtered[i + 1][0] - t) * 1e-6, q)
            g = pt @ fn.T @ np.linalg.inv(fn @ pt @ fn.T + qn)
            xt = xt + np.einsum("nab,ncb->nca", g, xs - xt @ fn.T)
        out.append((t, xt[..., 0], release))
    return out


def kalman(rig, q, latency_ms, seconds, noise_m, seed=0):
    """The Kalman smoother on the white-noise rigs, at 30 Hz instants from the first capture."""
    events, clip, fps, seconds = sensor_frames(rig, seconds, noise_m, seed)
    frames = [(e[0], e[3], e[4], np.full(25, 2)) for e in events]
    first = min(e[3] for e in events)
    instants = first + np.arange(int((events[-1][0] - first) * 30e-6) + 1) * 1e6 / 30.0
    fused = [(int(t), p[None], rel) for t, p, rel in kalman_smoother(frames, instants, latency_ms * 1000.0, q, noise_m**2)
             if p is not None]
    return score(fused, clip, fps, seconds, 0)


def fitted(seeds, latency_ms, qs):
    """Free-running virtual Kinect v2s (the errors fitted to real ones) on the demo's walk, the true
    rig: the engine's rule (mm.bodies_at_instants, then `state`) against the Kalman smoother, on the
    same frames, at the clip's frame instants; MPJPE (mm) over the frames no sensor sees mirrored."""
    model = mm.kinect_v2()
    rows = {"instants (the engine's rule), state": []} | {f"Kalman q {q:g}, latency {latency_ms:g}": [] for q in qs}
    for seed in range(seeds):
        truth, _, _, outputs = demo.build_scene(mocap.bundled_clip("cmu_131_01"), 3, seed)
        instants = demo.START_US + np.round(np.arange(len(truth)) * 1e6 / demo.FPS).astype(np.int64)
        ref = outputs[0].sensor.pose.inverse()
        truth_world = ref.apply(truth.reshape(-1, 3)).reshape(truth.shape)
        poses = {o.sensor.sensor_id: ref @ o.sensor.pose for o in outputs}
        world, states, _ = demo.calibrated_inputs(outputs, poses, len(truth))  # the engine's rule
        frames = []  # every sensor frame in the world, for the filter
        for o in outputs:
            sent = o.sent
            w = poses[o.sensor.sensor_id].apply(np.nan_to_num(o.positions[sent]).reshape(-1, 3)).reshape(-1, 25, 3)
            frames += [(c + 2000, c, wi, si) for c, wi, si in zip(o.capture_us[sent], w, o.states[sent])]
        keep = ~demo.mirrored_frames(outputs, len(truth))
        keep[:2] = keep[-2:] = False
        fused = mm.Fuser(model, None, "state").fuse_batch(world, states)
        rows["instants (the engine's rule), state"].append(
            np.nanmean(np.linalg.norm(fused.positions[keep] - truth_world[keep], axis=-1)) * 1000)
        for q in qs:
            est = kalman_smoother(frames, instants, latency_ms * 1000.0, q, 0.01**2)
            p = np.stack([e[1] if e[1] is not None else np.full((25, 3), np.nan) for e in est])
            rows[f"Kalman q {q:g}, latency {latency_ms:g}"].append(
                np.nanmean(np.linalg.norm(p[keep] - truth_world[keep], axis=-1)) * 1000)
    return {k: float(np.mean(v)) for k, v in rows.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--noise", type=float, default=0.01, help="per-axis joint error, m")
    parser.add_argument("--latencies", default="0,10,20,33,40,50,70", help="--latency values, ms")
    parser.add_argument("--q", default="1,10,100", help="the Kalman filter's acceleration noise densities, m^2/s^3")
    parser.add_argument("--seeds", type=int, default=3, help="seeds of the fitted-error comparison")
    args = parser.parse_args()
    latencies = [float(x) for x in args.latencies.split(",")]
    qs = [float(x) for x in args.q.split(",")]
    settings = [("groups, --sync-window 12", {"fuse-at": "groups", "sync-window": 12}),
                ("groups, --sync-window 33", {"fuse-at": "groups", "sync-window": 33}),
                ("instants, --latency auto", {"fuse-at": "instants", "latency": "auto"})]
    settings += [(f"instants, --latency {lat:g}", {"fuse-at": "instants", "latency": lat}) for lat in latencies]
    for name, rig in RIGS.items():
        print(f"{name}: " + ", ".join(f"{r:g} fps at {p:g} ms" for r, p in rig))
        print(f"  {'setting':<34}{'fused':>8}{'MPJPE mm':>10}{'age ms':>8}")
        for label, options in settings:
            n, mpjpe, age = run(rig, options, args.seconds, args.noise)
            print(f"  {label:<34}{n:>8}{mpjpe:>10.1f}{age:>8.1f}")
        for q in qs:
            for lat in latencies:
                n, mpjpe, age = kalman(rig, q, lat, args.seconds, args.noise)
                print(f"  {f'Kalman q {q:g}, latency {lat:g}':<34}{n:>8}{mpjpe:>10.1f}{age:>8.1f}")
    print(f"fitted Kinect v2 errors, free-running, the true rig, seeds 0-{args.seeds - 1}: MPJPE mm")
    for label, mpjpe in fitted(args.seeds, 40.0, qs).items():
        print(f"  {label:<34}{mpjpe:>10.1f}")


if __name__ == "__main__":
    main()
