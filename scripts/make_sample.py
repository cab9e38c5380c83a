"""Writes python/mvmocap/data/sample_scene.npz, the bundled input of `mvmocap fuse`.

A synthetic scene with known ground truth (mvmocap.sim.poses): a person walking in place, seen by
three sensors with 1.5 cm joint noise. Sensor 2 has the legs hidden behind a table: they are
Inferred, noisier and the shins come out 8-14 cm too long. Sensor 1 bends the right knee the
impossible way in a third of the frames. A standing phase seen by sensor 0 alone is included for
measuring the body profile. Run: python scripts/make_sample.py
"""

from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.sim import poses

FRAMES, STANDING_FRAMES, SENSORS, SEED = 150, 60, 3, 2024


def main():
    model = mm.kinect_v2()
    rng = np.random.default_rng(SEED)
    truth = poses.walking(FRAMES)
    positions, states = poses.noisy_views(truth, SENSORS, noise_m=0.015, seed=SEED)

    legs = [model.index(n) for n in ("KneeLeft", "AnkleLeft", "FootLeft", "KneeRight", "AnkleRight", "FootRight")]
    states[:, 2, legs] = int(mm.TrackingState.INFERRED)
    positions[:, 2, legs] += rng.normal(0, 0.03, size=(FRAMES, len(legs), 3))
    for side in ("Left", "Right"):
        knee, ankle, foot = (model.index(n + side) for n in ("Knee", "Ankle", "Foot"))
        shin = positions[:, 2, ankle] - positions[:, 2, knee]
        stretch = rng.uniform(0.08, 0.14, size=(FRAMES, 1)) * shin / np.linalg.norm(shin, axis=1, keepdims=True)
        positions[:, 2, ankle] += stretch
        positions[:, 2, foot] += stretch

    # Sensor 1: the right shank mirrored about the thigh line (the knee bends forwards).
    bent = rng.random(FRAMES) < 0.33
    knee, ankle, foot, hip = (model.index(n) for n in ("KneeRight", "AnkleRight", "FootRight", "HipRight"))
    for f in np.flatnonzero(bent):
        p = positions[f, 1]
        axis = (p[knee] - p[hip]) / np.linalg.norm(p[knee] - p[hip])
        for j in (ankle, foot):
            v = p[j] - p[knee]
            p[j] = p[knee] + 2 * axis * (v @ axis) - v

    standing = poses.place(poses.pose()) + rng.normal(0, 0.01, size=(STANDING_FRAMES, 25, 3))
    yaw = np.radians([0.0, 120.0, 240.0])  # sensor 0 in front of the body, which faces -Z
    sensor_positions = np.c_[2.5 * np.sin(yaw), np.full(3, 1.0), -2.5 * np.cos(yaw)]
    out = Path(__file__).resolve().parents[1] / "python" / "mvmocap" / "data" / "sample_scene.npz"
    np.savez_compressed(
        out,
        model=np.array("kinect_v2"),
        positions=positions.astype(np.float32), states=states, truth=truth.astype(np.float32),
        sensor_positions=sensor_positions,
        standing_positions=standing.astype(np.float32),
        standing_states=np.full((STANDING_FRAMES, 25), int(mm.TrackingState.TRACKED), dtype=np.uint8),
        description=np.array(__doc__.split("\n\n")[1].replace("\n", " ")),
    )
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
