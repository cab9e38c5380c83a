"""Fusion methods on several simulated scenes against their targets, in process, no network.

Each scene is mvmocap.workflows.demo's pipeline without the server: a bundled CMU clip (walking or hopping),
K virtual Kinect v2 sensors on an arc in front of the person, a table hiding the legs from the
middle one, the profile from every sensor's frames in which the person stands still (mvmocap
demo's default), calibration from skeletons (--rig skeletons, the default), from skeletons refined by
ICP on every sensor's simulated depth view (--rig clouds, as mvmocap demo does) or the true poses
(--rig true). A scene is run with
several seeds (the sensors' noise, biases, dropped frames and clocks); the table shows per scene the
mean MPJPE of state / bone_length / physical / robust over the seeds, the ratio of their means to
state's and, in brackets, the worst seed's ratio; physical's leg bone error against the profile, in
all frames and in the frames in which no sensor tracks the person mirrored; and, beside it, the
ground truth's own leg bone error against the same profile: the profile is measured by biased
sensors, so no fusion that comes close to the truth can be expected to come closer to it than that.

With --profile one, the profile is measured from sensor 0's standing start as the paper does; with
--profile all, from every sensor's standing start, pooled (mvmocap demo --profile-from).

A second table sets each method's MPJPE with rigid=True (bone-consistent output) beside its MPJPE
without; a third measures the leg bones against the truth's own lengths (not the profile's), with
the truth's own error against them beside.

The sensors' errors are the simulator's model fitted to real Kinect v2 takes (mvmocap.sim.KINECT_V2,
bench/errors.py); --errors literature runs the earlier white-noise model instead.

The sensors run free (each on its own clock, a random phase: mvmocap.sim.simulate), each brought
to the clip's frame instants as the server brings sensors to its output instants
(mvmocap.bodies_at_instants: interpolated between its own captures); --timing lockstep captures
them all at the clip's frames.

Run: .venv/bin/python bench/scenes.py [--seeds 10] [--profile still|one|all] [--errors fitted|literature]
[--rig skeletons|clouds|true] [--timing free|lockstep]
Targets: physical MPJPE <= 0.75 x state; robust <= 0.5 x state; robust's leg bone error against the
true lengths <= 15 mm;
bone_length and physical never worse than state by more than 2 %; rigid=True at most 5 mm MPJPE
over the same method without it.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import mvmocap as mm
from mvmocap import sim
from mvmocap.analysis import evaluate
from mvmocap.sim import mocap
from mvmocap.workflows import demo

SCENES = [("walk, 3 sensors", "cmu_131_01", 3), ("hop, 3 sensors", "cmu_131_03", 3),
          ("walk, 2 sensors", "cmu_131_01", 2), ("walk, 4 sensors", "cmu_131_01", 4),
          ("hop, 4 sensors", "cmu_131_03", 4)]
METHODS = ["state", "bone_length", "physical", "robust"]
ERRORS = {"fitted": sim.KINECT_V2, "literature": sim.LITERATURE}
RIGS = {"skeletons": "calibrated from skeletons", "clouds": "calibrated from skeletons, then ICP on depth views",
        "true": "the true rig"}
PROFILES = {"still": "every sensor's still frames", "one": "sensor 0's standing start",
            "all": "every sensor's standing start"}


def run_scene(clip: str, sensors: int, seed: int, model, profile_from: str = "still", errors=None,
              rig: str = "skeletons", timing: str = "free") -> dict:
    """MPJPE per method, physical's leg bone error (all frames, frames without a mirrored sensor) and
    the truth's, for one scene and seed; `rig`: "skeletons" (calibrated from them), "clouds" (then
    refined by ICP on the simulated depth views) or "true" (the sensors' true poses)."""
    truth, sensors_, table, outputs = demo.build_scene(mocap.bundled_clip(clip), sensors, seed, errors=errors,
                                                       timing=timing)
    views = demo.depth_views(truth, sensors_, table, seed) if rig == "clouds" else None
    profile, poses, _, truth_world = demo.profile_and_calibration(truth, outputs, model, profile_from, views)
    if rig == "true":
        poses = {o.sensor.sensor_id: outputs[0].sensor.pose.inverse() @ o.sensor.pose for o in outputs}
    world, states, _ = demo.calibrated_inputs(outputs, poses, len(truth))
    fused: dict = {}
    rows = evaluate.compare_methods(world, states, model, profile, truth_world, methods=METHODS,
                                    single_sensors=False, fused=fused, rigid=True)
    unmirrored = ~np.any([o.mirrored & o.sent for o in outputs], axis=0)
    true = true_bones(truth_world, model)
    return {"mpjpe": {m: rows[m]["mpjpe_mm"] for m in METHODS},
            "rigid_mpjpe": {m: rows[f"{m} rigid"]["mpjpe_mm"] for m in METHODS},
            "leg": rows["physical"]["leg_bone_error_mm"],
            "leg_unmirrored": evaluate.bone_error_mm(fused["physical"][unmirrored], model, profile, evaluate.LEG_BONES),
            "truth_leg": evaluate.bone_error_mm(truth_world, model, profile, evaluate.LEG_BONES),
            "true_leg": {m: evaluate.bone_error_mm(fused[m], model, true, evaluate.LEG_BONES)
                         for m in METHODS + ["robust rigid"]},
            "truth_own_leg": evaluate.bone_error_mm(truth_world, model, true, evaluate.LEG_BONES)}


def true_bones(truth, model) -> "mm.BodyProfile":
    """The truth's bone lengths: each bone's median over the clip (the mocap skeleton's joints are
    not exactly rigid either: its own error against these is shown beside the fusions')."""
    lengths = np.full(model.num_joints, np.nan)
    for parent, child in model.bones:
        length = np.median(np.linalg.norm(truth[:, child] - truth[:, parent], axis=-1))
        lengths[child] = length if length > 1e-3 else np.nan  # the mapping puts some hand joints together
    return mm.BodyProfile(model, lengths)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Example: .venv/bin/python bench/scenes.py --seeds 4")
    parser.add_argument("--seeds", type=int, default=10, help="run each scene with seeds 0 .. N-1 (default 10)")
    parser.add_argument("--profile", choices=list(demo.PROFILE_FROM), default="still",
                        help="the profile: every sensor's still frames (default), sensor 0's standing start, or "
                             "every sensor's standing start")
    parser.add_argument("--errors", choices=list(ERRORS), default="fitted",
                        help="the sensors' errors: fitted to real Kinect v2 takes (default), or the earlier model from "
                             "the literature (white noise)")
    parser.add_argument("--rig", choices=["skeletons", "clouds", "true"], default="skeletons",
                        help="calibrated from skeletons (default), from skeletons refined by ICP on simulated depth "
                             "views, or the true poses (the fusion alone)")
    parser.add_argument("--true-rig", action="store_const", const="true", dest="rig", help="the same as --rig true")
    parser.add_argument("--timing", choices=["free", "lockstep"], default="free",
                        help="the sensors capture on their own clocks, a random phase each (default), or all at the "
                             "clip's frames (how the figures in docs/benchmarks.md were made before sensors had clocks)")
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error("--seeds: at least 1")
    model = mm.kinect_v2()
    print(f"sensors: {args.timing} timing, errors {args.errors}; {RIGS[args.rig]}; MPJPE in mm, mean over seeds 0-{args.seeds - 1}; ratio of the means to "
          f"state (worst seed's ratio); leg bone error against the profile (from {PROFILES[args.profile]}) in mm")
    print(f"{'scene':<17}" + "".join(f"{m:>12}" for m in METHODS) + f"{'bone/state':>15}{'phys/state':>15}"
          f"{'robust/state':>15}{'phys leg':>10}{'unmirrored':>12}{'truth leg':>11}")
    rigid, true_legs = {}, {}
    for name, clip, k in SCENES:
        runs = [run_scene(clip, k, seed, model, args.profile, ERRORS[args.errors], args.rig, args.timing)
                for seed in range(args.seeds)]
        true_legs[name] = [np.mean([r["true_leg"][m] for r in runs]) for m in METHODS + ["robust rigid"]] + \
            [np.max([r["true_leg"]["robust"] for r in runs]), np.mean([r["truth_own_leg"] for r in runs])]
        rigid[name] = {m: (np.mean([r["mpjpe"][m] for r in runs]), np.mean([r["rigid_mpjpe"][m] for r in runs]),
                           np.max([r["rigid_mpjpe"][m] - r["mpjpe"][m] for r in runs])) for m in METHODS}
        mpjpe = {m: np.array([r["mpjpe"][m] for r in runs]) for m in METHODS}
        ratios = "".join(f"{mpjpe[m].mean() / mpjpe['state'].mean():>8.2f} ({np.max(mpjpe[m] / mpjpe['state']):.2f})"
                         for m in ("bone_length", "physical", "robust"))
        legs = [np.mean([r[key] for r in runs]) for key in ("leg", "leg_unmirrored", "truth_leg")]
        print(f"{name:<17}" + "".join(f"{mpjpe[m].mean():>12.1f}" for m in METHODS) + ratios +
              f"{legs[0]:>10.1f}{legs[1]:>12.1f}{legs[2]:>11.1f}")
    print("\nrigid=True (the profile's bone lengths kept): MPJPE in mm without -> with, mean over the seeds "
          "(the worst seed's change); target: at most +5 mm")
    print(f"{'scene':<17}" + "".join(f"{m:>24}" for m in METHODS))
    for name, row in rigid.items():
        print(f"{name:<17}" + "".join(f"{a:>9.1f} -> {b:5.1f} ({w:+5.1f})" for a, b, w in row.values()))
    print("\nleg bones (HipRight-KneeRight, KneeRight-AnkleRight) against the truth's own lengths: mean |length - true| "
          "in mm, mean over the seeds; target: robust <= 15 mm")
    print(f"{'scene':<17}" + "".join(f"{m:>13}" for m in METHODS + ["robust rigid"]) +
          f"{'robust worst':>14}{'truth own':>11}")
    for name, row in true_legs.items():
        print(f"{name:<17}" + "".join(f"{v:>13.1f}" for v in row[:-2]) + f"{row[-2]:>14.1f}{row[-1]:>11.1f}")
    print(f"rigid's own cost: {rigid_cost_us(model):.1f} us a frame (median of 7 interleaved runs of 'physical' with "
          "and without it over the first scene's inputs, 20x repeated)")
    return 0


def rigid_cost_us(model) -> float:
    _, clip, k = SCENES[0]
    truth, _, _, outputs = demo.build_scene(mocap.bundled_clip(clip), k, 0)
    profile, poses, _, _ = demo.profile_and_calibration(truth, outputs, model)
    world, states, _ = demo.calibrated_inputs(outputs, poses, len(truth))
    world, states = np.concatenate([world] * 20), np.concatenate([states] * 20)
    costs = []
    for _ in range(7):
        times = []
        for rigid in (False, True):
            fuser = mm.Fuser(model, profile, "physical", rigid=rigid)
            t = time.perf_counter()
            fuser.fuse_batch(world, states)
            times.append(time.perf_counter() - t)
        costs.append((times[1] - times[0]) / len(world) * 1e6)
    return float(np.median(costs))


if __name__ == "__main__":
    sys.exit(main())
