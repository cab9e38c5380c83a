"""Virtual Kinect v2 sensors: what several sensors would report of a ground-truth skeleton motion.

Each sensor has a pose (``T_world_sensor``, Kinect camera space: x to the sensor's left, y up,
z out of the lens), the depth camera's field of view (70.6 x 60 degrees) and range (0.5-4.5 m),
and reports the body in its own camera space with Kinect-like errors:

- joint noise growing with distance, sigma = 5 mm + 5 mm/m x (distance - 1 m), and a fixed per-joint
  bias of up to 1.5 cm; Wang et al. ("Evaluation of pose tracking accuracy in the first and second
  generations of Microsoft Kinect", ICHI 2015) report Kinect v2 joint errors of a few cm, lowest
  for the torso and growing with distance and for the extremities;
- self-occlusion: a joint behind the torso as seen from the sensor is Inferred, with 3x the noise;
- occluders (boxes, e.g. a table): joints hidden behind them are Inferred, placed with 4x the noise
  (Kinect guesses them) and their bones stretched, as the paper's motivating case;
- a person facing away is tracked mirrored: left and right swapped, every joint Tracked;
- bone lengths that jitter frame to frame, dropped frames, lost (NotTracked) joints;
- its own clock: an offset of seconds and a little jitter on each timestamp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .depthsim import FOV_DEG, RANGE_M, Box, look_at

__all__ = ["Occluder", "VirtualSensor", "SensorOutput", "ring_of_sensors", "simulate"]

TORSO = ("SpineBase", "SpineMid", "SpineShoulder", "HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight")

#: An axis-aligned box in the world (metres), e.g. a table in front of the legs: the depth
#: simulator's furniture box.
Occluder = Box


@dataclass
class VirtualSensor:
    pose: "_core.Transform"                 # T_world_sensor
    sensor_id: int = 0
    clock_offset_us: int = 0
    clock_jitter_us: float = 500.0
    drop_probability: float = 0.01          # a whole frame not sent
    lost_probability: float = 0.005         # a joint reported NotTracked
    noise_m: float = 0.005                  # at 1 m
    noise_per_m: float = 0.005              # growth with distance
    bias_m: float = 0.015                   # per-joint bias, at most
    bone_jitter: float = 0.02               # relative, per frame and bone


@dataclass
class SensorOutput:
    """One sensor's stream: positions (F, N, 3) camera space (NaN where NotTracked), states (F, N),
    timestamps_us (F,) on its clock, sent (F,) False for dropped frames, mirrored (F,) bool."""

    sensor: VirtualSensor
    positions: np.ndarray
    states: np.ndarray
    timestamps_us: np.ndarray
    sent: np.ndarray
    mirrored: np.ndarray


def ring_of_sensors(count: int = 3, radius: float = 2.5, height: float = 1.0, yaw_deg: float = 0.0,
                    centre=(0.0, 0.0, 0.0), arc_deg: float = 120.0, seed: int = 0) -> list[VirtualSensor]:
    """`count` sensors on an arc of `arc_deg` (centred on `yaw_deg`, measured from the world's -Z
    side, where the person faces) of `radius` around `centre`, at `height`, looking at the centre
    0.9 m up; their clocks seconds apart."""
    if count < 1:
        raise ValueError("count: at least one sensor")
    rng = np.random.default_rng(seed)
    centre = np.asarray(centre, float)
    sensors = []
    for k in range(count):
        a = np.radians(yaw_deg + (arc_deg * (k / (count - 1) - 0.5) if count > 1 else 0.0))
        position = centre + [radius * np.sin(a), height, -radius * np.cos(a)]
        pose = look_at(position, centre + [0.0, 0.9, 0.0])
        sensors.append(VirtualSensor(pose, sensor_id=k, clock_offset_us=int(rng.integers(-5_000_000, 5_000_000))))
    return sensors


def _mirror_index(model) -> np.ndarray:
    names = model.joint_names
    swap = []
    for n in names:
        other = n.replace("Left", "#").replace("Right", "Left").replace("#", "Right")
        swap.append(names.index(other) if other in names else names.index(n))
    return np.array(swap)


def _topological(parents: np.ndarray) -> list[int]:
    order = [int(np.nonzero(parents < 0)[0][0])]
    for j in order:
        order += [int(c) for c in np.nonzero(parents == j)[0]]
    return order


def _ray_hits_box(origin, points, lo, hi) -> np.ndarray:
    """Whether the segment origin -> point passes through the box, for (F, N, 3) points."""
    d = points - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (np.asarray(lo) - origin) / d, (np.asarray(hi) - origin) / d
    near = np.nanmax(np.minimum(t1, t2), axis=-1)
    far = np.nanmin(np.maximum(t1, t2), axis=-1)
    return (near <= far) & (far > 0) & (near < 0.98)  # the box lies between the sensor and the joint


def simulate(truth: np.ndarray, sensors: list[VirtualSensor], fps: float = 30.0, occluders=(),
             model=None, seed: int = 0, start_us: int = 1_700_000_000_000_000) -> list[SensorOutput]:
    """What each sensor reports of `truth` (F, N, 3) world-frame joints at `fps`."""
    model = model or _core.kinect_v2()
    truth = np.asarray(truth, dtype=float)
    f, n, _ = truth.shape
    rng = np.random.default_rng(seed)
    index = {name: i for i, name in enumerate(model.joint_names)}
    torso = [index[t] for t in TORSO]
    swap = _mirror_index(model)
    parents = np.array(model.parents)
    order = _topological(parents)
    half_h, half_v = (np.tan(np.radians(v / 2)) for v in FOV_DEG)
    outputs = []
    for s in sensors:
        origin = s.pose.translation
        cam = s.pose.inverse().apply(truth.reshape(-1, 3)).reshape(f, n, 3)
        dist = np.linalg.norm(cam, axis=-1)
        visible = (cam[..., 2] > RANGE_M[0]) & (cam[..., 2] < RANGE_M[1]) & \
                  (np.abs(cam[..., 0]) < half_h * cam[..., 2]) & (np.abs(cam[..., 1]) < half_v * cam[..., 2])
        # Facing: the body's forward (up x right, from the hips and shoulders) against the sensor.
        right = truth[:, index["HipRight"]] - truth[:, index["HipLeft"]] + \
            truth[:, index["ShoulderRight"]] - truth[:, index["ShoulderLeft"]]
        up = truth[:, index["SpineShoulder"]] - truth[:, index["SpineBase"]]
        forward = np.cross(up, right)
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
        to_sensor = origin - truth[:, index["SpineBase"]]
        to_sensor /= np.linalg.norm(to_sensor, axis=-1, keepdims=True)
        facing = np.sum(forward * to_sensor, axis=-1)
        mirrored = facing < -0.3
        # Self-occlusion: a joint farther from the sensor than the torso plane and behind it.
        torso_centre = truth[:, torso].mean(axis=1)
        depth_vs_torso = np.einsum("fnk,fk->fn", truth - torso_centre[:, None], -to_sensor)
        lateral = np.linalg.norm(np.cross(truth - torso_centre[:, None], to_sensor[:, None]), axis=-1)
        self_hidden = (depth_vs_torso > 0.08) & (lateral < 0.18)
        hidden = np.zeros((f, n), dtype=bool)
        for box in occluders:
            hidden |= _ray_hits_box(origin, truth, box.lo, box.hi)
        states = np.where(visible, 2, 0).astype(np.uint8)
        states[(self_hidden | hidden) & visible] = 1
        sigma = s.noise_m + s.noise_per_m * np.clip(dist - 1.0, 0.0, None)
        sigma = np.where(hidden, 4.0 * sigma, np.where(self_hidden, 3.0 * sigma, sigma))
        bias = rng.uniform(-s.bias_m, s.bias_m, (n, 3))
        noisy = cam + bias + rng.normal(size=cam.shape) * sigma[..., None]
        # Bone lengths jitter, and Kinect guesses hidden limbs too long: each bone is stretched and
        # everything below it moves along (root first, so the displacements add up the chain).
        shift = np.zeros_like(noisy)
        for j in order[1:]:
            p = parents[j]
            bone = noisy[:, j] - noisy[:, p]
            stretch = rng.normal(0.0, s.bone_jitter, f) + np.where(hidden[:, j], 0.25, 0.0)
            shift[:, j] = shift[:, p] + bone * stretch[:, None]
        noisy += shift
        noisy[mirrored] = noisy[mirrored][:, swap]
        states[mirrored] = np.where(states[mirrored][:, swap] > 0, 2, 0)
        lost = rng.random((f, n)) < s.lost_probability
        states[lost] = 0
        noisy[states == 0] = np.nan
        sent = rng.random(f) >= s.drop_probability
        stamps = start_us + s.clock_offset_us + np.round(np.arange(f) * 1e6 / fps +
                                                         rng.normal(0.0, s.clock_jitter_us, f)).astype(np.int64)
        outputs.append(SensorOutput(s, noisy, states, stamps, sent, mirrored))
    return outputs
