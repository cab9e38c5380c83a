"""A sensor's pose from depth clouds: ICP from the picked point pairs' fit, and the floor; the
clouds captured from an OpenNI2 device."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ..io.point_pairs import read_pairs

__all__ = ["Calibration", "capture_cloud", "calibrate_clouds", "MIN_CLOUD_FITNESS", "MAX_ICP_MOVE_FROM_PAIRS_M"]

# When a calibration is written but looks wrong (warnings; the C++ core refuses outright what it
# cannot trust): little overlap, or an ICP that wandered far from the picked pairs' fit.
MIN_CLOUD_FITNESS = 0.5
MAX_ICP_MOVE_FROM_PAIRS_M = 0.2


@dataclass
class Calibration:
    """One sensor's pose against the reference sensor, with how it was found and how good it looks."""

    T_reference_sensor: "_core.Transform"
    report: dict
    warnings: list = field(default_factory=list)
    floor_world: "_core.Transform | None" = None  # T_world_reference of a floor-aligned world


def capture_cloud(device: str, frames: int, intrinsics=None, median: bool = True, record: str | None = None,
                  min_depth: float = _core.DEPTH_RANGE_M[0], max_depth: float = _core.DEPTH_RANGE_M[1], convention: str = "kinect",
                  progress=None) -> tuple[np.ndarray, dict]:
    """Reads `frames` depth frames from an OpenNI2 device (URI, .oni path or "Dummy"), combines
    them (per-pixel median) and converts them to a cloud. Returns (points, info)."""
    if frames < 1:
        raise ValueError("--frames: must be >= 1")
    camera = _core.DepthCamera(device)
    k = intrinsics or camera.intrinsics
    if k is None:
        raise ValueError(f"device {device!r} reports no field of view: give --intrinsics fx,fy,cx,cy")
    if record:
        camera.start_recording(record)
    images = []
    for i in range(frames):
        images.append(camera.read()[0])
        if progress:
            progress(i + 1, frames)
    if record:
        camera.stop_recording()
    stack = np.stack(images)
    depth = _core.median_depth(stack) if median and frames > 1 else stack[-1]
    points = _core.depth_to_points(depth, k, min_depth, max_depth, convention)
    return points, {"device": device, "frames": frames, "size": [camera.width, camera.height],
                    "intrinsics": list(k), "points": int(len(points))}


def calibrate_clouds(reference_cloud, sensor_cloud, pairs=None, floor: bool = False, **icp_options) -> Calibration:
    """The sensor's pose from its depth cloud and the reference sensor's (files), refined by ICP from
    the picked point pairs' fit (a file) when given; with `floor`, also a floor-aligned world.
    `icp_options`: any field of `mvmocap.IcpOptions` by name (method, voxel_size, ...)."""
    ref, sen = _core.read_point_cloud(reference_cloud), _core.read_point_cloud(sensor_cloud)
    report, init = {}, None
    if pairs:
        ref_points, sen_points = read_pairs(pairs)
        init = _core.rigid_transform(sen_points, ref_points)
        report["pairs"] = {"count": int(len(ref_points)), "rms_m": float(init.rms)}
    options = _core.IcpOptions(**icp_options)
    result = _core.icp(sen, ref, init=init, options=options)
    t = result.T_target_source
    report.update(method=f"icp {options.method}", fitness=result.fitness,
                  rmse_m=result.rmse, iterations=result.iterations)
    warnings = []
    if result.fitness < MIN_CLOUD_FITNESS:
        warnings.append(f"only {result.fitness:.0%} of the sensor's points found a match: check the overlap")
    if init is not None:
        moved = np.linalg.norm((init.inverse() @ t).translation)
        if moved > MAX_ICP_MOVE_FROM_PAIRS_M:
            warnings.append(f"ICP moved {moved:.2f} m away from the picked pairs' fit: check the pairs")
    floor_world = None
    if floor:
        normal, offset, inliers = _core.find_floor(ref)
        floor_world = _core.floor_aligned_world(normal, offset)
        report["floor"] = {"sensor_height_m": float(offset), "inliers": int(inliers)}
    return Calibration(t, report, warnings, floor_world)
