"""Editing a rig file: sensors' poses added or replaced, the world optionally moved onto the floor,
each sensor's calibration record kept beside its pose. Written once, atomically, at the end: a
failed calibration never touches the file."""

from __future__ import annotations

from pathlib import Path

from .. import _core

__all__ = ["update_rig", "update_rig_poses"]


def update_rig(path, reference: int, sensor: int, t_ref_sensor, floor_world=None, models=None,
               calibration: dict | None = None) -> "_core.Rig":
    """Adds (or replaces) `sensor` in the rig at `path` (created if missing) with the reference's
    frame as world, or the floor-aligned world when `floor_world` (T_world_reference) is given;
    `models` ({sensor id: model name}) sets those sensors' models, `calibration` how it was calibrated."""
    return update_rig_poses(path, reference, {sensor: t_ref_sensor}, floor_world, models,
                            {sensor: calibration} if calibration else None)


def update_rig_poses(path, reference: int, poses_ref: dict, floor_world=None, models=None,
                     calibrations: dict | None = None) -> "_core.Rig":
    """Adds (or replaces) every sensor of `poses_ref` ({sensor id: T_reference_sensor}) in the rig
    at `path` (created if missing), as `update_rig` does for one; `calibrations` ({sensor id: dict})
    records how each was calibrated (a replaced sensor's old record goes). The file is written once."""
    path = Path(path)
    poses, world, sources, known, records = {}, "reference", {}, {}, {}
    if path.is_file():
        old = _core.Rig.load(str(path))
        if old.reference not in (-1, reference):
            raise ValueError(f"{path}: its reference sensor is {old.reference}, not {reference}")
        poses, world, sources, known = dict(old.poses), old.world, dict(old.sources), dict(old.models)
        records = dict(old.calibrations)
    t_world_ref = poses.get(reference, _core.Transform())
    if floor_world is not None:
        # A new floor-aligned world: every pose already in the rig moves with it.
        change = floor_world @ t_world_ref.inverse()
        poses = {k: change @ v for k, v in poses.items()}
        t_world_ref, world = floor_world, "floor"
    poses[reference] = t_world_ref
    for sensor, t in poses_ref.items():
        poses[sensor] = t_world_ref @ t
        records.pop(sensor, None)
    known.update({s: m for s, m in (models or {}).items() if s in poses})
    records.update({s: c for s, c in (calibrations or {}).items() if s in poses and c})
    rig = _core.Rig(poses, world=world, reference=reference, sources=sources, models=known, calibrations=records)
    rig.save(str(path))
    return rig
