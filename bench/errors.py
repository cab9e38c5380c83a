"""Real Kinect v2 errors against the simulator's: the figures `mvmocap.sim.KINECT_V2` is fitted to.

The real side: every NTU RGB+D take in the folder (three cameras at -45/0/+45 degrees), each
calibrated on itself, measured by `mvmocap.analysis.stats` and pooled. The simulated side: the same measures
on NTU-like takes of the simulator (`mvmocap.sim.ntu_dataset.synthetic_take`: three cameras on a 90 degree arc,
2.6-3 m away, stretches of the bundled CMU clips in which the person faces the middle camera),
calibrated the same way, with the fitted model and with the earlier model from the literature.

Run: .venv/bin/python bench/errors.py [FOLDER] [--takes 8]   (default FOLDER:
../shared/data/kinect/ntu-3view, read there, never shipped)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mvmocap import sim
from mvmocap.analysis import stats
from mvmocap.sim import ntu_dataset
from mvmocap.workflows import batch

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "kinect" / "ntu-3view"


# Stretches of the bundled clips (action as in mvmocap.sim.ntu_dataset, first frame at 30 Hz) in which the person
# faces the middle camera throughout, as in the real takes: 75 frames each.
WINDOWS = ((1, 0), (1, 120), (2, 0), (1, 160))


def simulated(errors: sim.ErrorModel, takes: int, frames: int = 75) -> dict:
    results = []
    for t in range(takes):
        rig = ntu_dataset.synthetic_rig(1 + t % 2, seed=11)
        for sensor in rig:
            sensor.errors = errors
        action, start = WINDOWS[t % len(WINDOWS)]
        tracks = ntu_dataset.synthetic_take(rig, action, performer=1 + t % 3, frames=frames, seed=100 + t, start=start)
        results.append(stats.of_take(tracks))
    return stats.summary(stats.pool(results))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", nargs="?", default=str(DEFAULT), help="NTU .skeleton files of multi-camera takes")
    parser.add_argument("--takes", type=int, default=8, help="simulated takes per model (default 8)")
    args = parser.parse_args()
    samples = [s for s in batch.find_samples(args.folder) if not s.problem and len(s.files) > 1] \
        if Path(args.folder).is_dir() else []
    if not samples:
        print(f"no multi-camera NTU takes in {args.folder}", file=sys.stderr)
        return 2
    real = stats.summary(stats.pool([stats.of_take(batch.read_tracks(s)[0]) for s in samples]))
    fitted = simulated(sim.KINECT_V2, args.takes)
    literature = simulated(sim.LITERATURE, args.takes)
    print(f"real: {len(samples)} NTU takes ({', '.join(s.name for s in samples)}); simulated: {args.takes} takes "
          "per model")
    print(f"{'figure':<42}{'real':>10}{'fitted':>10}{'ratio':>8}{'literature':>12}{'ratio':>8}")
    for key, value in real.items():
        f, lit = fitted.get(key, np.nan), literature.get(key, np.nan)
        pct = "share" in key or "swapped" in key or "stretch" in key
        fmt = (lambda v: f"{v:.1%}") if pct else (lambda v: f"{v:.1f}")
        ratio = (lambda v: f"{v / value:>8.2f}") if value else (lambda v: f"{'-':>8}")
        print(f"{key:<42}{fmt(value):>10}{fmt(f):>10}{ratio(f)}{fmt(lit):>12}{ratio(lit)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
