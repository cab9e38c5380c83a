"""Virtual Kinect v2 sensors: what several sensors would report of a ground-truth skeleton motion.

Each sensor has a pose (``T_world_sensor``, Kinect camera space: x to the sensor's left, y up,
z out of the lens), the depth camera's field of view (70.6 x 60 degrees) and range (0.5-4.5 m),
and reports the body in its own camera space with the errors of an `ErrorModel`. The default,
`KINECT_V2`, is fitted to real three-camera Kinect v2 takes (NTU RGB+D; ``bench/errors.py``
prints real against simulated, docs/method.md has the table). A real Kinect's errors are slow and
follow its body model: frame to frame its joints barely move (a few mm), two sensors' estimates of
one joint lie centimetres apart (decimetres for hands and feet), and its bone lengths stay near
the true ones while wandering by a centimetre or two. So a sensor's skeleton is

- the true one rebuilt from the root out with each bone's direction turned a little (a constant
  angle per take plus a slow drift, by joint group: torso, arms, hands, knees, ankles, feet,
  `mvmocap.io.tracks.GROUPS`) and its length stretched a little, the whole shifted by an offset, plus
  a small white jitter; all of it growing with distance and with the angle between the body's
  facing and the sensor;
- Inferred spells on limb joints beyond the geometric ones: a joint behind the torso as seen from
  the sensor (self-occlusion) and joints hidden behind occluders (boxes, e.g. a table: their bones
  wander more and come out longer, the paper's motivating case);
- a person facing away is tracked mirrored: left and right swapped, every joint Tracked;
- dropped frames and lost (NotTracked) joints;
- its own time: each sensor captures on its own clock (a phase within the frame interval, random
  per sensor unless set, its own rate, a little capture jitter) and reports the truth at its own
  capture instants (the clip interpolated in time), stamped on its clock (an offset of seconds
  from the server's); its tracker hands each frame over `latency_us` after capture. `simulate(...,
  timing="lockstep")` captures every sensor at the clip's frames instead.

`LITERATURE` is the earlier model from published single-sensor figures (white noise of 5 mm +
5 mm/m beyond 1 m and a per-joint bias of about 1 cm; Wang et al., ICHI 2015): kept to compare.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ..io.tracks import groups_of
from .depth import FOV_DEG, RANGE_M, Box, look_at


__all__ = ["Occluder", "ErrorModel", "KINECT_V2", "LITERATURE", "VirtualSensor", "SensorOutput", "ring_of_sensors",
           "simulate", "truth_at", "capture_times_us", "TIMINGS", "KINECT_V2_LATENCY_US", "AZURE_KINECT_LATENCY_US"]

TORSO = ("SpineBase", "SpineMid", "SpineShoulder", "HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight")

#: An axis-aligned box in the world (metres), e.g. a table in front of the legs: the depth
#: simulator's furniture box.
Occluder = Box


def _groups(torso, arms, hands, knees, ankles, feet) -> dict:
    return {"torso": torso, "arms": arms, "hands": hands, "knees": knees, "ankles": ankles, "feet": feet}


@dataclass(frozen=True)
class ErrorModel:
    """A Kinect-class body tracker's errors. A sensor's skeleton is the true one with each bone's
    direction turned a little (a constant angle per take and a slow drift, per axis, by the group of
    the bone's child joint: `mvmocap.io.tracks.GROUPS`) and its length stretched slowly, built from the
    root out so that the errors add up the chain while bone lengths stay near the true ones (as a
    real tracker's, which fits a body model), the whole skeleton shifted by a constant offset, and
    white jitter on each joint. Figures are at 3 m from the sensor, the body facing it."""

    root_offset_m: float = 0.0  # the whole skeleton, per axis, constant over a take
    root_drift_m: float = 0.0   # the same, slowly varying
    offset_rad: dict | None = None  # bone direction, constant over a take, per axis
    drift_rad: dict | None = None   # bone direction, slowly varying (time constant drift_s)
    jitter_m: dict | None = None    # white, frame to frame, per axis
    drift_s: float = 1.0
    stretch_s: float = 0.25   # the time constant of the bones' stretching
    per_m: float = 0.15       # relative growth per metre of distance beyond 3 m (shrinking nearer)
    facing_gain: float = 0.5  # relative growth from facing the sensor to side on (x angle / 90 deg)
    bone_stretch: float = 0.0  # relative, slowly varying (stretch_s), per bone
    inferred_rate: dict | None = None  # per frame, that a joint starts an Inferred spell, per group
    inferred_frames: float = 6.0  # the spell's mean length
    inferred_noise: float = 1.0  # factor on a self-hidden or randomly Inferred joint's drift and jitter
    inferred_stretch: float = 0.0  # how much longer such a joint's bone comes out
    hidden_noise: float = 4.0   # the same for a joint hidden behind an occluder (not fitted: no such take)
    hidden_stretch: float = 0.25  # how much longer a hidden joint's bone comes out (not fitted)
    lost_probability: float = 0.0  # a joint reported NotTracked
    # LITERATURE: white noise of 5 mm + 5 mm/m beyond 1 m and a constant per-joint bias of this
    # (per axis), inferred_noise and hidden_noise on the noise, instead of the above
    white_bias_m: float | None = None


#: Fitted to real Kinect v2 takes (`bench/errors.py`: NTU RGB+D S001, three cameras at -45/0/+45
#: degrees, 2.5-4 m away, each take calibrated on itself; docs/method.md has the whole table).
#: Beside each parameter, what it reproduces: real -> simulated, pooled over the takes.
KINECT_V2 = ErrorModel(
    # spread between views (a sensor's Tracked joint to the median of the others'), mm: all 50 -> 43;
    # torso 35 -> 27, arms 39 -> 45, hands 100 -> 65, knees 74 -> 65, ankles 71 -> 76, feet 74 -> 78
    root_offset_m=0.02, root_drift_m=0.015,
    offset_rad=_groups(0.06, 0.03, 1.3, 0.06, 0.02, 0.10),
    drift_rad=_groups(0.035, 0.01, 0.4, 0.03, 0.01, 0.04),
    # frame-to-frame second difference (median), mm: torso 4.6 -> 4.2, arms 11 -> 11, hands 30 -> 34,
    # knees 6.0 -> 7.8, ankles 7.9 -> 8.8, feet 9.1 -> 9.1
    jitter_m=_groups(0.0005, 0.0015, 0.006, 0.0003, 0.0006, 0.0005),
    drift_s=1.0,
    # spread by distance (2.5-4 m only in the real takes; the literature's growth is steeper)
    per_m=0.15,
    # spread by the body's facing to the sensor, mm: 0-20 deg 48 -> 42, 20-40 deg 42 -> 40,
    # 40-60 deg 73 -> 43, 60-90 deg 65 -> 49
    facing_gain=1.0,
    # the bones' spread over time, both ends Tracked, mm: legs 17 -> 16, all bones 13 -> 10
    bone_stretch=0.07, stretch_s=0.25,
    # Inferred: all joints 14 % -> 15 %, ankles and feet 20 % -> 19 %, spells 6.4 -> 6.7 frames
    inferred_rate=_groups(0.0, 0.03, 0.042, 0.025, 0.038, 0.038), inferred_frames=6.0,
    # Inferred leg bones no noisier than Tracked (spread 13 mm -> 11 mm) and a little longer
    # (2.3 % -> 1.0 %)
    inferred_noise=1.0, inferred_stretch=0.02,
    # NotTracked: 0.0 % (NTU's files carry states 1 and 2 only); left/right swaps: none in the real
    # takes (nobody turns away), so the mirroring of a body facing away is not fitted
    lost_probability=0.0,
)

#: The earlier model from single-sensor figures in the literature (white noise, small biases).
LITERATURE = ErrorModel(bone_stretch=0.02, inferred_noise=3.0, lost_probability=0.005, white_bias_m=0.0087)


#: Tracker latencies (capture to send) of real body trackers, microseconds: Kinect v2's SDK
#: (60-120 ms) and Azure Kinect Body Tracking (about 250 ms on a GPU), as their users report them.
KINECT_V2_LATENCY_US = 90_000.0
AZURE_KINECT_LATENCY_US = 250_000.0

TIMINGS = ("free", "lockstep")


@dataclass
class VirtualSensor:
    """A virtual sensor: where it stands, and its clock. It captures on its own clock: at
    ``capture_phase_us + capture_offset_us + k / rate_hz`` (k = 0, 1, ...) after the truth clip's
    start, each instant off by a white `capture_jitter_us`; its tracker hands each frame to the
    sender `latency_us` after its capture; its clock reads the server's plus `clock_offset_us` (and
    a white `clock_jitter_us` on each timestamp read). `capture_phase_us` None: drawn by `simulate`
    (uniform over one frame interval, from its seed) unless it runs in lockstep; `rate_hz` None:
    `simulate`'s fps."""

    pose: "_core.Transform"                 # T_world_sensor
    sensor_id: int = 0
    clock_offset_us: int = 0                # its clock minus the server's
    clock_jitter_us: float = 0.0            # white, on each timestamp as read (the pose is not moved)
    drop_probability: float = 0.01          # a whole frame not sent
    capture_offset_us: float = 0.0          # added to its phase: captured this much later (also in lockstep)
    errors: ErrorModel = field(default_factory=lambda: KINECT_V2)
    capture_phase_us: float | None = None   # its first capture after the clip's start (None: random)
    rate_hz: float | None = None            # its frame rate, e.g. 30, 15 or 5 (None: simulate's fps)
    capture_jitter_us: float = 300.0        # white, on each capture instant (the pose moves with it)
    latency_us: float = 0.0                 # capture to send (its tracker), e.g. KINECT_V2_LATENCY_US


@dataclass
class SensorOutput:
    """One sensor's stream: positions (F, N, 3) camera space (NaN where NotTracked), states (F, N),
    timestamps_us (F,) the capture instants on its clock, sent (F,) False for dropped frames,
    mirrored (F,) bool; capture_us (F,) the true capture instants on the server's clock (the
    positions are the truth there), send_us (F,) when its tracker hands each frame to the sender
    (capture_us + latency_us), on the server's clock. F may differ between sensors of different
    rates."""

    sensor: VirtualSensor
    positions: np.ndarray
    states: np.ndarray
    timestamps_us: np.ndarray
    sent: np.ndarray
    mirrored: np.ndarray
    capture_us: np.ndarray | None = None
    send_us: np.ndarray | None = None

    @property
    def latency_us(self) -> np.ndarray:
        """Capture to send, per frame."""
        return self.send_us - self.capture_us

    def truth_frames(self, fps: float, start_us: int) -> np.ndarray:
        """The capture instants as fractional frame indices of a truth clip at `fps` starting at `start_us`."""
        return (self.capture_us - start_us) * 1e-6 * fps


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


def _per_joint(values: dict, group: list[str]) -> np.ndarray:
    return np.array([values[g] for g in group])


def _drift(rng, shape, frames: float) -> np.ndarray:
    """A smooth unit-variance random process along axis 0: white noise through two first-order
    low-pass filters of a time constant of `frames` frames each (so that it wanders over seconds
    while moving little from one frame to the next), started in its steady state."""
    rho = np.exp(-1.0 / max(frames, 1e-9))
    burn = int(np.ceil(5 * frames))
    step = rng.normal(size=(shape[0] + burn,) + tuple(shape[1:])) * np.sqrt(1.0 - rho * rho)
    a = np.zeros(shape[1:])
    b = np.zeros(shape[1:])
    out = np.empty(shape)
    for t in range(shape[0] + burn):
        a = rho * a + step[t]
        b = rho * b + np.sqrt(1.0 - rho * rho) * a
        if t >= burn:
            out[t - burn] = b
    return out / np.sqrt((1.0 + rho * rho) / (1.0 - rho * rho))


def _spells(rng, frames: int, rate: np.ndarray, mean_frames: float) -> np.ndarray:
    """(F, N) bool: spells starting with probability rate[j] per frame on joint j, each lasting a
    geometric number of frames of mean `mean_frames`."""
    out = np.zeros((frames, len(rate)), dtype=bool)
    for t0, j in zip(*np.nonzero(rng.random((frames, len(rate))) < rate)):
        out[t0:t0 + int(rng.geometric(1.0 / max(mean_frames, 1.0))), j] = True
    return out


def truth_at(truth: np.ndarray, frames) -> np.ndarray:
    """The motion at fractional frame indices `frames` (linear between frames, held at the ends)."""
    at = np.clip(np.asarray(frames, float), 0, len(truth) - 1)
    lo = np.floor(at).astype(int)
    hi = np.minimum(lo + 1, len(truth) - 1)
    a = (at - lo)[:, None, None]
    return truth[lo] * (1 - a) + truth[hi] * a


def capture_times_us(sensors: list[VirtualSensor], frames: int, fps: float = 30.0, seed: int = 0,
                     timing: str = "free") -> list[np.ndarray]:
    """Each sensor's capture instants, microseconds after a truth clip's start (its first frame), as
    `simulate` takes them: its phase (random over one frame interval where None, in "free" timing;
    0 in "lockstep"), plus its capture_offset_us, k / rate, plus its capture jitter ("free" only).
    A sensor at the clip's rate captures `frames` times (its last capture may fall a phase beyond the
    clip's end: the truth is held there); a slower one as many times as fit in the clip."""
    if timing not in TIMINGS:
        raise ValueError(f"timing: one of {', '.join(TIMINGS)}, not {timing!r}")
    rng = np.random.default_rng([seed, 0x71AE])  # apart from the errors' stream: lockstep keeps its outputs
    out = []
    for s in sensors:
        rate = float(s.rate_hz or fps)
        if not rate > 0:
            raise ValueError(f"sensor {s.sensor_id}: rate_hz must be > 0")
        period = 1e6 / rate
        phase = rng.uniform(0.0, period)  # drawn for every sensor: one sensor's setting moves no other's
        jitter = rng.normal(0.0, 1.0, frames)
        if timing == "lockstep":
            phase, jitter = 0.0, jitter * 0.0
        else:
            phase = phase if s.capture_phase_us is None else float(s.capture_phase_us)
            jitter = jitter * s.capture_jitter_us
        count = frames if rate == fps else max(1, int(np.floor((frames - 1) / fps * rate)) + 1)
        out.append(phase + s.capture_offset_us + np.arange(count) * period + jitter[:count])
    return out


def _rotated(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Vectors v (F, 3) turned by the rotation vectors w (F, 3) (Rodrigues)."""
    theta = np.linalg.norm(w, axis=-1, keepdims=True)
    k = w / np.where(theta > 0, theta, 1.0)
    cos, sin = np.cos(theta), np.sin(theta)
    return v * cos + np.cross(k, v) * sin + k * np.sum(k * v, axis=-1, keepdims=True) * (1.0 - cos)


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
             model=None, seed: int = 0, start_us: int = 1_700_000_000_000_000,
             timing: str = "free") -> list[SensorOutput]:
    """What each sensor reports of `truth` (F, N, 3) world-frame joints at `fps`, the clip's first
    frame at `start_us` on the server's clock. timing "free" (the default): each sensor captures on
    its own clock (`VirtualSensor`: a phase random per sensor from `seed` unless set, its rate, its
    capture jitter) and reports the truth at its own capture instants; "lockstep": every sensor
    captures at the clip's frame instants (phase 0, no capture jitter; a capture_offset_us still
    applies), as all sensors did before sensors had their own clocks."""
    model = model or _core.kinect_v2()
    truth = np.asarray(truth, dtype=float)
    f, n, _ = truth.shape
    rng = np.random.default_rng(seed)
    index = {name: i for i, name in enumerate(model.joint_names)}
    torso = [index[t] for t in TORSO]
    group = groups_of(model)
    swap = np.array(model.mirror_joints())
    parents = np.array(model.parents)
    order = _topological(parents)
    half_h, half_v = (np.tan(np.radians(v / 2)) for v in FOV_DEG)
    outputs = []
    for s, at_us in zip(sensors, capture_times_us(sensors, len(truth), fps, seed, timing)):
        origin = s.pose.translation
        rate = float(s.rate_hz or fps)  # the error processes run on the sensor's own frames
        seen = truth_at(truth, at_us * 1e-6 * fps) if timing == "free" or s.capture_offset_us or rate != fps \
            else truth  # lockstep at the clip's rate: exactly its frames
        f = len(seen)
        cam = s.pose.inverse().apply(seen.reshape(-1, 3)).reshape(f, n, 3)
        dist = np.linalg.norm(cam, axis=-1)
        visible = (cam[..., 2] > RANGE_M[0]) & (cam[..., 2] < RANGE_M[1]) & \
                  (np.abs(cam[..., 0]) < half_h * cam[..., 2]) & (np.abs(cam[..., 1]) < half_v * cam[..., 2])
        # Facing: the body's forward (up x right, from the hips and shoulders) against the sensor.
        right = seen[:, index["HipRight"]] - seen[:, index["HipLeft"]] + \
            seen[:, index["ShoulderRight"]] - seen[:, index["ShoulderLeft"]]
        up = seen[:, index["SpineShoulder"]] - seen[:, index["SpineBase"]]
        forward = np.cross(up, right)
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
        to_sensor = origin - seen[:, index["SpineBase"]]
        to_sensor /= np.linalg.norm(to_sensor, axis=-1, keepdims=True)
        facing = np.sum(forward * to_sensor, axis=-1)
        mirrored = facing < -0.3
        # Self-occlusion: a joint farther from the sensor than the torso plane and behind it.
        torso_centre = seen[:, torso].mean(axis=1)
        depth_vs_torso = np.einsum("fnk,fk->fn", seen - torso_centre[:, None], -to_sensor)
        lateral = np.linalg.norm(np.cross(seen - torso_centre[:, None], to_sensor[:, None]), axis=-1)
        self_hidden = (depth_vs_torso > 0.08) & (lateral < 0.18)
        hidden = np.zeros((f, n), dtype=bool)
        for box in occluders:
            hidden |= _ray_hits_box(origin, seen, box.lo, box.hi)
        states = np.where(visible, 2, 0).astype(np.uint8)
        states[(self_hidden | hidden) & visible] = 1
        e = s.errors
        if e.white_bias_m is not None:
            sigma = 0.005 + 0.005 * np.clip(dist - 1.0, 0.0, None)
            sigma = np.where(hidden, e.hidden_noise * sigma, np.where(self_hidden, e.inferred_noise * sigma, sigma))
            noisy = cam + rng.normal(size=(n, 3)) * e.white_bias_m + rng.normal(size=cam.shape) * sigma[..., None]
            stretch = rng.normal(0.0, e.bone_stretch, (f, n)) + np.where(hidden, e.hidden_stretch, 0.0)
            shift = np.zeros_like(noisy)
            for j in order[1:]:  # each bone stretched, everything below it moving along
                p = parents[j]
                shift[:, j] = shift[:, p] + (noisy[:, j] - noisy[:, p]) * stretch[:, j, None]
            noisy += shift
        else:
            # Inferred spells on limb joints beyond the geometric ones.
            spells = _spells(rng, f, _per_joint(e.inferred_rate or _groups(*[0.0] * 6), group), e.inferred_frames)
            states[spells & (states == 2)] = 1
            angle = np.degrees(np.arccos(np.clip(facing, -1.0, 1.0)))
            side_on = np.minimum(angle, 90.0) / 90.0  # beyond side on: no real figure, held
            scale = np.clip(1.0 + e.per_m * (dist - 3.0), 0.3, None) * (1.0 + e.facing_gain * side_on)[:, None]
            # A guessed joint's bone wanders more and comes out longer (Kinect guesses hidden limbs
            # too long: the paper's case).
            guess = np.where(hidden, e.hidden_noise, np.where(self_hidden | spells, e.inferred_noise, 1.0))
            stretch = _drift(rng, (f, n), rate * e.stretch_s) * e.bone_stretch + \
                np.where(hidden, e.hidden_stretch, np.where(self_hidden | spells, e.inferred_stretch, 0.0))
            turn = rng.normal(size=(n, 3)) * _per_joint(e.offset_rad, group)[:, None] + \
                _drift(rng, (f, n, 3), rate * e.drift_s) * _per_joint(e.drift_rad, group)[:, None] * guess[..., None]
            turn = turn * scale[..., None]
            root = model.root
            noisy = np.empty_like(cam)
            noisy[:, root] = cam[:, root] + (rng.normal(size=3) * e.root_offset_m + _drift(rng, (f, 3), rate * e.drift_s) *
                                             e.root_drift_m) * scale[:, root, None]
            for j in order[1:]:  # root first: a bone's error carries to everything below it
                p = parents[j]
                noisy[:, j] = noisy[:, p] + _rotated(cam[:, j] - cam[:, p], turn[:, j]) * (1.0 + stretch[:, j, None])
            noisy += rng.normal(size=cam.shape) * (_per_joint(e.jitter_m, group)[:, None] * scale[..., None] *
                                                   guess[..., None])
        noisy[mirrored] = noisy[mirrored][:, swap]
        states[mirrored] = np.where(states[mirrored][:, swap] > 0, 2, 0)
        lost = rng.random((f, n)) < e.lost_probability
        states[lost] = 0
        noisy[states == 0] = np.nan
        sent = rng.random(f) >= s.drop_probability
        capture = start_us + np.round(at_us).astype(np.int64)
        stamps = capture + s.clock_offset_us + np.round(rng.normal(0.0, 1.0, f) * s.clock_jitter_us).astype(np.int64)
        send = capture + int(round(s.latency_us))
        outputs.append(SensorOutput(s, noisy, states, stamps, sent, mirrored, capture, send))
    return outputs
