"""Error statistics of real sensors: what a Kinect-class body tracker does wrong, measured from
calibrated multi-view takes (and, the single-view figures, from one sensor alone).

Measured per take, over the frames in which each sensor sees exactly one body:

- **spread between views**: a sensor's Tracked joint against the median of the other sensors'
  Tracked estimates of it (world frame), binned by the joint's distance from its sensor and by the
  angle between the body's facing and the direction to the sensor; also its component along the
  sensor's line of sight (positive: the joint is placed nearer the sensor than the others place it);
- **bone lengths**: per bone, the spread over time of its length with both ends Tracked and with an
  end Inferred, and how much longer it is when Inferred;
- **tracking states**: per joint, the share of frames Inferred and NotTracked and how long an
  Inferred spell lasts;
- **jitter**: per joint group, the median frame-to-frame second difference of Tracked joints;
- **left/right swaps**: per sensor, the share of frames in which its limbs fit the other sensors'
  better with left and right exchanged.

The same measures on the simulator's output (``mvmocap.sim``) are what its error model is fitted
to (``bench/errors.py`` prints the two side by side).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .. import _core
from ..calibration.skeleton_rig import fit_skeleton_rig
from ..io.tracks import GROUPS, plain_joint_name, single_body, timeline

__all__ = ["DISTANCE_BINS_M", "ANGLE_BINS_DEG", "TakeViews", "views_of_tracks", "calibrate_take",
           "of_take", "measure", "pool", "summary", "format_stats"]

DISTANCE_BINS_M = (0.0, 2.0, 2.5, 3.0, 3.5, 4.0, 9.0)
ANGLE_BINS_DEG = (0.0, 20.0, 40.0, 60.0, 90.0, 180.1)
#: The limb joints whose left/right exchange a swap test looks at.
SWAP_JOINTS = ("ElbowLeft", "ElbowRight", "WristLeft", "WristRight", "KneeLeft", "KneeRight", "AnkleLeft",
               "AnkleRight")
#: A view counts as swapped in a frame when exchanging left and right brings its limb joints at
#: least this much nearer the other views' (mean distance ratio), from at least SWAP_MIN_M.
SWAP_RATIO = 0.6
SWAP_MIN_M = 0.10


@dataclass
class TakeViews:
    """One take's sensors on one timeline: positions (F, K, N, 3) each in its own camera frame (NaN
    where not seen), states (F, K, N), the K sensor ids, and their poses (T_world_sensor) or None."""

    positions: np.ndarray
    states: np.ndarray
    sensors: list
    poses: list | None
    fps: float = 30.0


def views_of_tracks(tracks: dict, poses: dict | None = None) -> TakeViews:
    """A take's tracks ({sensor id: SkeletonTrack}) on the longest one's timeline, each sensor's body
    where it sees exactly one."""
    times, index = timeline(tracks)
    sensors = sorted(tracks)
    pos, st = [], []
    for s in sensors:
        p, q = single_body(tracks[s], index[s])
        pos.append(np.where(q[..., None] > 0, p, np.nan))
        st.append(q)
    fps = 1e6 / float(np.median(np.diff(times))) if len(times) > 1 else 30.0
    return TakeViews(np.stack(pos, axis=1), np.stack(st, axis=1), sensors,
                     None if poses is None else [poses[s] for s in sensors], fps)


def calibrate_take(tracks: dict) -> dict:
    """Every sensor of a take in its first sensor's frame, from the take's own skeletons
    (`mvmocap.calibration.skeleton_rig.fit_skeleton_rig`): {sensor id: T_world_sensor}."""
    try:
        return fit_skeleton_rig([tracks], reference=min(tracks)).poses
    except ValueError as exc:
        raise ValueError(f"cannot calibrate the take on itself: {exc}") from None


def of_take(tracks: dict, poses: dict | None = None, model=None) -> dict:
    """`measure` of a take ({sensor id: SkeletonTrack}); with two sensors or more and no poses, the
    take is calibrated on itself (``"calibrated": "itself"``)."""
    how = "rig" if poses is not None else None
    if poses is None and len(tracks) > 1:
        poses, how = calibrate_take(tracks), "itself"
    elif poses is not None:
        missing = sorted(set(tracks) - set(poses))
        if missing:
            raise ValueError(f"the rig has no pose for sensor(s) {', '.join(map(str, missing))}")
    out = measure(views_of_tracks(tracks, poses), model)
    out["calibrated"] = how
    return out


def _indices(model, names) -> list[int]:
    wanted = {plain_joint_name(n) for n in names}
    return [j for j, name in enumerate(model.joint_names) if plain_joint_name(name) in wanted]


def _runs(mask: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return (edges[1::2] - edges[::2]).tolist()


def _facing(world: np.ndarray, model) -> np.ndarray | None:
    """The body's forward direction per frame, (F, 3), from hips and shoulders (up x right)."""
    try:
        hl, hr, sl, sr, sb, ss = (model.index(n) for n in ("HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight",
                                                           "SpineBase", "SpineShoulder"))
    except (ValueError, IndexError):
        return None
    right = world[:, hr] - world[:, hl] + world[:, sr] - world[:, sl]
    up = world[:, ss] - world[:, sb]
    forward = np.cross(up, right)
    with np.errstate(invalid="ignore", divide="ignore"):
        return forward / np.linalg.norm(forward, axis=-1, keepdims=True)


def _binned(values: np.ndarray, keys: np.ndarray, edges) -> list:
    """[(lo, hi, median, count)] of values by keys falling in [lo, hi)."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        v = values[(keys >= lo) & (keys < hi)]
        out.append([float(lo), float(hi), float(np.median(v)) if len(v) else float("nan"), int(len(v))])
    return out


def measure(take: TakeViews, model=None) -> dict:
    """The error statistics of one take (see the module's text). Single-view figures always; the
    between-view ones when the take has poses and two sensors or more. Millimetres."""
    with warnings.catch_warnings():  # joints no sensor saw in a frame: NaN medians, left out
        warnings.simplefilter("ignore", RuntimeWarning)
        return _measure(take, model or _core.kinect_v2())


def _measure(take: TakeViews, model) -> dict:
    pos, st = take.positions, take.states
    f, k, n, _ = pos.shape
    if n != len(model.joint_names):
        raise ValueError(f"the take has {n} joints per body, the model {model.name!r} {len(model.joint_names)}")
    names = model.joint_names
    out: dict = {"frames": int(f), "sensors": [int(s) for s in take.sensors], "fps": float(take.fps)}
    seen = (st > 0).any(axis=2)                                  # (F, K): the sensor saw the body
    # Tracking states: shares over the frames each sensor saw the body, and Inferred spells.
    states = {}
    for j, name in enumerate(names):
        s = st[:, :, j][seen]
        runs = sum((_runs(st[:, c, j] == 1) for c in range(k)), [])
        lost = sum((_runs((st[:, c, j] == 0) & seen[:, c]) for c in range(k)), [])
        states[name] = {"inferred": float(np.mean(s == 1)) if s.size else float("nan"),
                        "not_tracked": float(np.mean(s == 0)) if s.size else float("nan"),
                        "inferred_run_frames": float(np.mean(runs)) if runs else 0.0,
                        "not_tracked_run_frames": float(np.mean(lost)) if lost else 0.0}
    out["states"] = states
    # Bone lengths: spread over time per sensor, by the worse state of the bone's two ends.
    bones = {}
    for parent, child in model.bones:
        length = np.linalg.norm(pos[:, :, child] - pos[:, :, parent], axis=-1)   # (F, K)
        worst = np.minimum(st[:, :, child], st[:, :, parent])
        row = {}
        spreads = {"tracked": [], "inferred": []}
        tracked_median = np.full(k, np.nan)
        for c in range(k):
            t = length[worst[:, c] == 2, c]
            i = length[worst[:, c] == 1, c]
            if len(t) >= 2:
                spreads["tracked"].append(t.std())
                tracked_median[c] = np.median(t)
            if len(i) >= 2:
                spreads["inferred"].append(i.std())
        for key, v in spreads.items():
            row[f"{key}_spread_mm"] = float(np.mean(v) * 1000) if v else float("nan")
        stretch = [np.median(length[worst[:, c] == 1, c]) / tracked_median[c] - 1.0 for c in range(k)
                   if np.isfinite(tracked_median[c]) and (worst[:, c] == 1).sum() >= 2]
        row["inferred_stretch"] = float(np.mean(stretch)) if stretch else float("nan")
        row["tracked_length_mm"] = float(np.nanmedian(tracked_median) * 1000) if np.isfinite(tracked_median).any() \
            else float("nan")
        bones[f"{names[parent]}-{names[child]}"] = row
    out["bones"] = bones
    # Jitter: the median second difference of three consecutive Tracked frames, per group.
    second = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=-1)            # (F-2, K, N)
    steady = (st[2:] == 2) & (st[1:-1] == 2) & (st[:-2] == 2)
    jitter = {}
    for group, members in GROUPS.items():
        idx = _indices(model, members)
        v = second[:, :, idx][steady[:, :, idx]]
        jitter[group] = float(np.median(v) * 1000) if v.size else float("nan")
    out["jitter_mm"] = jitter
    if take.poses is None or k < 2:
        return out
    # Between views: each sensor's Tracked joints against the median of the others' (world frame).
    world = np.stack([take.poses[c].apply(np.nan_to_num(pos[:, c]).reshape(-1, 3)).reshape(f, n, 3)
                      for c in range(k)], axis=1)
    world[st == 0] = np.nan
    tracked = np.where((st == 2)[..., None], world, np.nan)
    consensus = np.nanmedian(tracked, axis=1) if k > 2 else None
    facing = _facing(consensus if consensus is not None else np.nanmean(tracked, axis=1), model)
    dist_all, angle_all, spread_all, along_all, joint_all = [], [], [], [], []
    swaps = {}
    swap_idx = _indices(model, SWAP_JOINTS)
    mirror = np.array(model.mirror_joints())
    for c in range(k):
        others = np.delete(tracked, c, axis=1)
        ref = np.nanmedian(others, axis=1)                                        # (F, N, 3)
        ok = (st[:, c] == 2) & np.isfinite(ref).all(axis=-1)
        origin = take.poses[c].translation
        delta = world[:, c] - ref
        ray = origin - world[:, c]
        ray_dist = np.linalg.norm(ray, axis=-1)
        along = np.einsum("fnk,fnk->fn", delta, ray / ray_dist[..., None])          # toward the sensor
        to_sensor = origin - np.nanmean(world[:, c], axis=1)
        to_sensor /= np.linalg.norm(to_sensor, axis=-1, keepdims=True)
        angle = np.degrees(np.arccos(np.clip(np.sum(facing * to_sensor, axis=-1), -1, 1))) if facing is not None \
            else np.full(f, np.nan)
        d = np.linalg.norm(delta, axis=-1)
        dist_all.append(np.linalg.norm(pos[:, c], axis=-1)[ok])
        angle_all.append(np.broadcast_to(angle[:, None], (f, n))[ok])
        spread_all.append(d[ok])
        along_all.append(along[ok])
        joint_all.append(np.broadcast_to(np.arange(n), (f, n))[ok])
        # Left/right swaps: the limbs nearer the others' with left and right exchanged.
        straight = np.nanmean(np.linalg.norm(world[:, c, swap_idx] - ref[:, swap_idx], axis=-1), axis=1)
        crossed = np.nanmean(np.linalg.norm(world[:, c][:, mirror][:, swap_idx] - ref[:, swap_idx], axis=-1), axis=1)
        usable = np.isfinite(straight) & np.isfinite(crossed) & seen[:, c]
        swapped = usable & (crossed < SWAP_RATIO * straight) & (straight > SWAP_MIN_M)
        swaps[str(take.sensors[c])] = {"frames": int(usable.sum()),
                                       "swapped": float(swapped.sum() / usable.sum()) if usable.any() else float("nan")}
    samples = {"spread": spread_all, "dist": dist_all, "angle": angle_all, "along": along_all, "joint": joint_all}
    samples = {key: np.concatenate(v) for key, v in samples.items()}
    out["spread_mm"] = _spread_figures(samples, model)
    out["swaps"] = swaps
    out["_samples"] = samples  # kept for pooling takes
    return out


def _spread_figures(s: dict, model) -> dict:
    """The spread between views (mm) from its samples (metres): overall, by distance, by facing,
    along the line of sight, by group and by joint."""
    def median_mm(values) -> float:
        return float(np.median(values) * 1000) if len(values) else float("nan")

    names = model.joint_names
    member = {g: np.isin(s["joint"], _indices(model, m)) for g, m in GROUPS.items()}
    return {"all": median_mm(s["spread"]),
            "by_group_distance": {g: _binned(s["spread"][m] * 1000, s["dist"][m], DISTANCE_BINS_M)
                                  for g, m in member.items()},
            "by_group_angle": {g: _binned(s["spread"][m] * 1000, s["angle"][m], ANGLE_BINS_DEG)
                               for g, m in member.items()},
            "by_distance": _binned(s["spread"] * 1000, s["dist"], DISTANCE_BINS_M),
            "by_angle": _binned(s["spread"] * 1000, s["angle"], ANGLE_BINS_DEG),
            "toward_sensor_mm": median_mm(s["along"]),
            "by_group": {g: median_mm(s["spread"][m]) for g, m in member.items()},
            "by_joint": {names[j]: median_mm(s["spread"][s["joint"] == j]) for j in range(len(names))
                         if (s["joint"] == j).any()}}


def pool(results: list[dict], model=None) -> dict:
    """Several takes' statistics as one: frame-weighted means of the single-view figures and the
    between-view medians over every take's samples."""
    model = model or _core.kinect_v2()
    if not results:
        raise ValueError("no takes to pool")
    frames = np.array([r["frames"] for r in results], float)

    def mean(values):
        v = np.array(values, float)
        ok = np.isfinite(v)
        return float(np.average(v[ok], weights=frames[ok])) if ok.any() else float("nan")

    out: dict = {"frames": int(frames.sum()), "takes": len(results)}
    out["states"] = {j: {key: mean([r["states"][j][key] for r in results]) for key in results[0]["states"][j]}
                     for j in results[0]["states"]}
    out["bones"] = {b: {key: mean([r["bones"][b][key] for r in results]) for key in results[0]["bones"][b]}
                    for b in results[0]["bones"]}
    out["jitter_mm"] = {g: mean([r["jitter_mm"][g] for r in results]) for g in results[0]["jitter_mm"]}
    multi = [r for r in results if "_samples" in r]
    if multi:
        out["spread_mm"] = _spread_figures({key: np.concatenate([r["_samples"][key] for r in multi])
                                            for key in multi[0]["_samples"]}, model)
        swapped = [v["swapped"] for r in multi for v in r["swaps"].values() if np.isfinite(v["swapped"])]
        out["swaps"] = {"median_sensor": float(np.median(swapped)) if swapped else float("nan"),
                        "worst_sensor": float(np.max(swapped)) if swapped else float("nan")}
    return out


def _mean(values) -> float:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def summary(stats: dict) -> dict:
    """The few figures a simulator is fitted to, from a take's or pooled statistics: name -> value."""
    st, bones = stats["states"], stats["bones"]
    legs = [b for b in bones if any(x in b for x in ("Knee", "Ankle"))]
    out = {
        "inferred share, all joints": _mean([v["inferred"] for v in st.values()]),
        "inferred share, ankles and feet": _mean([st[j]["inferred"] for j in st if j.startswith(("Ankle", "Foot"))]),
        "inferred spell, frames": _mean([v["inferred_run_frames"] for v in st.values() if v["inferred_run_frames"] > 0]),
        "not tracked share": _mean([v["not_tracked"] for v in st.values()]),
        "leg bone spread, Tracked, mm": _mean([bones[b]["tracked_spread_mm"] for b in legs]),
        "leg bone spread, Inferred, mm": _mean([bones[b]["inferred_spread_mm"] for b in legs]),
        "bone spread, Tracked, all bones, mm": _mean([v["tracked_spread_mm"] for v in bones.values()]),
        "Inferred stretch, leg bones": _mean([bones[b]["inferred_stretch"] for b in legs]),
    }
    for g, v in stats["jitter_mm"].items():
        out[f"jitter {g}, mm"] = v
    if "spread_mm" in stats:
        sp = stats["spread_mm"]
        out["spread between views, mm"] = sp["all"]
        for g, v in sp["by_group"].items():
            out[f"spread {g}, mm"] = v
        for lo, hi, v, count in sp["by_angle"]:
            if count:
                out[f"spread facing {lo:.0f}-{min(hi, 180):.0f} deg, mm"] = v
        out["toward the sensor, mm"] = sp["toward_sensor_mm"]
        swaps = stats.get("swaps", {})
        out["left/right swapped, worst sensor"] = swaps["worst_sensor"] if "worst_sensor" in swaps else \
            max((v["swapped"] for v in swaps.values()), default=float("nan"))
    return out


def format_stats(stats: dict, model=None, title: str = "") -> str:
    """The statistics as text tables."""
    model = model or _core.kinect_v2()
    lines = [title] if title else []
    lines.append(f"{stats['frames']} frames" + (f", {stats['takes']} takes" if "takes" in stats else
                                                 f", sensors {', '.join(map(str, stats.get('sensors', [])))}"))
    if "spread_mm" in stats:
        sp = stats["spread_mm"]
        lines.append("")
        lines.append(f"spread between views (a Tracked joint to the median of the others'): median {sp['all']:.1f} mm;"
                     f" along the line of sight, toward its sensor: {sp['toward_sensor_mm']:+.1f} mm")
        lines.append("  by distance from its sensor: " + ", ".join(
            f"{lo:.1f}-{hi:.1f} m {v:.0f} mm (n={c})" for lo, hi, v, c in sp["by_distance"] if c))
        lines.append("  by the body's facing to the sensor: " + ", ".join(
            f"{lo:.0f}-{min(hi, 180):.0f} deg {v:.0f} mm (n={c})" for lo, hi, v, c in sp["by_angle"] if c))
        lines.append("  by joint group: " + ", ".join(f"{g} {v:.0f} mm" for g, v in sp["by_group"].items()
                                                      if np.isfinite(v)))
        for key, unit, what in (("by_group_distance", "m", "distance"), ("by_group_angle", "deg", "facing")):
            bins = [i for i in range(len(sp[key]["torso"])) if any(rows[i][3] for rows in sp[key].values())]
            head = [f"{lo:g}-{min(hi, 180):g} {unit}" for lo, hi, *_ in (sp[key]["torso"][i] for i in bins)]
            lines.append(f"  {'by ' + what + ', mm':<20}" + "".join(f"{h:>12}" for h in head))
            for g, rows in sp[key].items():
                lines.append(f"  {g:<20}" + "".join(f"{rows[i][2]:>12.0f}" if rows[i][3] else f"{'-':>12}"
                                                    for i in bins))
        if "swaps" in stats:
            sw = stats["swaps"]
            if "median_sensor" in sw:
                lines.append(f"left/right swapped: median sensor {sw['median_sensor']:.1%} of frames, worst "
                             f"{sw['worst_sensor']:.1%}")
            else:
                lines.append("left/right swapped: " + ", ".join(f"sensor {s} {v['swapped']:.1%} of {v['frames']}"
                                                                 for s, v in sw.items()))
    lines.append("")
    lines.append("jitter (median frame-to-frame second difference, Tracked): " + ", ".join(
        f"{g} {v:.1f} mm" for g, v in stats["jitter_mm"].items() if np.isfinite(v)))
    lines.append("")
    lines.append(f"{'bone':<28}{'length':>8}{'spread T':>10}{'spread I':>10}{'I stretch':>11}")
    for b, v in stats["bones"].items():
        lines.append(f"{b:<28}{v['tracked_length_mm']:>8.0f}{v['tracked_spread_mm']:>10.1f}"
                     f"{v['inferred_spread_mm']:>10.1f}{v['inferred_stretch']:>+11.1%}")
    lines.append("")
    lines.append(f"{'joint':<16}{'Inferred':>10}{'spell':>8}{'NotTracked':>12}{'spell':>8}")
    for j, v in stats["states"].items():
        lines.append(f"{j:<16}{v['inferred']:>10.1%}{v['inferred_run_frames']:>8.1f}{v['not_tracked']:>12.1%}"
                     f"{v['not_tracked_run_frames']:>8.1f}")
    return "\n".join(lines)
