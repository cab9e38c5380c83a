"""Calibration from skeleton files: the files grouped into takes, every sensor of them fitted into
the first file's sensor's frame (`mvmocap.calibration.skeleton_rig`), sensors of other models
mapped into its model first. What `mvmocap calibrate --skeletons` runs."""

from __future__ import annotations

from pathlib import Path

from ..calibration.skeleton_rig import RigCalibration, fit_skeleton_rig
from ..io.ntu import parse_name
from ..io.tracks import in_model, model_of_joints
from ..net.replay import load_tracks

__all__ = ["takes_of_files", "calibrate_skeleton_rig"]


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
    result = fit_skeleton_rig(takes, reference=first, model=model, inlier_threshold=inlier_threshold)
    if len({m.name for m in models.values()}) > 1:
        result.models = {s: m.name for s, m in sorted(models.items())}
    return result


