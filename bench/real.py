"""Fusion on real multi-camera Kinect v2 takes: the leg bones' spread over time, single views and
fused, with the project's default pipeline, against the real-data targets.

For every NTU RGB+D sample in the folder (the files of one performance, one per camera), the
cameras are calibrated from the setup's other samples (`mvmocap calibrate --skeletons`' fit, pooled
as `mvmocap batch` pools a setup; a setup with one sample is calibrated on itself, and says so).
Each sample is then fused with `state`, `physical` and `robust`, and `robust` with rigid=True, the
profile from every camera's still frames (the default), as `mvmocap batch` does. Printed per take:
- the leg bones' spread over time (standard deviation of the four thigh and shin lengths), of each
  camera alone and of each fusion;
- the fused joints' mean distance to the cameras' Tracked views;
- the calibration's transfer, the median distance of each camera's Tracked joints from the
  reference camera's on this take: all of them, the upper body's (head, neck, spine, shoulders),
  and, as the floor no calibration from skeletons gets under, all of them with the take calibrated
  on itself.

Run: .venv/bin/python bench/real.py [FOLDER]   (default: ../shared/data/kinect/ntu-3view; read there,
never shipped)
Targets: physical's spread <= 0.85 x state's and robust's <= 0.7 x on every take; rigid <= 2 mm;
the fused joints' distance to the Tracked views at most 5 % above state's; transfer <= 2 cm for
every camera.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import mvmocap as mm
from mvmocap.analysis import evaluate
from mvmocap.calibration import skeleton_rig
from mvmocap.workflows import batch

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "kinect" / "ntu-3view"
METHODS = ["state", "physical", "robust"]
#: The upper body's joints (head, neck, spine, shoulders): what a seated take's cameras still agree on.
UPPER = [mm.kinect_v2().index(j) for j in ("Head", "Neck", "SpineShoulder", "SpineMid", "ShoulderLeft", "ShoulderRight")]


def transfer_mm(tracks, poses, reference, joints=None) -> dict:
    """Each camera's median distance from the reference camera's Tracked joints (`joints`: only
    those), this take, mm."""
    out = {}
    frames = min(len(t.times_us) for t in tracks.values())
    ref = poses[reference].apply(np.nan_to_num(tracks[reference].positions[:frames, 0]).reshape(-1, 3)).reshape(frames, -1, 3)
    for camera, t in tracks.items():
        if camera == reference or camera not in poses:
            continue
        world = poses[camera].apply(np.nan_to_num(t.positions[:frames, 0]).reshape(-1, 3)).reshape(frames, -1, 3)
        both = (t.states[:frames, 0] == 2) & (tracks[reference].states[:frames, 0] == 2)
        d = np.linalg.norm(world - ref, axis=-1)
        if joints is not None:
            d, both = d[:, joints], both[:, joints]
        out[camera] = float(np.median(d[both]) * 1000)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", nargs="?", default=str(DEFAULT), help="NTU .skeleton files")
    args = parser.parse_args()
    samples = [s for s in batch.find_samples(args.folder) if not s.problem]
    if not samples:
        print(f"no NTU samples in {args.folder}", file=sys.stderr)
        return 2
    model = mm.kinect_v2()
    rows, met = [], {"physical": True, "robust": True, "rigid": True, "distance": True, "transfer": True}
    work = Path(tempfile.mkdtemp(prefix="mvmocap-real-"))
    for sample in samples:
        others = [s for s in samples if s.setup == sample.setup and s.name != sample.name]
        report = batch.calibrate_setup(sample.setup, others or [sample], work / sample.name)
        rig = mm.Rig.load(str(batch.rig_path(work / sample.name, sample.setup)))
        tracks, _ = batch.read_tracks(sample)
        plain = batch.fuse_sample(tracks, rig.poses, model, METHODS)["measures"]
        rigid = batch.fuse_sample(tracks, rig.poses, model, ["robust"], rigid=True)["measures"]
        views = [evaluate.bone_spread_mm(np.where(t.states[:, 0, :, None] > 0, t.positions[:, 0], np.nan), model)
                 for _, t in sorted(tracks.items())]
        transfer = transfer_mm(tracks, rig.poses, report["reference"])
        upper = transfer_mm(tracks, rig.poses, report["reference"], UPPER)
        itself = skeleton_rig.fit_skeleton_rig([tracks], reference=report["reference"]).poses
        floor = (transfer_mm(tracks, itself, report["reference"]), transfer_mm(tracks, itself, report["reference"], UPPER))
        s = {m: plain[f"{m}_leg_spread_mm"] for m in METHODS}
        d = {m: plain[f"{m}_distance_to_views_mm"] for m in METHODS}
        rows.append((sample.name, "other takes" if others else "itself", views, s, rigid["robust_leg_spread_mm"], d,
                     transfer, upper, floor))
        met["physical"] &= s["physical"] <= 0.85 * s["state"]
        met["robust"] &= s["robust"] <= 0.7 * s["state"]
        met["rigid"] &= rigid["robust_leg_spread_mm"] <= 2.0
        met["distance"] &= max(d["physical"], d["robust"]) <= 1.05 * d["state"]
        met["transfer"] &= all(v <= 20.0 for v in transfer.values())
    print("leg bones' spread over time, mm (single views; fused); the fused joints' distance to the Tracked views, mm")
    print(f"{'take':<18}{'calibrated on':<14}{'single views':<22}{'state':>7}{'physical':>14}{'robust':>14}"
          f"{'robust rigid':>13}   to views: state/phys/robust")
    for name, on, views, s, rigid_spread, d, transfer, upper, floor in rows:
        print(f"{name:<18}{on:<14}{' / '.join(f'{v:.1f}' for v in views):<22}{s['state']:>7.1f}"
              f"{s['physical']:>8.1f} ({s['physical'] / s['state']:.2f})"
              f"{s['robust']:>8.1f} ({s['robust'] / s['state']:.2f}){rigid_spread:>13.2f}   "
              f"{d['state']:.0f} / {d['physical']:.0f} / {d['robust']:.0f}")
    print("\ncalibration transfer: each camera's Tracked joints' median distance from the reference camera's on the "
          "take, mm,\nwith the rig from the other takes, and with the take calibrated on itself (the floor)")
    print(f"{'take':<18}{'camera':<8}{'all joints':>11}{'upper body':>12}{'itself: all':>13}{'upper body':>12}")
    for name, *_, transfer, upper, floor in rows:
        for c, v in transfer.items():
            print(f"{name:<18}{f'C{c:03d}':<8}{v:>11.0f}{upper[c]:>12.0f}{floor[0][c]:>13.0f}{floor[1][c]:>12.0f}")
    print("targets: " + "; ".join(f"{k} {'met' if v else 'not met'}" for k, v in met.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
