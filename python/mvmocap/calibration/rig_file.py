"""Editing a rig file: one sensor's pose added or replaced, the world optionally moved onto the floor."""

from __future__ import annotations

from pathlib import Path

from .. import _core

__all__ = ["update_rig"]


def update_rig(path, reference: int, sensor: int, t_ref_sensor, floor_world=None, models=None) -> "_core.Rig":
    """Adds (or replaces) `sensor` in the rig at `path` (created if missing) with the reference's
    frame as world, or the floor-aligned world when `floor_world` (T_world_reference) is given;
    `models` ({sensor id: model name}) sets those sensors' models."""
    path = Path(path)
    poses, world, sources, known = {}, "reference", {}, {}
    if path.is_file():
        old = _core.Rig.load(str(path))
        if old.reference not in (-1, reference):
            raise ValueError(f"{path}: its reference sensor is {old.reference}, not {reference}")
        poses, world, sources, known = dict(old.poses), old.world, dict(old.sources), dict(old.models)
    t_world_ref = poses.get(reference, _core.Transform())
    if floor_world is not None:
        # A new floor-aligned world: every pose already in the rig moves with it.
        change = floor_world @ t_world_ref.inverse()
        poses = {k: change @ v for k, v in poses.items()}
        t_world_ref, world = floor_world, "floor"
    poses[reference] = t_world_ref
    poses[sensor] = t_world_ref @ t_ref_sensor
    known.update({s: m for s, m in (models or {}).items() if s in poses})
    rig = _core.Rig(poses, world=world, reference=reference, sources=sources, models=known)
    rig.save(str(path))
    return rig


