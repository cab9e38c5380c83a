"""Fusion methods on several simulated scenes (issue 5's targets), in process, no network.

Each scene is mvmocap.demo's pipeline without the server: a bundled CMU clip (walking or hopping),
K virtual Kinect v2 sensors on an arc in front of the person, a table hiding the legs from the
middle one, the profile from the standing start, calibration from skeletons. Prints per scene the
MPJPE of state / bone_length / physical / robust, their ratios to state, physical's leg bone error
and, beside it, the ground truth's own leg bone error against the same profile: the profile is measured
by one (biased) sensor, so no fusion can be expected to come closer to it than the truth does.

Run: .venv/bin/python bench/scenes.py [--seeds 0,1]
Targets: physical MPJPE <= 0.75 x state; robust <= 0.5 x state; physical leg bone error <= 10 mm;
bone_length and physical never worse than state by more than 2 %.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import mvmocap as mm
from mvmocap import demo, evaluate, mocap

SCENES = [("walk, 3 sensors", "cmu_131_01", 3), ("hop, 3 sensors", "cmu_131_03", 3),
          ("walk, 2 sensors", "cmu_131_01", 2), ("walk, 4 sensors", "cmu_131_01", 4),
          ("hop, 4 sensors", "cmu_131_03", 4)]
METHODS = ["state", "bone_length", "physical", "robust"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Example: .venv/bin/python bench/scenes.py")
    parser.add_argument("--seeds", default="0,1", help="comma-separated seeds; the table shows their mean")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    model = mm.kinect_v2()
    print(f"MPJPE in mm (mean over seeds {seeds}); ratios to state; leg bone error against the profile in mm")
    print(f"{'scene':<18}" + "".join(f"{m:>13}" for m in METHODS) + f"{'bone/state':>12}{'phys/state':>12}"
          f"{'robust/state':>14}{'phys leg':>10}{'truth leg':>11}")
    for name, clip, k in SCENES:
        mpjpe = {m: [] for m in METHODS}
        leg, truth_leg = [], []
        for seed in seeds:
            truth, _, _, outputs = demo.build_scene(mocap.bundled_clip(clip), k, seed)
            profile, poses, _, truth_world = demo.profile_and_calibration(truth, outputs, model)
            world, states, positions = demo.calibrated_inputs(outputs, poses)
            rows = evaluate.compare_methods(world, states, model, profile, truth_world, methods=METHODS,
                                            sensor_positions=positions, single_sensors=False)
            for m in METHODS:
                mpjpe[m].append(rows[m]["mpjpe_mm"])
            leg.append(rows["physical"]["leg_bone_error_mm"])
            truth_leg.append(evaluate.bone_error_mm(truth_world, model, profile, evaluate.LEG_BONES))
        mean = {m: float(np.mean(v)) for m, v in mpjpe.items()}
        print(f"{name:<18}" + "".join(f"{mean[m]:>13.1f}" for m in METHODS) +
              "".join(f"{mean[m] / mean['state']:>12.2f}" for m in ("bone_length", "physical")) +
              f"{mean['robust'] / mean['state']:>14.2f}{np.mean(leg):>10.1f}{np.mean(truth_leg):>11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
