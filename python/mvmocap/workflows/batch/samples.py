"""The samples of a data set, and reading one: each sensor's frames on one clock.

Layouts:

- ``ntu``: a folder (searched recursively) of NTU RGB+D ``S###C###P###R###A###.skeleton`` files.
  A sample is the files that differ only in the camera; its setup, the files' ``S###``.
- ``recordings``: a folder tree of our ``.rec`` server recordings. A sample is a recording; its
  setup, the folder it is in. Its rig is the one beside it (``<name>.rig.json`` or ``rig.json``);
  without one, the setup is calibrated from its recordings (`setups`): from their skeletons and,
  where the folder holds the sensors' depth clouds (``cloud-<sensor id>.pcd`` or ``.ply``,
  `CLOUD_NAME`), from skeletons and clouds. Optionally a profile beside it (``<name>.profile.json``
  or ``profile.json``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import _core
from ..._core import FUSED_SENSOR_ID
from ...io.ntu import parse_name, read_ntu_skeleton
from ...io.recording import read_recording
from ...io.tracks import SkeletonTrack, model_of_joints

__all__ = ["LAYOUTS", "CLOUD_NAME", "Sample", "rig_beside", "clouds_beside", "find_samples", "read_tracks"]

LAYOUTS = ("ntu", "recordings")
#: A sensor's depth cloud in a recordings folder: ``cloud-<sensor id>.pcd`` (or ``.ply``), the id
#: the recordings give that sensor; its Kinect camera space (or, for Azure Kinect and Femto, the
#: depth camera's axes, as ``mvmocap-sensor --capture-cloud`` writes it), metres.
CLOUD_NAME = re.compile(r"cloud-(\d+)\.(pcd|ply)", re.IGNORECASE)


@dataclass
class Sample:
    """One unit of work: the files of one performance."""

    name: str
    setup: str
    files: dict = field(default_factory=dict)  # sensor id -> path (ntu: camera number; recordings: {0: .rec})
    performer: int | None = None
    replication: int | None = None
    action: int | None = None
    rig: str | None = None       # recordings: the rig beside it (None: the setup's, calibrated)
    clouds: dict = field(default_factory=dict)  # recordings: sensor id -> its depth cloud in the folder
    profile: str | None = None   # recordings: the profile beside it, if any
    problem: str | None = None   # why it cannot be fused, found while listing

    @property
    def is_recording(self) -> bool:
        return Path(self.files.get(0, "")).suffix == ".rec"

    def output(self, out) -> Path:
        """Its outputs without the suffix: ``out/samples/<setup>/<name>``."""
        return Path(out) / "samples" / self.setup / self.name


def rig_beside(recording) -> Path | None:
    """A recording's rig: ``<name>.rig.json`` or ``rig.json`` beside it, or None."""
    path = Path(recording)
    return next((p for p in (path.with_suffix(".rig.json"), path.parent / "rig.json") if p.is_file()), None)


def clouds_beside(folder) -> tuple[dict, str | None]:
    """The sensors' depth clouds in a recordings folder, named as `CLOUD_NAME`: ({sensor id: path},
    None), or ({}, why) when one sensor has two."""
    clouds: dict = {}
    for path in sorted(Path(folder).iterdir()):
        m = CLOUD_NAME.fullmatch(path.name)
        if m is None or not path.is_file():
            continue
        sensor = int(m.group(1))
        if sensor in clouds:
            return {}, f"sensor {sensor} has two clouds: {clouds[sensor]} and {path}"
        clouds[sensor] = str(path)
    return clouds, None


def find_samples(input, layout: str = "ntu") -> list[Sample]:
    """The samples under `input`, sorted by setup and name. A file that belongs to no sample
    (an NTU file whose name is not S###C###P###R###A###) is a sample with a `problem`."""
    root = Path(input)
    if layout not in LAYOUTS:
        raise ValueError(f"layout: one of {', '.join(LAYOUTS)}, not {layout!r}")
    if not root.is_dir():
        raise ValueError(f"input: not a folder: {root}")
    samples = _ntu_samples(root) if layout == "ntu" else _recording_samples(root)
    return sorted(samples.values(), key=lambda s: (s.setup, s.name))


def _ntu_samples(root: Path) -> dict[str, Sample]:
    samples: dict[str, Sample] = {}
    for path in sorted(root.rglob("*.skeleton")):
        n = parse_name(path)
        if n is None:
            samples[path.stem] = Sample(path.stem, "unknown", {0: str(path)},
                                        problem=f"{path.name}: not an NTU name (S###C###P###R###A###.skeleton)")
            continue
        s = samples.setdefault(n.sample, Sample(n.sample, f"S{n.setup:03d}", {}, n.performer, n.replication,
                                                n.action))
        if n.camera in s.files:
            s.problem = f"camera C{n.camera:03d} twice: {s.files[n.camera]} and {path}"
        s.files[n.camera] = str(path)
    return samples


def _recording_samples(root: Path) -> dict[str, Sample]:
    samples: dict[str, Sample] = {}
    clouds: dict[Path, tuple[dict, str | None]] = {}
    for path in sorted(root.rglob("*.rec")):
        folder = path.parent.relative_to(root).as_posix()
        setup = root.name if folder == "." else folder.replace("/", "-")
        name = path.relative_to(root).with_suffix("").as_posix().replace("/", "-")
        rig = rig_beside(path)
        profile = next((p for p in (path.with_suffix(".profile.json"), path.parent / "profile.json")
                        if p.is_file()), None)
        if path.parent not in clouds:
            clouds[path.parent] = clouds_beside(path.parent)
        found, problem = clouds[path.parent]
        samples[name] = Sample(name, setup, {0: str(path)}, rig=str(rig) if rig else None,
                               clouds={} if rig else found, profile=str(profile) if profile else None,
                               problem=None if rig else problem)
    return samples


def read_tracks(sample: Sample) -> tuple[dict[int, SkeletonTrack], "_core.SkeletonModel"]:
    """The sample's sensors' tracks in their camera spaces, timestamps on one clock, and their
    skeleton model."""
    if sample.problem:
        raise ValueError(sample.problem)
    if not sample.is_recording:
        return {c: read_ntu_skeleton(p, sensor_id=c) for c, p in sorted(sample.files.items())}, _core.kinect_v2()
    rec = read_recording(sample.files[0])
    tracks = {}
    for sensor in sorted(set(rec.sensor_ids.tolist()) - {FUSED_SENSOR_ID}):
        times, ids, pos, st = rec.stack(sensor)
        own = rec.sensor_ids == sensor
        # The sensor's clock onto the server's, as the server estimates the offset (its minimum delay).
        offset = int(np.min(rec.received_us[own] - times))
        tracks[sensor] = SkeletonTrack(times + offset, ids, pos, st, sensor)
    if not tracks:
        raise ValueError(f"{sample.files[0]}: no sensor frames in the recording")
    return tracks, model_of_joints(next(iter(tracks.values())).positions.shape[2], str(sample.files[0]))
