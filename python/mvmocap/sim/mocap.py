"""Optical motion capture as ground truth: BVH files, forward kinematics and the mapping of the CMU
skeleton onto the Kinect v2 joint set; C3D marker files (Vicon, Qualisys) and joints from markers.

The bundled clips (``data/mocap/``) are from the CMU Graphics Lab Motion Capture Database
(mocap.cs.cmu.edu), subject 131, in the cgspeed BVH conversion.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
import warnings
from pathlib import Path

import c3d
import numpy as np

from .. import _core

__all__ = ["Bvh", "read_bvh", "cmu_to_kinect", "bundled_clip", "CMU_TO_METRES", "CMU_KINECT_MAP", "C3dMarkers",
           "read_c3d", "joints_from_markers", "QUALISYS_KINECT_MAP"]

#: cgspeed's CMU BVH files are in inches / 0.45 ("CMU length units"): x 0.056444 gives metres.
CMU_TO_METRES = 0.056444


@dataclass
class Bvh:
    """A parsed BVH file. Joints include end sites (named ``<parent>_End``), in file order."""

    names: list[str]
    parents: np.ndarray          # (J,) int, -1 for the root
    offsets: np.ndarray          # (J, 3)
    channels: list[list[str]]    # per joint, e.g. ["Xposition", ..., "Zrotation", ...]; [] for end sites
    frame_time: float
    motion: np.ndarray           # (F, C) all channels, in file order

    @property
    def frames(self) -> int:
        return len(self.motion)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"BVH: no joint named {name!r}") from None

    def positions(self, scale: float = 1.0) -> np.ndarray:
        """World positions of every joint, (F, J, 3), by forward kinematics (times `scale`)."""
        f = self.frames
        global_r = np.zeros((len(self.names), f, 3, 3))
        global_t = np.zeros((len(self.names), f, 3))
        column = 0
        for j, chans in enumerate(self.channels):
            translation = np.broadcast_to(self.offsets[j], (f, 3)).copy()
            rotation = np.broadcast_to(np.eye(3), (f, 3, 3)).copy()
            for name in chans:
                values = self.motion[:, column]
                column += 1
                axis = "XYZ".index(name[0])
                if name.endswith("position"):
                    translation[:, axis] += values
                else:  # rotations compose in the order listed (intrinsic)
                    rotation = rotation @ _elementary(axis, np.radians(values))
            p = self.parents[j]
            if p < 0:
                global_r[j], global_t[j] = rotation, translation
            else:
                global_t[j] = global_t[p] + np.einsum("fij,fj->fi", global_r[p], translation)
                global_r[j] = global_r[p] @ rotation
        return np.transpose(global_t, (1, 0, 2)) * scale


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[..., axis, axis] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r


def read_bvh(path) -> Bvh:
    """Reads a BVH file; ValueError naming the line where it is not one."""
    path = Path(path)
    tokens: list[tuple[int, str]] = []
    text = path.read_text()
    head, sep, motion_text = text.partition("MOTION")
    if not sep:
        raise ValueError(f"{path}: no MOTION section: not a BVH file")
    for number, line in enumerate(head.splitlines(), start=1):
        tokens += [(number, t) for t in line.split()]
    names, parents, offsets, channels = [], [], [], []
    stack: list[int] = []
    at = 0

    def take() -> tuple[int, str]:
        nonlocal at
        if at >= len(tokens):
            raise ValueError(f"{path}: the HIERARCHY ends early")
        at += 1
        return tokens[at - 1]

    def expect(word: str) -> None:
        line, t = take()
        if t != word:
            raise ValueError(f"{path}:{line}: expected {word!r}, got {t!r}")

    expect("HIERARCHY")
    pending = None
    while at < len(tokens):
        line, t = take()
        if t in ("ROOT", "JOINT"):
            pending = (take()[1], False)
        elif t == "End":
            expect("Site")
            pending = (names[stack[-1]] + "_End", True)
        elif t == "{":
            if pending is None:
                raise ValueError(f"{path}:{line}: '{{' without a joint")
            names.append(pending[0])
            parents.append(stack[-1] if stack else -1)
            offsets.append(np.zeros(3))
            channels.append([])
            stack.append(len(names) - 1)
            pending = None
        elif t == "}":
            if not stack:
                raise ValueError(f"{path}:{line}: unbalanced '}}'")
            stack.pop()
        elif t == "OFFSET":
            try:
                offsets[stack[-1]] = np.array([float(take()[1]) for _ in range(3)])
            except (ValueError, IndexError) as exc:
                raise ValueError(f"{path}:{line}: bad OFFSET") from exc
        elif t == "CHANNELS":
            count = int(take()[1])
            chans = [take()[1] for _ in range(count)]
            bad = [c for c in chans if c not in {f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}]
            if bad:
                raise ValueError(f"{path}:{line}: unknown channel {bad[0]!r}")
            channels[stack[-1]] = chans
        else:
            raise ValueError(f"{path}:{line}: unexpected {t!r}")
    if stack or not names:
        raise ValueError(f"{path}: the HIERARCHY is unbalanced or empty")
    lines = [ln for ln in motion_text.splitlines() if ln.strip()]
    try:
        frames = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
        motion = np.array([[float(v) for v in ln.split()] for ln in lines[2:2 + frames]])
    except (IndexError, ValueError) as exc:
        raise ValueError(f"{path}: bad MOTION section ({exc})") from exc
    width = sum(len(c) for c in channels)
    if motion.shape != (frames, width):
        raise ValueError(f"{path}: MOTION has {motion.shape} values, the hierarchy needs {frames} x {width}")
    return Bvh(names, np.array(parents), np.array(offsets), channels, frame_time, motion)


#: Kinect v2 joint <- CMU joint (the mean where several are named). Heights in the CMU skeleton
#: (subject 131 standing): Hips 0.95 m, Chest 1.06, Chest2 = lowerneck 1.18, Neck 1.27 (shoulder
#: level), Head 1.36 (top of the neck), Head end site 1.45 (mid head). Kinect's SpineShoulder sits
#: between the shoulders and its Neck at the top of the neck, so each takes the CMU joint above
#: its namesake.
CMU_KINECT_MAP = {
    "SpineBase": ["Hips"], "SpineMid": ["Chest", "Chest2"], "Neck": ["Head"], "Head": ["Head_End"],
    "ShoulderLeft": ["LeftShoulder"], "ElbowLeft": ["LeftElbow"], "WristLeft": ["LeftWrist"],
    "HandLeft": ["lhand"], "ShoulderRight": ["RightShoulder"], "ElbowRight": ["RightElbow"],
    "WristRight": ["RightWrist"], "HandRight": ["rhand"], "HipLeft": ["LeftHip"], "KneeLeft": ["LeftKnee"],
    "AnkleLeft": ["LeftAnkle"], "FootLeft": ["LeftToe"], "HipRight": ["RightHip"], "KneeRight": ["RightKnee"],
    "AnkleRight": ["RightAnkle"], "FootRight": ["RightToe"], "SpineShoulder": ["Neck"],
    "HandTipLeft": ["LFingers_End"], "ThumbLeft": ["LThumb_End"], "HandTipRight": ["RFingers_End"],
    "ThumbRight": ["RThumb_End"],
}


def cmu_to_kinect(bvh: Bvh, model=None, scale: float = CMU_TO_METRES) -> np.ndarray:
    """(F, 25, 3) Kinect v2 joints in metres from a CMU BVH (Y up, as the file's world frame).
    Hand tips and thumbs come from the fingers' and thumbs' end sites."""
    model = model or _core.kinect_v2()
    world = bvh.positions(scale)
    if model.name != "kinect_v2":
        raise ValueError(f"model: the CMU mapping is to kinect_v2, not {model.name!r}")
    out = np.zeros((bvh.frames, len(model.joint_names), 3))
    for name, sources in CMU_KINECT_MAP.items():
        out[:, model.index(name)] = np.mean([world[:, bvh.index(s)] for s in sources], axis=0)
    return out


def bundled_clip(name: str = "cmu_131_01") -> Path:
    """Path of a bundled CMU clip: cmu_131_01 (start, walk, stop) or cmu_131_03 (start, hop, stop)."""
    path = Path(str(resources.files("mvmocap") / "data" / "mocap" / f"{name}.bvh"))
    if not path.is_file():
        raise ValueError(f"no bundled clip {name!r} (cmu_131_01, cmu_131_03)")
    return path


@dataclass
class C3dMarkers:
    """Optical markers from a C3D file: labels (M,), points (F, M, 3) metres (NaN where a marker was
    not seen), rate in Hz."""

    labels: list[str]
    points: np.ndarray
    rate: float


def read_c3d(path, y_up: bool = True) -> C3dMarkers:
    """Reads a C3D file's 3D markers (with the `c3d` package). Millimetres become metres; with `y_up`
    a Z-up lab frame (Vicon, Qualisys) is turned to Y up, as the rest of mvmocap uses."""
    path = Path(path)
    try:
        with open(path, "rb") as f, warnings.catch_warnings():
            warnings.filterwarnings("ignore", "No analog data found")  # markers only: nothing missing
            reader = c3d.Reader(f)
            labels = [label.strip() for label in reader.point_labels]
            units = reader.get("POINT:UNITS")
            scale = 0.001 if units is None or units.string_value.strip().lower() == "mm" else 1.0
            frames = [points[:, :4].copy() for _, points, _ in reader.read_frames()]
            rate = float(reader.point_rate)
    except Exception as exc:  # the c3d package raises assorted errors for malformed files
        if isinstance(exc, OSError):  # missing or unreadable: as it is
            raise
        raise ValueError(f"{path}: not a readable C3D file ({exc})") from exc
    data = np.array(frames)
    points = np.where(data[..., 3:4] >= 0, data[..., :3] * scale, np.nan)  # residual < 0: not seen
    if y_up:
        points = np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)
    return C3dMarkers(labels, points, rate)


#: Kinect v2 joints from the marker set of the Qualisys full-body sample (IOR-style labels): each
#: joint the mean of the markers that bracket it; the others are left NaN (not evaluated).
QUALISYS_KINECT_MAP = {
    "SpineBase": ["L_IAS", "R_IAS", "L_IPS", "R_IPS"], "SpineShoulder": ["SNJ", "CV7"],
    "Head": ["L_HDF", "R_HDF", "L_HDB", "R_HDB"],
    "ShoulderLeft": ["L_SAJ"], "ShoulderRight": ["R_SAJ"],
    "ElbowLeft": ["L_HLE", "L_HME"], "ElbowRight": ["R_HLE", "R_HME"],
    "WristLeft": ["L_RSP", "L_UHE"], "WristRight": ["R_RSP", "R_UHE"],
    "HandLeft": ["L_HM2", "L_HM5"], "HandRight": ["R_HM2", "R_HM5"],
    "KneeLeft": ["L_FLE", "L_FME"], "KneeRight": ["R_FLE", "R_FME"],
    "AnkleLeft": ["L_FAL", "L_TAM"], "AnkleRight": ["R_FAL", "R_TAM"],
    "FootLeft": ["L_FM1", "L_FM5"], "FootRight": ["R_FM1", "R_FM5"],
}


def joints_from_markers(markers: C3dMarkers, mapping: dict, model=None) -> np.ndarray:
    """(F, N, 3) ground-truth joints from markers: each mapped joint the mean of its markers (NaN in
    a frame where one of them is missing), unmapped joints NaN. ValueError naming an unknown label."""
    model = model or _core.kinect_v2()
    out = np.full((markers.points.shape[0], len(model.joint_names), 3), np.nan)
    for joint, labels in mapping.items():
        missing = [label for label in labels if label not in markers.labels]
        if missing:
            raise ValueError(f"mapping: {joint} uses markers {missing} that the file does not have")
        out[:, model.index(joint)] = np.mean([markers.points[:, markers.labels.index(label)] for label in labels], axis=0)
    return out
