"""Every sensor's pose in a reference sensor's frame from the skeletons they saw at once, over one
or more takes of one rig: a robust weighted fit with each take's time offsets, then each sensor
refitted to the others' consensus."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ..io.tracks import groups_of, single_body

__all__ = ["RigCalibration", "fit_skeleton_rig", "RELIABILITY", "ROBUST_SCALE_M", "NOISE_PER_M",
           "MAX_SKELETON_RMS_M", "MIN_SKELETON_INLIER_FRACTION", "CLOUDS_ADVISED_ABOVE_M"]

# When a calibration is written but looks wrong (warnings; the C++ core refuses outright what it
# cannot trust): beyond Kinect v2's joint noise, or a minority of agreeing joints.
MAX_SKELETON_RMS_M = 0.06
MIN_SKELETON_INLIER_FRACTION = 0.5
#: A sensor whose expected error (see `fit_skeleton_rig`) is above this gets a warning that depth
#: clouds (ICP) would fix it.
CLOUDS_ADVISED_ABOVE_M = 0.02


@dataclass
class RigCalibration:
    """Every sensor's pose in the first sensor's frame, from skeletons."""

    reference: int
    poses: dict            # sensor id -> T_reference_sensor (.rms: its fit's)
    report: dict
    warnings: list = field(default_factory=list)
    models: dict = field(default_factory=dict)  # sensor id -> its model's name, when the sensors mix models
    # sensor id -> (6, 6) covariance of its pose, [rotation rad, translation m] as a left perturbation
    # in the reference's frame: the bootstrap's, plus the views' systematic disagreement (see fit_skeleton_rig)
    covariance: dict = field(default_factory=dict)
    feet: dict = field(default_factory=dict)  # sensor id -> (M, 3) its Tracked foot joints (checks its cloud's floor)
    conventions: dict = field(default_factory=dict)  # sensor id -> its axes, "kinect" (y up) or "optical" (y down)


#: How much a Tracked joint counts in the skeleton fit, by group (mvmocap.io.tracks.GROUPS): 1/spread
#: of the real spread between calibrated Kinect v2 views (`mvmocap stats`, NTU RGB+D S001, with the
#: earlier camera-by-camera fit: torso 36, arms 35, knees 77, ankles 73, hands 98, feet 131 mm), the
#: torso's 1. (With this fit the feet come out at 74 mm; weights from those figures move the real
#: takes' transfer by under 2 mm. 1/spread^2, the inverse variance, fitted the simulator's rigs
#: worse: limbs also give the fit its leverage.)
RELIABILITY = {"torso": 1.0, "arms": 1.0, "knees": 0.47, "ankles": 0.49, "hands": 0.37, "feet": 0.27}
#: The residual (metres) at which a correspondence's weight halves (Cauchy): Kinect's views of
#: one joint lie a few centimetres apart; a mistracked or swapped limb, decimetres.
ROBUST_SCALE_M = 0.05
#: Sensor noise grows with distance: relative, per metre beyond 3 m (as `mvmocap.sim.KINECT_V2`).
NOISE_PER_M = 0.15


def _single_body_views(track):
    """A track's body where it sees exactly one: times (F,), positions (F, N, 3), states (F, N)."""
    return (track.times_us.astype(np.float64),) + single_body(track)


def _interpolated(times, pos, st, at):
    """Positions and states at the times `at`, linear between the two frames around each (no more
    than 1.5 frame intervals apart); a joint is Tracked there when both frames track it."""
    m, n = len(at), pos.shape[1]
    out, states = np.zeros((m, n, 3)), np.zeros((m, n), dtype=np.uint8)
    if len(times) < 2:
        return out, states
    interval = float(np.median(np.diff(times)))
    j = np.clip(np.searchsorted(times, at, side="right"), 1, len(times) - 1)
    lo, hi = j - 1, j
    span = times[hi] - times[lo]
    a = (at - times[lo]) / np.where(span > 0, span, 1.0)
    ok = (a >= -1e-9) & (a <= 1 + 1e-9) & (span > 0) & (span <= 1.5 * interval)
    out = pos[lo] * (1 - a)[:, None, None] + pos[hi] * a[:, None, None]
    states = np.where(ok[:, None], np.minimum(st[lo], st[hi]), 0).astype(np.uint8)
    return out, states


def _reliability(model, n: int) -> np.ndarray:
    if len(model.joint_names) != n:
        return np.ones(n)
    return np.array([RELIABILITY[g] for g in groups_of(model)])


def _distance_weight(cam: np.ndarray) -> np.ndarray:
    """1 / the relative noise variance of joints at their distances from their sensor, (..., 3) -> (...)."""
    return 1.0 / np.clip(1.0 + NOISE_PER_M * (np.linalg.norm(cam, axis=-1) - 3.0), 0.3, None) ** 2


def _smoothed(times, pos: np.ndarray, st: np.ndarray):
    """A binomial low-pass over five frames (a joint Tracked in all five, else not Tracked), to find
    the time offset with less noise."""
    kernel = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
    out, ok = np.zeros_like(pos), np.zeros(st.shape, dtype=bool)
    if len(pos) >= 5:
        ok[2:-2] = np.all([st[k:len(pos) - 4 + k] == 2 for k in range(5)], axis=0)
        out[2:-2] = sum(w * pos[k:len(pos) - 4 + k] for k, w in enumerate(kernel))
    return times, out, np.where(ok, 2, 0).astype(np.uint8)


class _Pairing:
    """The reference's frames of one take and another sensor's joints at those times, shifted; and
    both low-passed, for finding the shift."""

    def __init__(self, ref_track, track):
        self.times, self.a, self.sa = _single_body_views(ref_track)
        self.own = _single_body_views(track)
        self.ref_smooth, self.own_smooth = _smoothed(self.times, self.a, self.sa), _smoothed(*self.own)

    def at(self, offset_us: float):
        return _interpolated(*self.own, self.times + offset_us)


def _correspondences(pairings, offsets, reliability, with_frames: bool = False):
    """Pooled Tracked correspondences (reference point, sensor point, weight, joint index); with
    `with_frames` also each one's (take, frame) as an (M, 2) array."""
    a_all, b_all, w_all, j_all, f_all = [], [], [], [], []
    for k, (p, offset) in enumerate(zip(pairings, offsets)):
        b, sb = p.at(offset)
        both = (p.sa == 2) & (sb == 2)
        if not both.any():
            continue
        w = reliability[None, :] * 2.0 / (1.0 / _distance_weight(p.a) + 1.0 / _distance_weight(b))
        a_all.append(p.a[both])
        b_all.append(b[both])
        w_all.append(w[both])
        frames, joints = np.nonzero(both)
        j_all.append(joints)
        f_all.append(np.column_stack([np.full(len(frames), k), frames]))
    if not a_all:
        out = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=int)
        return out + (np.zeros((0, 2), dtype=int),) if with_frames else out
    out = np.concatenate(a_all), np.concatenate(b_all), np.concatenate(w_all), np.concatenate(j_all)
    return out + (np.concatenate(f_all),) if with_frames else out


def _pose_difference(a, b) -> np.ndarray:
    """[rotation vector (rad), translation (m)] of the left perturbation taking b to a."""
    r = a.rotation @ b.rotation.T
    angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    w = axis * (angle / (2 * np.sin(angle))) if angle > 1e-9 else axis / 2
    return np.concatenate([w, a.translation - r @ b.translation])


def _uncertainty(t, pairings: list, offsets: list, reliability, rounds: int = 40, block_s: float = 1.0,
                 seed: int = 0) -> tuple[np.ndarray, dict]:
    """The pose's (6, 6) covariance and its parts (see fit_skeleton_rig): a block bootstrap (whole
    takes when there are several, then blocks of `block_s` seconds of frames within them: frames
    a few apart are not independent) refitting the pose each round; and the views' systematic
    disagreement, which no resampling sees."""
    a, b, w, joints, frames = _correspondences(pairings, offsets, reliability, with_frames=True)
    if len(a) < 10:
        return np.diag([1.0] * 3 + [1.0] * 3), {"bootstrap_m": float("nan"), "systematic_m": float("nan")}
    interval_s = float(np.median([np.median(np.diff(p.times)) for p in pairings if len(p.times) > 1])) / 1e6
    per_block = max(1, int(round(block_s / max(interval_s, 1e-3))))
    block = frames[:, 0] * 1_000_000 + frames[:, 1] // per_block
    blocks, index = np.unique(block, return_inverse=True)
    takes = frames[:, 0]
    rng = np.random.default_rng(seed)
    deltas = []
    for _ in range(rounds):
        chosen = rng.choice(np.unique(takes), size=len(np.unique(takes))) if len(np.unique(takes)) > 1 \
            else np.unique(takes)
        count = np.zeros(len(blocks))
        for k in chosen:  # within each chosen take, its blocks resampled
            own = np.unique(index[takes == k])
            np.add.at(count, rng.choice(own, size=len(own)), 1.0)
        weight = w * count[index]
        if weight.sum() <= 0:
            continue
        deltas.append(_pose_difference(_refit(t, a, b, weight, 2), t))
    bootstrap = np.cov(np.array(deltas).T) if len(deltas) > 2 else np.eye(6)
    # The systematic part: the joints' mean residuals (each view's own error of the body, the same
    # in every frame), which the rigid fit leaves; as much again is taken to be absorbed into the
    # pose, spread over translation and, over the person's distance, rotation.
    residual = t.apply(b) - a
    present = np.unique(joints)
    middles = np.array([np.median(residual[joints == j], axis=0) for j in present])  # robust to lost joints
    mass = np.array([w[joints == j].sum() for j in present])
    systematic = float(np.sqrt(np.sum(mass * np.sum(middles**2, axis=1)) / np.sum(mass)))
    lever = max(float(np.median(np.linalg.norm(b, axis=1))), 0.5)
    extra = np.diag([(systematic / lever) ** 2 / 3] * 3 + [systematic**2 / 3] * 3)
    parts = {"bootstrap_m": float(np.sqrt(np.trace(bootstrap[3:, 3:]))),
             "bootstrap_deg": float(np.degrees(np.sqrt(np.trace(bootstrap[:3, :3])))),
             "systematic_m": systematic, "bootstrap_rounds": len(deltas)}
    return bootstrap + extra, parts


def _cauchy(d: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + (d / ROBUST_SCALE_M) ** 2)


def _refit(t, a, b, w, rounds: int = 4):
    """Weighted least squares from `t`, re-weighting each round by the residuals (Cauchy)."""
    for _ in range(rounds):
        d = np.linalg.norm(t.apply(b) - a, axis=-1)
        t = _core.rigid_transform(b, a, w * _cauchy(d))
    return t


def _offset_cost(t, pairing, offset, reliability, span) -> float:
    """The robust cost of the sensor's joints shifted by `offset` against the reference's, both
    low-passed and interpolated at four phases of every frame interval within `span` (the same
    times for every offset: comparing at the reference's own frames would favour half-frame
    shifts, whose interpolation averages away part of the noise)."""
    times = pairing.times
    interval = float(np.median(np.diff(times)))
    at = (times[:, None] + interval * np.arange(4)[None, :] / 4).ravel()
    at = at[(at >= span[0]) & (at <= span[1])]
    a, sa = _interpolated(*pairing.ref_smooth, at)
    b, sb = _interpolated(*pairing.own_smooth, at + offset)
    both = (sa == 2) & (sb == 2)
    w = (reliability[None, :] * _distance_weight(a))[both]
    a, b = a[both], b[both]
    if len(a) < 10:
        return float("inf")
    d = np.linalg.norm(t.apply(b) - a, axis=-1)
    return float(np.sum(w * np.log1p((d / ROBUST_SCALE_M) ** 2)) / np.sum(w))


def _best_offset(t, pairing, reliability, max_offset_us: float, min_gain: float):
    """The time shift of the sensor against the reference (microseconds, sub-frame) that brings its
    joints nearest the reference's, and the relative drop of the cost against no shift. The shift
    is 0 unless the cost has a clear minimum there: at least `min_gain` below no shift, rising by
    half that within two frames on either side, and two frames inside the range searched (a
    person standing still, or slow, leaves it unobservable)."""
    if len(pairing.times) < 2 or len(pairing.own[0]) < 2:
        return 0.0, 0.0
    interval = float(np.median(np.diff(pairing.times)))
    step = interval / 4
    grid = np.arange(-max_offset_us, max_offset_us + 1e-6, step)
    own = pairing.own[0]
    span = (max(pairing.times[0], own[0] + max_offset_us), min(pairing.times[-1], own[-1] - max_offset_us))
    costs = np.array([_offset_cost(t, pairing, o, reliability, span) for o in grid])
    zero = _offset_cost(t, pairing, 0.0, reliability, span)
    if not np.isfinite(costs).any() or not (np.isfinite(zero) and zero > 0):
        return 0.0, 0.0
    i = int(np.nanargmin(costs))
    best = grid[i]
    if 0 < i < len(grid) - 1 and np.all(np.isfinite(costs[i - 1:i + 2])):
        c0, c1, c2 = costs[i - 1:i + 2]
        curvature = c0 - 2 * c1 + c2
        if curvature > 0:
            best += 0.5 * (c0 - c2) / curvature * step
    gain = 1.0 - _offset_cost(t, pairing, best, reliability, span) / zero
    near = 8  # two frames, in quarter-frame steps
    clear = (near <= i < len(grid) - near and gain >= min_gain and
             min(costs[i - near], costs[i + near]) >= costs[i] * (1.0 + min_gain / 2))
    return (float(best) if clear else 0.0), float(gain)


def fit_skeleton_rig(takes, reference: int | None = None, model=None, inlier_threshold: float | None = None,
                     max_offset_ms: float = 200.0, min_offset_gain: float = 0.02, jointly: bool = True,
                     skip_failed: bool = False) -> RigCalibration:
    """Every sensor of one or more takes ({sensor id: SkeletonTrack} each: the same people, the
    sensors unmoved between takes) in the reference sensor's frame (default: the sensor in most
    takes, the lowest id among them), from the skeletons they saw at once, jointly:

    1. each sensor against the reference on their pooled simultaneous frames: RANSAC on the joints
       both track (`calibrate_from_skeletons`), then weighted least squares;
    2. per take, the sensor's time offset against the reference, sub-frame, within
       +-`max_offset_ms`, from the joints' trajectories (its frames interpolated at the reference's
       times shifted); kept at 0 unless the cost has a clear minimum at least `min_offset_gain`
       below no shift (a person standing still leaves it unobservable);
    3. weights: Tracked joints only, by reliability (torso over limbs, `RELIABILITY`), by distance
       from the sensors, and down-weighted by their residual (Cauchy, `ROBUST_SCALE_M`);
    4. with three sensors or more, each sensor refitted to the others' consensus (every other
       sensor's joints, shifted by its offset, in the reference frame): all views constrain all.

    The report gives per sensor the frames, correspondences, the offset per take (ms), the fit's
    RMS and the median distance of its Tracked joints from the reference's; and per joint the median
    residual over the sensors. A sensor that cannot be fitted raises ValueError naming it, or with
    `skip_failed` is left out of the poses with its reason in the report."""
    takes, reference = _pooled(takes, reference)
    model = model or _core.kinect_v2()
    n = next(iter(takes[0].values())).positions.shape[2]
    reliability = _reliability(model, n)
    sensors = sorted({s for t in takes for s in t} - {reference})
    # Per sensor, per take it shares with the reference: its pairing and its time offset (us).
    pairings = {s: {k: _Pairing(t[reference], t[s]) for k, t in enumerate(takes) if reference in t and s in t}
                for s in sensors}
    poses, offsets, gains, failed = {reference: _core.Transform()}, {}, {}, {}
    for s in list(sensors):
        try:
            t = _initial_pose(s, reference, pairings[s], inlier_threshold)
        except ValueError as exc:
            if not skip_failed:
                raise
            failed[s] = {"error": str(exc)}
            sensors.remove(s)
            continue
        poses[s], offsets[s], gains[s] = _fit_with_offsets(t, pairings[s], reliability, max_offset_ms * 1000.0,
                                                           min_offset_gain)
    if jointly and len(sensors) >= 2:
        _refit_to_consensus(poses, pairings, offsets, sensors, reliability)
    report, warnings = _report(reference, len(takes), sensors, poses, pairings, offsets, gains, failed, reliability,
                               model, n)
    covariance = {}
    for s in sensors:
        cov, parts = _uncertainty(poses[s], list(pairings[s].values()), list(offsets[s].values()), reliability)
        covariance[s] = cov
        expected_m = float(np.sqrt(np.trace(cov[3:, 3:])))
        expected_deg = float(np.degrees(np.sqrt(np.trace(cov[:3, :3]))))
        report["sensors"][str(s)].update(expected_error_m=expected_m, expected_error_deg=expected_deg,
                                         uncertainty=parts)
        if expected_m > CLOUDS_ADVISED_ABOVE_M:
            warnings.append(f"sensor {s}: its pose from skeletons is likely off by about {expected_m * 100:.1f} cm "
                            f"and {expected_deg:.1f} deg (above {CLOUDS_ADVISED_ABOVE_M * 100:.0f} cm): depth clouds "
                            "would fix it (mvmocap calibrate --skeletons ... --clouds ID=FILE ...)")
    return RigCalibration(reference, poses, report, warnings, covariance=covariance)


def _pooled(takes, reference: int | None) -> tuple[list[dict], int]:
    """The takes with two sensors or more, and the reference sensor (default: the one in most
    takes, the lowest id among them)."""
    takes = [dict(t) for t in takes if len(t) >= 2]
    if not takes:
        raise ValueError("skeletons: no take with two sensors or more")
    counts: dict[int, int] = {}
    for t in takes:
        for sensor in t:
            counts[sensor] = counts.get(sensor, 0) + 1
    reference = min(counts, key=lambda c: (-counts[c], c)) if reference is None else reference
    if reference not in counts:
        raise ValueError(f"skeletons: the reference sensor {reference} is in none of the takes")
    return takes, reference


def _initial_pose(sensor: int, reference: int, pairings: dict, inlier_threshold: float | None):
    """Step 1: RANSAC on the joints both track in the pooled simultaneous frames, no time offset."""
    if not pairings:
        raise ValueError(f"sensor {sensor} is never in a take with the reference sensor {reference}")
    frames = [(p.a, p.sa) + p.at(0.0) for p in pairings.values()]
    a, sa, b, sb = (np.concatenate([f[i] for f in frames]) for i in range(4))
    if not ((sa == 2) & (sb == 2)).any():
        raise ValueError(f"sensor {sensor} shares no simultaneous frames with a body with sensor {reference}")
    options = {} if inlier_threshold is None else {"inlier_threshold": inlier_threshold}
    return _core.calibrate_from_skeletons(np.nan_to_num(a), sa, np.nan_to_num(b), sb, **options)


def _fit_with_offsets(t, pairings: dict, reliability, max_offset_us: float, min_gain: float):
    """Steps 2 and 3: the offsets with the pose fixed, then the pose with the offsets fixed (a
    weighted robust fit), twice. Returns (pose, {take: offset us}, {take: the offset's gain})."""
    offsets = {k: 0.0 for k in pairings}
    gains = {k: 0.0 for k in pairings}
    for _ in range(2):
        for k, p in pairings.items():
            offsets[k], gains[k] = _best_offset(t, p, reliability, max_offset_us, min_gain)
        t = _refit(t, *_correspondences(list(pairings.values()), list(offsets.values()), reliability)[:3])
    return t, offsets, gains


def _refit_to_consensus(poses: dict, pairings: dict, offsets: dict, sensors: list, reliability, rounds: int = 2):
    """Step 4: each sensor refitted, in place in `poses`, to the weighted mean of every other view
    of its joints (the reference's and the other sensors', shifted by their offsets)."""
    for _ in range(rounds):
        for s in sensors:
            a_all, b_all, w_all = [], [], []
            for k, p in pairings[s].items():
                b, sb = p.at(offsets[s][k])
                views, weights = [p.a], [np.where(p.sa == 2, _distance_weight(p.a), 0.0)]
                for o in sensors:
                    if o != s and k in pairings[o]:
                        ob, osb = pairings[o][k].at(offsets[o][k])
                        views.append(poses[o].apply(ob.reshape(-1, 3)).reshape(ob.shape))
                        weights.append(np.where(osb == 2, _distance_weight(ob), 0.0))
                wsum = np.sum(weights, axis=0)
                target = np.einsum("kfn,kfnc->fnc", np.array(weights), np.array(views)) / \
                    np.where(wsum > 0, wsum, 1.0)[..., None]
                ok = (wsum > 0) & (sb == 2)
                a_all.append(target[ok])
                b_all.append(b[ok])
                w_all.append((reliability[None, :] * _distance_weight(b))[ok])
            poses[s] = _refit(poses[s], np.concatenate(a_all), np.concatenate(b_all), np.concatenate(w_all), 2)


def _report(reference: int, takes: int, sensors: list, poses: dict, pairings: dict, offsets: dict, gains: dict,
            failed: dict, reliability, model, n: int) -> tuple[dict, list[str]]:
    """The fit's report (per sensor, per joint) and its warnings."""
    names = model.joint_names if len(model.joint_names) == n else [str(j) for j in range(n)]
    report: dict = {"method": "skeletons", "reference": reference, "takes": takes,
                    "sensors": {str(s): why for s, why in failed.items()}}
    per_joint: list[list] = [[] for _ in range(n)]
    warnings = []
    for s in sensors:
        ps = list(pairings[s].values())
        a, b, w, joints = _correspondences(ps, list(offsets[s].values()), reliability)
        t = poses[s]
        d = np.linalg.norm(t.apply(b) - a, axis=-1)
        for j in range(n):
            per_joint[j] += d[joints == j].tolist()
        used = d < 2 * ROBUST_SCALE_M
        report["sensors"][str(s)] = {
            "frames": int(sum(len(p.times) for p in ps)), "takes": len(ps), "correspondences": int(len(d)),
            "used": int(used.sum()), "rms_m": float(t.rms),
            "median_distance_m": float(np.median(d)) if len(d) else float("nan"),
            "time_offset_ms": [round(o / 1000.0, 2) for o in offsets[s].values()],
            "time_offset_gain": [round(g, 4) for g in gains[s].values()]}
        if t.rms > MAX_SKELETON_RMS_M:
            warnings.append(f"sensor {s}: the residual ({t.rms * 100:.1f} cm) is larger than Kinect noise explains")
        if used.sum() < MIN_SKELETON_INLIER_FRACTION * len(d):
            warnings.append(f"sensor {s}: only {int(used.sum())} of {len(d)} correspondences agree")
    report["per_joint_median_mm"] = {names[j]: float(np.median(v) * 1000) for j, v in enumerate(per_joint) if v}
    return report, warnings
