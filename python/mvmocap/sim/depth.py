"""Synthetic depth views of a room, ray-cast like a Kinect v2: known ground truth for calibration.

A room is an axis-aligned box (floor at y = 0, Y up, metres) with furniture boxes in it. A view is
the depth image a sensor at ``T_world_sensor`` (Kinect camera space: x to the sensor's left, y up,
z out of the lens) would see: 512 x 424 pixels over 70.6 x 60 degrees, 0.5-4.5 m, with axial noise
growing with distance, sigma(z) = 1.0 mm + 0.4 mm/m^2 z^2 (an approximation of the Kinect v2
figures of Fankhauser et al., "Kinect v2 for mobile robot navigation: evaluation and modeling",
ICAR 2015: about 1-2 mm at 1 m, 4-5 mm at 3 m).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core

WIDTH, HEIGHT = 512, 424
FOV_DEG = (70.6, 60.0)
RANGE_M = _core.DEPTH_RANGE_M  # Kinect v2's specified range, metres

__all__ = ["Box", "Room", "default_room", "look_at", "render_depth", "view_points", "WIDTH", "HEIGHT", "FOV_DEG"]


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


def render_depth(room: Room, T_world_sensor, rng=None, noise: bool = True, depth_range=RANGE_M) -> np.ndarray:
    """(HEIGHT, WIDTH) uint16 depth image in millimetres, 0 where nothing lies in `depth_range`
    (Kinect v2: 0.5-4.5 m specified; it reports up to 8 m)."""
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
    if noise:
        rng = rng if rng is not None else np.random.default_rng()
        depth = depth + rng.normal(size=depth.shape) * (0.0010 + 0.0004 * depth**2)
    depth = np.where((depth >= depth_range[0]) & (depth <= depth_range[1]), depth, 0.0)
    return np.round(depth * 1000.0).astype(np.uint16).reshape(HEIGHT, WIDTH)


def view_points(room: Room, T_world_sensor, rng=None, noise: bool = True, depth_range=RANGE_M) -> np.ndarray:
    """The view as an (P, 3) cloud in the sensor's camera space (what the sensor would report)."""
    intrinsics = _core.intrinsics_from_fov(WIDTH, HEIGHT, *FOV_DEG)
    return _core.depth_to_points(render_depth(room, T_world_sensor, rng, noise, depth_range), intrinsics, *depth_range)
