"""Synthetic depth views of a room, ray-cast like a Kinect v2: known ground truth for calibration
(also importable as `mvmocap.depthsim`).

A room is an axis-aligned box (floor at y = 0, Y up, metres) with furniture boxes in it, and
optionally a person (capsules along a skeleton's bones). A view is the depth image a sensor at
``T_world_sensor`` (Kinect camera space: x to the sensor's left, y up, z out of the lens) would
see: 512 x 424 pixels over 70.6 x 60 degrees, 0.5-4.5 m, with the errors of `DepthErrors`:

- axial noise growing with distance, sigma(z) = 1.0 mm + 0.4 mm/m^2 z^2 (an approximation of the
  Kinect v2 figures of Fankhauser et al., "Kinect v2 for mobile robot navigation: evaluation and
  modeling", ICAR 2015: about 1-2 mm at 1 m, 4-5 mm at 3 m);
- flying pixels: where the depth jumps (an object's silhouette against what lies behind), a
  time-of-flight pixel sees both surfaces and reports a depth between them (Fankhauser et al.,
  ibid.; Sarbolandi et al., "Kinect range sensing: structured-light versus time-of-flight Kinect",
  CVIU 2015);
- optionally a systematic depth bias growing with distance and multipath near concave corners
  (off by default: `bias_per_m`, `multipath_m`; for measuring what the rig inherits of them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core

WIDTH, HEIGHT = 512, 424
FOV_DEG = (70.6, 60.0)
RANGE_M = _core.DEPTH_RANGE_M  # Kinect v2's specified range, metres

__all__ = ["Box", "Room", "DepthErrors", "KINECT_V2_DEPTH", "default_room", "look_at", "person_capsules",
           "render_depth", "view_points", "WIDTH", "HEIGHT", "FOV_DEG"]


@dataclass
class DepthErrors:
    """What a simulated view gets wrong, per pixel (metres)."""

    noise: bool = True              # axial noise, sigma(z) = 1.0 mm + 0.4 mm/m^2 z^2
    flying_pixels: float = 0.5      # the fraction of depth-edge pixels reporting a depth between the two surfaces
    edge_jump_m: float = 0.05       # a depth edge: the 3 x 3 neighbourhood spans more than this
    bias_per_m: float = 0.0         # systematic: measured depth = z (1 + bias_per_m) (time of flight reads long)
    multipath_m: float = 0.0        # extra depth at a concave room corner (walls, floor, ceiling meeting) ...
    multipath_reach_m: float = 0.3  # ... fading linearly to 0 this far from the other surface


#: Kinect v2's random errors: noise and flying pixels; no bias (see DepthErrors).
KINECT_V2_DEPTH = DepthErrors()

#: Bone radii of the simulated person (metres) by the child joint's name; the head a sphere.
_RADII = {"SpineMid": 0.13, "SpineShoulder": 0.14, "SpineBase": 0.12, "Neck": 0.06, "Head": 0.1, "ShoulderLeft": 0.06,
          "ShoulderRight": 0.06, "ElbowLeft": 0.05, "ElbowRight": 0.05, "WristLeft": 0.04, "WristRight": 0.04,
          "HipLeft": 0.09, "HipRight": 0.09, "KneeLeft": 0.07, "KneeRight": 0.07, "AnkleLeft": 0.05,
          "AnkleRight": 0.05, "FootLeft": 0.04, "FootRight": 0.04}


@dataclass
class Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass
class Room:
    size: tuple[float, float, float] = (6.0, 3.0, 6.0)  # x, y (height), z; centred on x and z
    furniture: list[Box] = field(default_factory=list)

    @property
    def bounds(self):
        sx, sy, sz = self.size
        return np.array([-sx / 2, 0.0, -sz / 2]), np.array([sx / 2, sy, sz / 2])


def default_room() -> Room:
    """6 x 3 x 6 m with a table, a cupboard, a sofa and a pillar: enough structure for ICP."""
    return Room(furniture=[
        Box((-0.6, 0.0, -0.4), (0.6, 0.75, 0.4)),      # table
        Box((2.2, 0.0, -2.9), (2.9, 2.0, -1.9)),       # cupboard against a wall
        Box((-2.9, 0.0, 0.5), (-2.1, 0.8, 2.5)),       # sofa
        Box((1.2, 0.0, 1.4), (1.5, 3.0, 1.7)),         # pillar
        Box((-1.5, 0.0, -2.95), (-0.3, 1.1, -2.6)),    # low shelf
    ])


def look_at(position, target, up=(0.0, 1.0, 0.0)) -> _core.Transform:
    """T_world_sensor of a sensor at `position` looking at `target` (Kinect axes: +z forward,
    +y up, +x to the sensor's left)."""
    position, target, up = (np.asarray(v, dtype=float) for v in (position, target, up))
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return _core.Transform(np.column_stack([x, y, z]), position)


def person_capsules(joints, model=None) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """A person as capsules (end a, end b, radius in metres) along the bones of `joints` (N, 3),
    world coordinates of `model`'s joints (default Kinect v2); bones whose child has no radius in
    the table (hands, thumbs) are left out, the head is a sphere."""
    model = model or _core.kinect_v2()
    joints = np.asarray(joints, dtype=float)
    names = model.joint_names
    out = []
    for child, parent in enumerate(model.parents):
        radius = _RADII.get(names[child])
        if parent < 0 or radius is None or not np.all(np.isfinite(joints[[child, parent]])):
            continue
        if names[child] == "Head":
            out.append((joints[child], joints[child], radius))
        else:
            out.append((joints[parent], joints[child], radius))
    return out


def _ray_capsules(o, d, capsules, depth):
    """Nearest hit (ray parameter) of rays o + t d against capsules, as spheres strung along each
    bone (half a radius apart: the surface within 3.2 % of the radius), where nearer than `depth`.
    Only the rays through the person's bounding sphere are traced."""
    spheres = []
    for a, b, r in capsules:
        steps = max(1, int(np.ceil(np.linalg.norm(b - a) / (r / 2))))
        spheres += [(a + (b - a) * k / steps, r) for k in range(steps + 1)]
    centres = np.array([c for c, _ in spheres])
    middle = centres.mean(axis=0)
    bound = float(np.max(np.linalg.norm(centres - middle, axis=1) + [r for _, r in spheres]))

    def hits(rays, c, r):
        oc = o - c
        dd = np.einsum("ij,ij->i", rays, rays)
        half_b = rays @ oc
        disc = half_b**2 - dd * (oc @ oc - r * r)
        ok = disc >= 0
        return np.where(ok, (-half_b - np.sqrt(np.where(ok, disc, 0.0))) / dd, np.inf)

    near = np.nonzero(np.isfinite(hits(d, middle, bound)))[0]
    sub, best = d[near], depth[near]
    for c, r in spheres:
        t = hits(sub, c, r)
        best = np.where((t > 0) & (t < best), t, best)
    depth = depth.copy()
    depth[near] = best
    return depth


def _flying_pixels(depth: np.ndarray, errors: DepthErrors, rng) -> np.ndarray:
    """Depth-edge pixels (their 3 x 3 neighbourhood spanning more than edge_jump_m) replaced, at
    the rate `flying_pixels`, by a depth between the nearest and farthest surface around them."""
    padded = np.pad(depth, 1, mode="edge")
    stack = np.stack([padded[i:i + HEIGHT, j:j + WIDTH] for i in range(3) for j in range(3)])
    near, far = stack.min(axis=0), stack.max(axis=0)
    edge = np.isfinite(far) & (far - near > errors.edge_jump_m)
    fly = edge & (rng.random(depth.shape) < errors.flying_pixels)
    mix = rng.random(depth.shape)
    return np.where(fly, near + mix * (far - near), depth)


def _multipath(points: np.ndarray, room: Room, reach: float) -> np.ndarray:
    """0..1 per world point: 1 on the line where two room surfaces meet, 0 from `reach` away from
    the second-nearest surface of the room box (walls, floor, ceiling)."""
    lo, hi = room.bounds
    distances = np.sort(np.abs(np.concatenate([points - lo, hi - points], axis=1)), axis=1)
    return np.clip(1.0 - distances[:, 1] / reach, 0.0, 1.0) * (distances[:, 0] < 0.01)


def render_depth(room: Room, T_world_sensor, rng=None, noise: bool = True, depth_range=RANGE_M, person=None,
                 errors: DepthErrors | None = None) -> np.ndarray:
    """(HEIGHT, WIDTH) uint16 depth image in millimetres, 0 where nothing lies in `depth_range`
    (Kinect v2: 0.5-4.5 m specified; it reports up to 8 m). `person`: capsules (`person_capsules`)
    in the room; `errors`: the sensor's errors (default `KINECT_V2_DEPTH`); `noise=False`: the exact
    depth (no errors at all)."""
    errors = errors or KINECT_V2_DEPTH
    fx, fy, cx, cy = _core.intrinsics_from_fov(WIDTH, HEIGHT, *FOV_DEG)
    u, v = np.meshgrid(np.arange(WIDTH), np.arange(HEIGHT))
    # Unnormalised rays with z = 1: the ray parameter is the depth itself.
    d_cam = np.stack([-(u - cx) / fx, -(v - cy) / fy, np.ones_like(u, dtype=float)], axis=-1).reshape(-1, 3)
    R, o = T_world_sensor.rotation, T_world_sensor.translation
    d = d_cam @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        lo, hi = room.bounds
        t1, t2 = (lo - o) * inv, (hi - o) * inv
        depth = np.min(np.maximum(t1, t2), axis=1)  # leaving the room (the camera is inside)
        for box in room.furniture:
            b1, b2 = (np.asarray(box.lo) - o) * inv, (np.asarray(box.hi) - o) * inv
            near = np.max(np.minimum(b1, b2), axis=1)
            far = np.min(np.maximum(b1, b2), axis=1)
            hit = (near <= far) & (near > 0)
            depth = np.where(hit & (near < depth), near, depth)
        room_hit = depth.copy()
        if person:
            depth = _ray_capsules(o, d, person, depth)
    if noise:
        rng = rng if rng is not None else np.random.default_rng()
        if errors.multipath_m > 0:
            on_room = depth == room_hit
            points = o + d * depth[:, None]
            depth = depth + errors.multipath_m * _multipath(points, room, errors.multipath_reach_m) * on_room
        depth = depth * (1.0 + errors.bias_per_m)
        if errors.flying_pixels > 0:
            depth = _flying_pixels(depth.reshape(HEIGHT, WIDTH), errors, rng).ravel()
        if errors.noise:
            depth = depth + rng.normal(size=depth.shape) * (0.0010 + 0.0004 * depth**2)
    depth = np.where((depth >= depth_range[0]) & (depth <= depth_range[1]), depth, 0.0)
    return np.round(depth * 1000.0).astype(np.uint16).reshape(HEIGHT, WIDTH)


def view_points(room: Room, T_world_sensor, rng=None, noise: bool = True, depth_range=RANGE_M, person=None,
                errors: DepthErrors | None = None) -> np.ndarray:
    """The view as an (P, 3) cloud in the sensor's camera space (what the sensor would report)."""
    intrinsics = _core.intrinsics_from_fov(WIDTH, HEIGHT, *FOV_DEG)
    depth = render_depth(room, T_world_sensor, rng, noise, depth_range, person, errors)
    return _core.depth_to_points(depth, intrinsics, *depth_range)
