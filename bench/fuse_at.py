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

Run: .venv/bin/python bench/fuse_at.py [--seconds 4] [--latencies 0,10,20,33,40,50,70]
[--q 1,10,100]
"""

from __future__ import annotations

import argparse

import numpy as np

import mvmocap as mm
from mvmocap.sim import mocap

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


def kalman(rig, q, latency_ms, seconds, noise_m, seed=0):
    """The per-joint asynchronous Kalman filter at 30 Hz instants (the first sensor's grid)."""
    events, clip, fps, seconds = sensor_frames(rig, seconds, noise_m, seed)
    r = noise_m**2
    latency = latency_ms * 1000.0
    fused = []
    first = min(e[3] for e in events)
    t = float(first)
    while t < events[-1][0]:
        release = t + latency
        frames = sorted((e for e in events if e[0] <= release), key=lambda e: e[3])
        if frames:
            # forward: per joint and axis [position, velocity]; one covariance for all (equal noise)
            x = np.zeros((75, 2))
            x[:, 0] = frames[0][4].reshape(-1)
            p = np.diag([r, 1.0])
            at = frames[0][3]
            states = [(at, x.copy(), p.copy(), x.copy(), p.copy())]  # (time, filtered x, P, predicted x, P)
            for _, _, _, capture, pose in frames[1:]:
                dt = (capture - at) * 1e-6
                f = np.array([[1.0, dt], [0.0, 1.0]])
                qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
                xp, pp = x @ f.T, f @ p @ f.T + qm
                k = pp[:, 0] / (pp[0, 0] + r)
                x = xp + np.outer(pose.reshape(-1) - xp[:, 0], k)
                p = pp - np.outer(k, pp[0, :])
                at = capture
                states.append((at, x.copy(), p.copy(), xp, pp))
            # the instant: predicted from the last frame before it, then smoothed back from the later ones
            before = [i for i, st in enumerate(states) if st[0] <= t]
            if before:
                i = before[-1]
                ti, xi, pi = states[i][0], states[i][1], states[i][2]
                dt = (t - ti) * 1e-6
                f = np.array([[1.0, dt], [0.0, 1.0]])
                xt, pt = xi @ f.T, f @ pi @ f.T + q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
                if i + 1 < len(states):
                    # RTS from the end back to the first frame after t, then to t
                    xs, ps = states[-1][1], states[-1][2]
                    for j in range(len(states) - 2, i, -1):
                        tj, xj, pj = states[j][0], states[j][1], states[j][2]
                        dtj = (states[j + 1][0] - tj) * 1e-6
                        fj = np.array([[1.0, dtj], [0.0, 1.0]])
                        g = pj @ fj.T @ np.linalg.inv(states[j + 1][4])
                        xs, ps = xj + (xs - states[j + 1][3]) @ g.T, pj + g @ (ps - states[j + 1][4]) @ g.T
                    nxt = states[i + 1]
                    dtn = (nxt[0] - t) * 1e-6
                    fn = np.array([[1.0, dtn], [0.0, 1.0]])
                    ppn = fn @ pt @ fn.T + q * np.array([[dtn**3 / 3, dtn**2 / 2], [dtn**2 / 2, dtn]])
                    g = pt @ fn.T @ np.linalg.inv(ppn)
                    xt = xt + (xs - xt @ fn.T) @ g.T
                fused.append((int(t), xt[:, 0].reshape(1, 25, 3), release))
        t += 1e6 / 30.0
    return score(fused, clip, fps, seconds, 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--noise", type=float, default=0.01, help="per-axis joint error, m")
    parser.add_argument("--latencies", default="0,10,20,33,40,50,70", help="--latency values, ms")
    parser.add_argument("--q", default="1,10,100", help="the Kalman filter's acceleration noise densities, m^2/s^3")
    args = parser.parse_args()
    latencies = [float(x) for x in args.latencies.split(",")]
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
        for q in (float(x) for x in args.q.split(",")):
            for lat in latencies:
                n, mpjpe, age = kalman(rig, q, lat, args.seconds, args.noise)
                print(f"  {f'Kalman q {q:g}, latency {lat:g}':<34}{n:>8}{mpjpe:>10.1f}{age:>8.1f}")


if __name__ == "__main__":
    main()
