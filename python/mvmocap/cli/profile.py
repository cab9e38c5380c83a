"""mvmocap profile: a body profile (bone lengths) measured from a scene's frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mvmocap as mm

from .common import CliError, add_command, load_scene, model_of


def add_to(sub) -> None:
    p = add_command(sub, "profile", help="measure a body profile (bone lengths) from frames of one sensor",
                    description="Measures each bone's length as the median over frames in which both its joints "
                                "are Tracked.",
                    example="mvmocap profile scene.npz --out me.profile.json --sensor all")
    p.add_argument("scene", help="scene .npz")
    p.add_argument("--sensor", help="use this sensor's frames; 'all': every sensor's, pooled (bone lengths need no "
                                    "calibration); 'still': every sensor's frames in which the person stands still "
                                    "(detected), a bone short of frames taking its left/right counterpart's length; "
                                    "default: the scene's standing phase")
    p.add_argument("--min-frames", type=int, default=10, help="Tracked frames required per bone")
    p.add_argument("--partial", action="store_true", help="leave bones with too few frames unknown instead of failing")
    p.add_argument("--out", required=True, help="profile JSON to write")
    p.set_defaults(run=run)


def frames_of(scene: dict, sensor: str | None):
    """The frames to measure: the standing phase, one sensor's, or every sensor's pooled."""
    if sensor is None:
        if "standing_positions" not in scene:
            raise CliError("the scene has no 'standing_positions'; choose a sensor's frames with --sensor K")
        return scene["standing_positions"], scene["standing_states"]
    if sensor == "all":
        f, k, n, _ = scene["positions"].shape
        return (np.swapaxes(scene["positions"], 0, 1).reshape(k * f, n, 3),
                np.swapaxes(scene["states"], 0, 1).reshape(k * f, n))
    k = scene["positions"].shape[1]
    try:
        index = int(sensor)
    except ValueError:
        raise CliError(f"--sensor: a sensor number or 'all', not {sensor!r}") from None
    if not 0 <= index < k:
        raise CliError(f"--sensor: {index} is not a sensor of this scene (0..{k - 1})")
    return scene["positions"][:, index], scene["states"][:, index]


def run(args) -> int:
    scene = load_scene(Path(args.scene))
    model = model_of(scene)
    if args.sensor == "still":
        positions, states = scene["positions"], scene["states"]
        profile = mm.BodyProfile.from_views(positions.astype(np.float64), states, model, min_frames=args.min_frames,
                                            allow_partial=args.partial)
    else:
        positions, states = frames_of(scene, args.sensor)
        profile = mm.BodyProfile.measure(positions.astype(np.float64), states, model, min_frames=args.min_frames,
                                         allow_partial=args.partial)
    profile.save(args.out)
    print(f"measured {sum(f > 0 for f in profile.bone_frames)} bones from {positions.shape[0]} frames -> {args.out}")
    for parent, child in model.bones:
        length, frames = profile.bone_lengths[child], profile.bone_frames[child]
        how = (f"{frames} frames" if frames else "its left/right counterpart's" if np.isfinite(length) else "unknown")
        print(f"  {model.joint_names[parent]:>14} - {model.joint_names[child]:<14} "
              f"{length * 1000:7.1f} mm  (spread {profile.bone_spread[child] * 1000:.1f} mm, {how})")
    return 0
