"""How many frames the server fuses from two free-running sensors, by --sync-window and phase.

Two sensors at 30 fps, 150 frames each, the second capturing `phase` ms after the first, fed to the
server's engine (mm.Engine, no socket) at their capture times plus 2 ms; the table counts the fused
frames. 150 means every pair of frames was fused together; 300 that each sensor's frames were
fused on their own, one view at a time. The rows: --fuse-at groups with each --sync-window, and
--fuse-at instants (the sync window unused: one fused frame per output instant).

Run: .venv/bin/python bench/sync_window.py [--frames 150] [--windows 12,20,33] [--phases 0,5,10,16,20,28]
"""

from __future__ import annotations

import argparse

import numpy as np

import mvmocap as mm
from mvmocap.sim import poses

PERIOD_US = 33_333


def fused_frames(window_ms: float, phase_ms: float, frames: int, fuse_at: str = "groups") -> int:
    settings = mm.ServerSettings()
    settings.apply("method", "average")
    settings.apply("fuse-at", fuse_at)
    settings.apply("sync-window", str(window_ms))
    engine = mm.Engine(settings)
    pose = poses.place(poses.pose(), position=(0.0, 0.95, 2.5))[None]
    tracked = np.full((1, 25), 2)
    events = sorted((1_000_000 + f * PERIOD_US + sensor * int(phase_ms * 1000), sensor, f)
                    for f in range(frames) for sensor in (0, 1))
    count = 0
    for t, sensor, f in events:
        count += len(engine.receive(mm.encode_frame(sensor, f, t, pose, tracked), t + 2000, "127.0.0.1:4000").fused)
        count += len(engine.tick(t + 2000).fused)
    return count + len(engine.flush(events[-1][0] + 10_000_000).fused)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--windows", default="12,20,33", help="--sync-window values, ms (12 is the default)")
    parser.add_argument("--phases", default="0,5,10,16,20,28", help="the second sensor's capture phase, ms")
    args = parser.parse_args()
    windows = [float(w) for w in args.windows.split(",")]
    phases = [float(p) for p in args.phases.split(",")]
    print(f"fused frames, two sensors at 30 fps, {args.frames} frames each")
    print(f"{'--sync-window':<16}" + "".join(f"{f'phase {p:g} ms':>14}" for p in phases))
    for w in windows:
        print(f"{w:<16g}" + "".join(f"{fused_frames(w, p, args.frames):>14}" for p in phases))
    print(f"{'instants':<16}" + "".join(f"{fused_frames(12, p, args.frames, 'instants'):>14}" for p in phases))


if __name__ == "__main__":
    main()
