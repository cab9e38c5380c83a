"""Calibration workflows behind `mvmocap capture` and `mvmocap calibrate`: clouds from devices or
depth images, picked point pairs, skeleton recordings, and rig files."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core

__all__ = ["Calibration", "RigCalibration", "calibrate_clouds", "calibrate_skeleton_rig",
           "capture_cloud", "read_depth_image", "read_pairs", "pair_frames", "update_rig"]


def parse_intrinsics(text: str | None):
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or values[0] <= 0 or values[1] <= 0:
        raise ValueError(f"--intrinsics: expected fx,fy,cx,cy in pixels (fx, fy > 0), got {text!r}")
    return tuple(values)


def read_depth_image(path) -> np.ndarray:
    """A 16-bit depth image (PNG or TIFF, millimetres) as (H, W) uint16."""
    from PIL import Image

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"depth image not found: {path}")
    try:
        with Image.open(path) as im:
            depth = np.array(im)
    except OSError as exc:
        raise ValueError(f"{path}: not a readable image ({exc})") from exc
    if depth.ndim != 2 or depth.dtype not in (np.uint16, np.int32, np.uint32, np.int16):
        raise ValueError(f"{path}: expected a single-channel 16-bit depth image in millimetres, got "
                         f"{depth.dtype} {depth.shape}")
    if depth.min() < 0 or depth.max() > 65535:
        raise ValueError(f"{path}: depth values outside 0..65535 mm")
    return depth.astype(np.uint16)


def capture_cloud(device: str, frames: int, intrinsics=None, median: bool = True, record: str | None = None,
                  min_depth: float = 0.5, max_depth: float = 4.5, convention: str = "kinect",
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


def read_pairs(path) -> tuple[np.ndarray, np.ndarray]:
    """Hand-picked corresponding points: JSON {"pairs": [{"reference": [x,y,z], "sensor": [x,y,z]}, ...]}
    or CSV with columns ref_x,ref_y,ref_z,sensor_x,sensor_y,sensor_z. Returns (reference, sensor)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"pairs file not found: {path}")
    rows = []
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(path.read_text())
            rows = [list(p["reference"]) + list(p["sensor"]) for p in doc["pairs"]]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: expected {{\"pairs\": [{{\"reference\": [x,y,z], \"sensor\": [x,y,z]}}, ...]}}"
                             f" ({exc})") from exc
    else:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            want = ["ref_x", "ref_y", "ref_z", "sensor_x", "sensor_y", "sensor_z"]
            if reader.fieldnames is None or any(c not in reader.fieldnames for c in want):
                raise ValueError(f"{path}: the CSV needs the columns {','.join(want)}")
            try:
                rows = [[float(r[c]) for c in want] for r in reader]
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from exc
    a = np.array(rows, dtype=float).reshape(-1, 6)
    if len(a) < 3:
        raise ValueError(f"{path}: {len(a)} pairs; a rigid fit needs at least 3")
    return a[:, :3], a[:, 3:]


def _frame_pairs(a, b, tolerance_us: int = 16_000):
    """Indices (ia, ib) of the frames of tracks a and b captured together (timestamps from each
    track's first, nearest within `tolerance_us`) in which both have a first body."""
    from .formats import nearest_frames

    nearest = nearest_frames(b.times_us - b.times_us[0], a.times_us - a.times_us[0], tolerance_us)
    keep = (nearest >= 0) & (a.body_ids[:, 0] >= 0)
    keep[keep] &= b.body_ids[nearest[keep], 0] >= 0
    return np.nonzero(keep)[0], nearest[keep]


def pair_frames(a, b, tolerance_us: int = 16_000):
    """Frames of two skeleton tracks captured together (nearest timestamps within `tolerance_us`),
    first body of each: (pos_a, states_a, pos_b, states_b)."""
    ia, ib = _frame_pairs(a, b, tolerance_us)
    return a.positions[ia, 0], a.states[ia, 0], b.positions[ib, 0], b.states[ib, 0]


def update_rig(path, reference: int, sensor: int, t_ref_sensor, floor_world=None) -> "_core.Rig":
    """Adds (or replaces) `sensor` in the rig at `path` (created if missing) with the reference's
    frame as world, or the floor-aligned world when `floor_world` (T_world_reference) is given."""
    path = Path(path)
    poses, world, sources = {}, "reference", {}
    if path.is_file():
        old = _core.Rig.load(str(path))
        if old.reference not in (-1, reference):
            raise ValueError(f"{path}: its reference sensor is {old.reference}, not {reference}")
        poses, world, sources = dict(old.poses), old.world, dict(old.sources)
    t_world_ref = poses.get(reference, _core.Transform())
    if floor_world is not None:
        # A new floor-aligned world: every pose already in the rig moves with it.
        change = floor_world @ t_world_ref.inverse()
        poses = {k: change @ v for k, v in poses.items()}
        t_world_ref, world = floor_world, "floor"
    poses[reference] = t_world_ref
    poses[sensor] = t_world_ref @ t_ref_sensor
    rig = _core.Rig(poses, world=world, reference=reference, sources=sources)
    rig.save(str(path))
    return rig


# When a calibration is written but looks wrong (warnings; the C++ core refuses outright what it
# cannot trust): beyond Kinect v2's joint noise, a minority of agreeing joints, little overlap,
# or an ICP that wandered far from the picked pairs' fit.
MAX_SKELETON_RMS_M = 0.06
MIN_SKELETON_INLIER_FRACTION = 0.5
MIN_CLOUD_FITNESS = 0.5
MAX_ICP_MOVE_FROM_PAIRS_M = 0.2


@dataclass
class Calibration:
    """One sensor's pose against the reference sensor, with how it was found and how good it looks."""

    T_reference_sensor: "_core.Transform"
    report: dict
    warnings: list = field(default_factory=list)
    floor_world: "_core.Transform | None" = None  # T_world_reference of a floor-aligned world


@dataclass
class RigCalibration:
    """Every sensor's pose in the first sensor's frame, from skeleton recordings."""

    reference: int
    poses: dict            # sensor id -> T_reference_sensor (.rms: its fit's)
    report: dict
    warnings: list = field(default_factory=list)


def calibrate_skeleton_rig(paths, inlier_threshold: float | None = None, model=None) -> RigCalibration:
    """Every sensor of skeleton recordings (.rec, .skeleton, .csv) put into the first one's frame.
    Each sensor's id comes from its file, as `mvmocap replay` numbers them (an NTU camera number,
    a recording's sensor ids, a CSV's sensor_id column; else the file's place in the list).

    Each sensor is fitted to the reference on their simultaneous frames (`calibrate_from_skeletons`:
    RANSAC on the joints both track, then least squares on the inliers). The report gives each
    sensor's fit (frames, correspondences, inliers, RMS) and, over the frames, how far its Tracked
    joints lie from the reference's: the median per sensor and, over the sensors, per joint."""
    from .replay import load_tracks

    tracks = load_tracks(list(paths))
    if len(tracks) < 2:
        raise ValueError("--skeletons: the recordings hold one sensor; a rig needs two or more")
    model = model or _core.kinect_v2()
    options = {} if inlier_threshold is None else {"inlier_threshold": inlier_threshold}
    ref = tracks[0]
    n = ref.positions.shape[2]
    names = model.joint_names if len(model.joint_names) == n else [str(j) for j in range(n)]
    poses = {ref.sensor_id: _core.Transform()}
    report: dict = {"method": "skeletons", "reference": ref.sensor_id, "sensors": {}}
    per_joint: list[list] = [[] for _ in range(n)]
    warnings = []
    for t in tracks[1:]:
        pos_a, st_a, pos_b, st_b = pair_frames(ref, t)
        if len(pos_a) == 0:
            raise ValueError(f"sensor {t.sensor_id} shares no simultaneous frames with a body with sensor {ref.sensor_id}")
        fit = _core.calibrate_from_skeletons(np.nan_to_num(pos_a), st_a, np.nan_to_num(pos_b), st_b, **options)
        poses[t.sensor_id] = fit
        both = (st_a == 2) & (st_b == 2)
        d = np.linalg.norm(fit.apply(np.nan_to_num(pos_b).reshape(-1, 3)).reshape(pos_b.shape) - np.nan_to_num(pos_a),
                           axis=-1)
        for j in range(n):
            per_joint[j] += d[both[:, j], j].tolist()
        report["sensors"][str(t.sensor_id)] = {
            "frames": int(len(pos_a)), "correspondences": int(len(fit.inliers)), "used": int(fit.num_inliers),
            "rms_m": float(fit.rms), "median_distance_m": float(np.median(d[both])) if both.any() else float("nan")}
        if fit.rms > MAX_SKELETON_RMS_M:
            warnings.append(f"sensor {t.sensor_id}: the residual ({fit.rms * 100:.1f} cm) is larger than Kinect noise "
                            "explains")
        if fit.num_inliers < MIN_SKELETON_INLIER_FRACTION * len(fit.inliers):
            warnings.append(f"sensor {t.sensor_id}: only {fit.num_inliers} of {len(fit.inliers)} correspondences agree")
    report["per_joint_median_mm"] = {names[j]: float(np.median(v) * 1000) for j, v in enumerate(per_joint) if v}
    return RigCalibration(ref.sensor_id, poses, report, warnings)


def calibrate_clouds(reference_cloud, sensor_cloud, pairs=None, floor: bool = False, **icp_options) -> Calibration:
    """The sensor's pose from its depth cloud and the reference sensor's (files), refined by ICP from
    the picked point pairs' fit (a file) when given; with `floor`, also a floor-aligned world.
    `icp_options`: mvmocap.icp's (method, voxel_size, max_correspondence_distance, min_fitness)."""
    ref, sen = _core.read_point_cloud(reference_cloud), _core.read_point_cloud(sensor_cloud)
    report, init = {}, None
    if pairs:
        ref_points, sen_points = read_pairs(pairs)
        init = _core.rigid_transform(sen_points, ref_points)
        report["pairs"] = {"count": int(len(ref_points)), "rms_m": float(init.rms)}
    result = _core.icp(sen, ref, init=init, **icp_options)
    t = result.T_target_source
    report.update(method=f"icp {icp_options.get('method', 'point_to_plane')}", fitness=result.fitness,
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
