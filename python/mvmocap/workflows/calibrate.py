"""Calibration from skeleton files: the files grouped into takes, every sensor of them fitted into
the first file's sensor's frame (`mvmocap.calibration.skeleton_rig`), sensors of other models
mapped into its model first; then, with the sensors' depth clouds, the whole rig refined by ICP and
a pose graph (`mvmocap.calibration.rig_clouds`). What `mvmocap calibrate --skeletons [--clouds]` runs."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _core
from ..calibration.rig_clouds import CloudRefinement, refine_rig_with_clouds
from ..calibration.rig_file import update_rig_poses
from ..calibration.skeleton_rig import RigCalibration, fit_skeleton_rig
from ..io.ntu import parse_name
from ..io.tracks import in_model, model_of_joints
from ..net.replay import load_tracks

__all__ = ["takes_of_files", "calibrate_skeleton_rig", "skeleton_rig_of_takes", "calibrate_rig", "RigResult",
           "parse_cloud_arguments"]

#: A sensor whose skeletons agree with the reference's on fewer joints than FOREIGN_AGREEING, a
#: median FOREIGN_MEDIAN_M or more away, saw another scene: its file is from another rig or take.
#: (A real sensor seeing the person from the side, mirrored half the time, reaches 40 %, 16 cm.)
FOREIGN_AGREEING = 0.25
FOREIGN_MEDIAN_M = 0.3


def takes_of_files(paths) -> list[dict]:
    """Skeleton files as takes ({sensor id: SkeletonTrack}), each sensor's id from its file as
    `mvmocap replay` numbers them. NTU files are grouped by their sample name (the files that differ
    only in the camera); other files (.rec, .csv, Azure Kinect .json, unnamed .skeleton) join one
    take in the order given until a file brings a sensor the take already has, which starts the
    next take."""
    ntu: dict[str, list] = {}
    takes: list[dict] = []
    current: dict = {}
    for index, path in enumerate(map(Path, paths)):
        n = parse_name(path) if path.suffix.lower() == ".skeleton" else None
        if n is not None:
            ntu.setdefault(n.sample, []).append(path)
            continue
        tracks = load_tracks([path])
        if path.suffix.lower() in (".skeleton", ".json"):  # no id in the file: its place in the list
            tracks[0].sensor_id = index
        if current and set(current) & {t.sensor_id for t in tracks}:
            takes.append(current)
            current = {}
        current.update({t.sensor_id: t for t in tracks})
    if current:
        takes.append(current)
    return [{t.sensor_id: t for t in load_tracks(files)} for files in ntu.values()] + takes


def _check_one_setup(paths) -> None:
    """NTU files of different set-ups (Sxxx) are different rigs: ValueError naming the odd one."""
    named = [(Path(p), parse_name(p)) for p in paths if Path(p).suffix.lower() == ".skeleton"]
    setups = [(p, n.setup) for p, n in named if n is not None]
    if setups and any(s != setups[0][1] for _, s in setups):
        odd = next(p for p, s in setups if s != setups[0][1])
        raise ValueError(f"--skeletons: {odd} is from set-up S{parse_name(odd).setup:03d}, {setups[0][0].name} from "
                         f"S{setups[0][1]:03d}: another rig (the sensors were moved between set-ups); calibrate each "
                         "set-up on its own")


def _files_of_sensors(takes_paths) -> dict:
    """{sensor id: its files}, as takes_of_files numbers them."""
    out: dict = {}
    for index, path in enumerate(map(Path, takes_paths)):
        n = parse_name(path) if path.suffix.lower() == ".skeleton" else None
        if n is not None:
            out.setdefault(n.camera, []).append(path.name)
        elif path.suffix.lower() in (".skeleton", ".json"):
            out.setdefault(index, []).append(path.name)
        else:
            for t in load_tracks([path]):
                out.setdefault(t.sensor_id, []).append(path.name)
    return out


def calibrate_skeleton_rig(paths, inlier_threshold: float | None = None, model=None) -> RigCalibration:
    """Every sensor of skeleton recordings (.rec, .skeleton, .csv, Azure Kinect .json; one take or
    several of one rig) put into the first file's sensor's frame (`fit_skeleton_rig`). Each sensor's
    id comes from its file, as `mvmocap replay` numbers them (an NTU camera number, a recording's
    sensor ids, a CSV's sensor_id column; else the file's place in the list). Sensors of different
    models (Kinect v2 and Azure Kinect) are fitted on the joints both have (`mm.joint_mapping`), in
    the first sensor's model; the result's `models` then names each sensor's."""
    takes = takes_of_files(paths)
    sensors = {s for t in takes for s in t}
    if len(sensors) < 2:
        raise ValueError("--skeletons: the recordings hold one sensor; a rig needs two or more")
    models = {}
    for take in takes:
        for sensor, track in take.items():
            own = model_of_joints(track.positions.shape[2], f"--skeletons: sensor {sensor}")
            if models.setdefault(sensor, own).name != own.name:
                raise ValueError(f"--skeletons: sensor {sensor} is {models[sensor].name} in one take and {own.name} "
                                 "in another")
    first = next(iter(takes[0]))
    if model is None:
        model = models[first]
    takes = [{s: t if models[s].name == model.name else in_model(t, models[s], model) for s, t in take.items()}
             for take in takes]
    _check_one_setup(paths)
    files = _files_of_sensors(paths)
    try:
        result = skeleton_rig_of_takes(takes, first, model, models, inlier_threshold=inlier_threshold)
    except ValueError as exc:
        raise ValueError(f"--skeletons: {exc}") from None
    for sensor, row in result.report["sensors"].items():
        if "used" in row and row["used"] < FOREIGN_AGREEING * row["correspondences"] and \
                row["median_distance_m"] > FOREIGN_MEDIAN_M:
            raise ValueError(f"--skeletons: {', '.join(files.get(int(sensor), [sensor]))} (sensor {sensor}): its "
                             f"skeletons lie a median {row['median_distance_m']:.2f} m from the reference's, only "
                             f"{row['used']} of {row['correspondences']} joints agreeing: a file of another rig or "
                             "another take?")
    result.report["files"] = {str(s): f for s, f in sorted(files.items())}
    return result


def skeleton_rig_of_takes(takes, reference: int, model, models: dict | None = None, skip_failed: bool = False,
                          inlier_threshold: float | None = None) -> RigCalibration:
    """The skeleton fit of takes ({sensor id: SkeletonTrack}, timestamps on one clock, every track in
    `model`) into `reference`'s frame (`fit_skeleton_rig`), with what the clouds' checks need: each
    sensor's feet and axis convention (`models`: {sensor id: its own model}, default `model` for
    all). `calibrate_rig` takes it in place of the files' paths."""
    models = models or {s: model for t in takes for s in t}
    result = fit_skeleton_rig(takes, reference=reference, model=model, inlier_threshold=inlier_threshold,
                              skip_failed=skip_failed)
    result.feet = _feet(takes, model)
    # Azure Kinect (and Femto) skeletons come in the depth camera's axes, y down, as their clouds do.
    result.conventions = {s: "optical" if m.name == "azure_kinect" else "kinect" for s, m in models.items()}
    if len({m.name for m in models.values()}) > 1:
        result.models = {s: m.name for s, m in sorted(models.items())}
    return result


def _feet(takes, model) -> dict:
    """{sensor id: (M, 3) its Tracked foot joints}, for checking a cloud's floor; {} for models
    without Kinect v2's foot names."""
    try:
        feet = [model.index("FootLeft"), model.index("FootRight")]
    except (ValueError, IndexError, KeyError, RuntimeError):
        return {}
    out: dict = {}
    for take in takes:
        for sensor, track in take.items():
            p, st = track.positions[:, :, feet], track.states[:, :, feet]
            out.setdefault(sensor, []).append(p[st == 2])
    return {s: np.concatenate(v) for s, v in out.items()}


def parse_cloud_arguments(items) -> dict:
    """``["1=s1.pcd", "2=s2.pcd"]`` -> {1: Path("s1.pcd"), ...}; ValueError naming a bad item."""
    out: dict = {}
    for item in items or []:
        sensor, sep, path = str(item).partition("=")
        if not sep or not sensor.strip().isdigit() or not path:
            raise ValueError(f"--clouds: {item!r}: give SENSOR_ID=FILE (e.g. 1=s1.pcd)")
        if int(sensor) in out:
            raise ValueError(f"--clouds: sensor {int(sensor)} is given twice")
        out[int(sensor)] = Path(path)
    return out


def _read_cloud(sensor: int, path: Path) -> np.ndarray:
    if not Path(path).is_file():
        raise ValueError(f"--clouds: {path} (sensor {sensor}'s cloud): no such file")
    try:
        return _core.read_point_cloud(str(path))
    except OSError as exc:
        raise ValueError(f"--clouds: {path} (sensor {sensor}'s cloud): {exc}") from None


@dataclass
class RigResult:
    """A whole rig's calibration: the skeleton fit, the ICP refinement (None without clouds), the
    rig (T_world_sensor, each sensor's calibration record), the report and warnings."""

    skeletons: RigCalibration
    refinement: CloudRefinement | None
    rig: "_core.Rig"
    report: dict
    warnings: list = field(default_factory=list)


def calibrate_rig(skeletons, clouds=None, out=None, floor: bool = False, inlier_threshold: float | None = None,
                  icp_options=None, min_overlap: float | None = None) -> RigResult:
    """The whole rig from skeleton recordings and, for any of its sensors, depth clouds: the
    skeleton fit (`calibrate_skeleton_rig`) is the initial guess, then ICP between every
    overlapping pair of clouds and one pose graph (`refine_rig_with_clouds`). Without clouds, the
    skeleton rig with each sensor's expected error.

    skeletons : the recordings' paths (.rec, .skeleton, .csv, Azure Kinect .json), the reference's first;
        or a skeleton fit already made (`skeleton_rig_of_takes`, from tracks already on one clock).
    clouds : {sensor id: path of its .pcd/.ply cloud, Kinect camera space, metres}, or points (P, 3).
    out : the rig file to write (or update: its other sensors and their sources stay); written once,
        atomically, only when everything succeeded. None: not written.
    floor : a floor-aligned world (Y up, origin on the floor under the reference; needs its cloud).
    icp_options : mvmocap.IcpOptions for every pair.

    Raises ValueError naming the file and what is wrong (a missing, empty or all-NaN cloud, a cloud
    in the optical convention or of another sensor, a skeleton file of another rig)."""
    guess = skeletons if isinstance(skeletons, RigCalibration) else \
        calibrate_skeleton_rig(skeletons, inlier_threshold=inlier_threshold)
    warnings = list(guess.warnings)
    refinement, floor_world = None, None
    poses = {s: t for s, t in guess.poses.items() if s != guess.reference}
    records = {s: {"method": "skeletons", **_skeleton_record(guess, s)} for s in poses}
    if clouds:
        points, paths = {}, {}
        for sensor, c in clouds.items():
            if isinstance(c, (str, Path)):
                points[sensor], paths[sensor] = _read_cloud(sensor, Path(c)), str(c)
            else:
                points[sensor], paths[sensor] = np.asarray(c, dtype=float), f"sensor {sensor}'s cloud"
        kwargs = {} if min_overlap is None else {"min_overlap": min_overlap}
        refinement = refine_rig_with_clouds(guess, points, paths, guess.feet, icp_options,
                                            conventions=guess.conventions, **kwargs)
        warnings = refinement.warnings
        poses = {s: t for s, t in refinement.poses.items() if s != guess.reference}
        for s in poses:
            record = refinement.methods.get(s, {})
            records[s] = {**record, **({"expected_error_m": records[s].get("expected_error_m")}
                                       if record.get("method") == "skeletons" else {}),
                          **({"cloud": Path(paths[s]).name} if s in paths and isinstance(clouds[s], (str, Path)) else {})}
        if floor:
            n, d = refinement.floors[guess.reference]
            floor_world = _core.floor_aligned_world(n, d)
    elif floor:
        raise ValueError("--floor: needs the reference sensor's cloud (--clouds ID=FILE)")
    records[guess.reference] = {"method": "reference"}
    report = {"reference": guess.reference, "skeletons": guess.report,
              **({"clouds": refinement.report} if refinement else {}), "calibrations": {str(s): r for s, r in records.items()}}
    if out is not None:
        rig = update_rig_poses(out, guess.reference, poses, floor_world, guess.models or None,
                               {s: _json_safe(r) for s, r in records.items()})
    else:
        t_world_ref = floor_world or _core.Transform()
        rig = _core.Rig({guess.reference: t_world_ref, **{s: t_world_ref @ t for s, t in poses.items()}},
                        world="floor" if floor_world is not None else "reference", reference=guess.reference,
                        models=guess.models or {}, calibrations={s: _json_safe(r) for s, r in records.items()})
    return RigResult(guess, refinement, rig, report, warnings)


def _skeleton_record(guess: RigCalibration, sensor: int) -> dict:
    row = guess.report["sensors"].get(str(sensor), {})
    return {k: round(row[k], 4) for k in ("rms_m", "expected_error_m", "expected_error_deg") if k in row}


def _json_safe(record: dict) -> dict:
    """The record without NaN or None values (the rig file is strict JSON)."""
    out = {}
    for k, v in record.items():
        if v is None or (isinstance(v, float) and not np.isfinite(v)):
            continue
        out[k] = _json_safe(v) if isinstance(v, dict) else (float(v) if isinstance(v, np.floating) else v)
    return out


