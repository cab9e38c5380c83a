"""Static pictures of a recording for reports (matplotlib, no viewer needed): chosen fused frames
in the world frame, each sensor's view of the person in its own colour, the fused skeleton in
black, the sensors' positions and view directions from the rig."""

from __future__ import annotations

import numpy as np

from .. import _core
from .._extras import require
from .._fileio import atomic_path
from ..analysis import evaluate
from ..io.recording import read_recording

__all__ = ["frames_png"]

COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]


def _bones(ax, positions, states, parents, colour, width, label, style="-"):
    drawn = False
    for j, p in enumerate(parents):
        if p < 0 or states[j] == 0 or states[p] == 0:
            continue
        seg = positions[[p, j]]
        ax.plot(seg[:, 0], seg[:, 2], seg[:, 1], style, color=colour, lw=width,
                alpha=1.0 if min(states[j], states[p]) == 2 else 0.5, label=None if drawn else label)
        drawn = True
    inferred = states == 1
    ax.scatter(positions[inferred, 0], positions[inferred, 2], positions[inferred, 1], s=12, facecolors="none",
               edgecolors=colour)


def frames_png(recording, rig, frames, out, model=None) -> dict[int, list[int]]:
    """Draws the fused frames with these indices (of the recording's fused frames; negative from
    the end) side by side into a PNG at `out`. Solid bones: both joints Tracked; faint: one is
    Inferred; open circles: Inferred joints. Returns {fused frame index: the sensors drawn in it}."""
    require("matplotlib", "mvmocap picture").use("Agg")
    import matplotlib.pyplot as plt

    rec = read_recording(recording) if not hasattr(recording, "frames") else recording
    rig = _core.Rig.load(str(rig)) if not hasattr(rig, "poses") else rig
    model = model or _core.kinect_v2()
    views, view_states, sensors = evaluate.recording_views(rec, rig)
    fused = [f for f in rec.frames if f.sensor_id == _core.FUSED_SENSOR_ID]
    count = len(fused)
    chosen = []
    for i in frames:
        k = i + count if i < 0 else i
        if not 0 <= k < count:
            raise ValueError(f"frames: {i} is not a fused frame of the recording (it has {count})")
        chosen.append(k)
    if not chosen:
        raise ValueError("frames: choose at least one")
    parents = list(model.parents)
    fig = plt.figure(figsize=(4.2 * len(chosen), 4.6))
    poses = rig.poses
    drawn = {}
    for n, k in enumerate(chosen):
        ax = fig.add_subplot(1, len(chosen), n + 1, projection="3d")
        frame = fused[k]
        drawn[k] = []
        for s, sensor in enumerate(sensors):
            if view_states[k, s].any():
                _bones(ax, views[k, s], view_states[k, s], parents, COLOURS[s % len(COLOURS)], 1.2, f"sensor {sensor}")
                drawn[k].append(sensor)
        if len(frame.body_ids):
            _bones(ax, frame.positions[0], frame.states[0], parents, "black", 2.5, "fused")
        for s, sensor in enumerate(sensors):  # where each sensor is and where it looks (its +Z)
            t = poses[sensor]
            origin = t.apply(np.zeros((1, 3)))[0]
            look = t.apply(np.array([[0.0, 0.0, 0.6]]))[0] - origin
            ax.scatter([origin[0]], [origin[2]], [origin[1]], marker="s", s=30, color=COLOURS[s % len(COLOURS)])
            ax.quiver(origin[0], origin[2], origin[1], look[0], look[2], look[1], color=COLOURS[s % len(COLOURS)])
        origins = np.array([poses[sensor].apply(np.zeros((1, 3)))[0] for sensor in sensors])
        pts = np.concatenate([views[k][view_states[k] > 0], origins] + ([frame.positions[0][frame.states[0] > 0]]
                                                                        if len(frame.body_ids) else []))
        low, high = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
        centre, half = (low + high) / 2, max(float(np.max(high - low)) / 2 + 0.2, 1.0)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[2] - half, centre[2] + half)
        ax.set_zlim(centre[1] - half, centre[1] + half)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_zlabel("y (m)")
        ax.set_title(f"fused frame {k} (t = {(frame.timestamp_us - fused[0].timestamp_us) / 1e6:.2f} s)", fontsize=9)
        if n == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return drawn
