"""The whole rig refined by ICP on the sensors' depth clouds, from the skeleton fit as the initial
guess: every overlapping pair registered (PCL ICP), then one consistent set of poses from a pose
graph on SE(3) (`mvmocap.optimize_pose_graph`): the pairs weighted by their information, the
skeleton guess as a prior weighted by its own uncertainty, every sensor's floor the reference's.
The paper's second calibration step, for a whole rig at once."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .skeleton_rig import RigCalibration, _pose_difference

__all__ = ["CloudRefinement", "refine_rig_with_clouds", "rig_icp_options", "check_cloud", "veil_points",
           "weakest_translation", "CONVENTIONS", "MIN_OVERLAP",
           "MOVE_LIMIT_SIGMAS",
           "MIN_MOVE_LIMIT_M", "MIN_MOVE_LIMIT_DEG", "ICP_CORRELATION"]

#: A pair is registered when this fraction of the smaller cloud's occupied 10 cm cells, placed by
#: the guess, are also the other cloud's; a sensor whose best pair overlaps less is refused.
MIN_OVERLAP = 0.05
#: A refinement may move a sensor from its skeleton pose by this many times the guess's expected
#: error (its covariance), and at least the minimums below; further is refused.
MOVE_LIMIT_SIGMAS = 5.0
MIN_MOVE_LIMIT_M = 0.05
MIN_MOVE_LIMIT_DEG = 1.0
#: ICP's information is that of independent correspondences; neighbouring points of one surface
#: share their errors (the sensor's bias, a patch's noise), so it is divided by this (about the
#: points in a 5 cm patch at the 1 cm grid).
ICP_CORRELATION = 25.0
CELL_M = 0.10
CROP_CELL_M = 0.15
#: ICP's settings for a rig (`rig_icp_options`): a 1.5 cm grid (the source of each pair on a 2 cm
#: one: the target's density sets the accuracy, the source's the time), from 30 cm (the skeleton
#: guess is off by centimetres, not metres).
RIG_VOXEL_M = 0.015
RIG_SOURCE_VOXEL_M = 0.02
RIG_MAX_DISTANCE_M = 0.3
FLOOR_GRID_M = 0.03
#: Mixed pixels (flying pixels): a time-of-flight pixel that sees a foreground edge and the
#: background behind it reports a depth between the two, a veil of points along the view rays.
#: Such a point has, among its neighbouring rays, one nearer and one farther than itself by more
#: than a surface seen at VEIL_INCIDENCE_DEG from the ray would give (and at least VEIL_MIN_JUMP_M):
#: it is left out of ICP. The veils sit on the edges of the person and the furniture, which are
#: what pins a pair that shares only planes along the line where they meet; there they biased the
#: full circle's pairs by up to 2.5 cm along exactly that line (docs/benchmarks.md).
VEIL_INCIDENCE_DEG = 70.0
VEIL_MIN_JUMP_M = 0.03
FLOOR_ANGLE_SIGMA_RAD = np.radians(0.1)
FLOOR_OFFSET_SIGMA_M = 0.005


@dataclass
class CloudRefinement:
    """The rig after ICP: poses {sensor: T_reference_sensor}, per-sensor report and status."""

    reference: int
    poses: dict
    report: dict
    warnings: list = field(default_factory=list)
    methods: dict = field(default_factory=dict)  # sensor id -> the rig file's calibration record
    floors: dict = field(default_factory=dict)   # sensor id -> its floor (normal, offset) in its own frame


def _cells(points: np.ndarray, cell: float = CELL_M) -> np.ndarray:
    """The occupied cells of a cloud as sorted unique int64 keys."""
    k = np.floor(points / cell).astype(np.int64) + (1 << 20)
    return np.unique((k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2])


def rig_icp_options(**fields) -> "_core.IcpOptions":
    """The ICP settings `refine_rig_with_clouds` uses by default, with any field replaced."""
    return _core.IcpOptions(**{"voxel_size": RIG_VOXEL_M, "max_correspondence_distance": RIG_MAX_DISTANCE_M, **fields})


def _keys(points: np.ndarray, cell: float) -> np.ndarray:
    k = np.floor(points / cell).astype(np.int64) + (1 << 20)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


def _near(points: np.ndarray, other: np.ndarray, cell: float = CROP_CELL_M) -> np.ndarray:
    """A mask of `points` within about a cell of `other` (both in one frame): their cell or one of
    its 26 neighbours holds a point of `other`. ICP runs on what overlaps: searches from points far
    from the other cloud cost the most and find nothing."""
    occupied = np.unique(_keys(other, cell))
    keys = _keys(points, cell)
    mask = np.zeros(len(points), dtype=bool)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                mask |= np.isin(keys + ((dx << 42) + (dy << 21) + dz), occupied)
    return mask


def _overlap(a_cells: np.ndarray, b_cells: np.ndarray) -> float:
    """The fraction of the smaller set's cells also in the other."""
    if len(a_cells) == 0 or len(b_cells) == 0:
        return 0.0
    small, large = (a_cells, b_cells) if len(a_cells) <= len(b_cells) else (b_cells, a_cells)
    return float(np.isin(small, large, assume_unique=True).mean())


#: Each convention's y axis, and how a cloud is turned from one into the other (x and y negated).
CONVENTIONS = {"kinect": ("Kinect camera space (x left, y up)", 1.0), "optical": ("the optical convention (x right, "
                                                                               "y down)", -1.0)}


def check_cloud(points: np.ndarray, path: str, sensor: int, feet=None, convention: str = "kinect") -> tuple:
    """A sensor's cloud checked before use: not empty; in the axis convention of that sensor's
    skeletons (`convention`: "kinect", Kinect v2's camera space, y up; "optical", Azure Kinect's
    and Femto's depth camera, y down: `mvmocap-sensor --capture-cloud` writes that), which the
    floor tells (below the camera); with `feet` (M, 3) foot joints that sensor's skeletons saw, its
    floor under them. Returns the floor (normal, offset) in the sensor's frame. ValueError naming
    the file and what is wrong."""
    where = f"{path} (sensor {sensor}'s cloud)"
    name, up = CONVENTIONS[convention]
    other = "optical" if convention == "kinect" else "kinect"
    points = np.asarray(points, dtype=float)
    finite = points[np.all(np.isfinite(points), axis=1)] if len(points) else points
    if len(finite) < 1000:
        raise ValueError(f"{where}: {len(finite)} valid points (empty, or all NaN); a depth view has tens of thousands")
    floors = {}
    for sign in (up, -up):  # the floor below the camera in its skeletons' convention, and in the other one
        # Only the points 20 cm or more below the camera: the ceiling and table tops would crowd out a
        # floor that furniture mostly hides.
        below = finite[finite[:, 1] * sign < -0.2]
        try:
            below = _core.voxel_downsample(below, FLOOR_GRID_M)  # RANSAC's cost is points x iterations
            floors[sign] = _core.find_floor(below, up=np.array([0.0, sign, 0.0]))
        except (RuntimeError, ValueError):
            pass
    hint = (f"the cloud is in {CONVENTIONS[other][0]}, its skeletons in {name}: capture it in theirs "
            f"(mvmocap capture --convention {convention}) or negate its x and y")
    if up not in floors:
        raise ValueError(f"{where}: no floor below the camera in {name}, its skeletons' convention" +
                         (f": its floor lies at {'+' if up > 0 else '-'}y; {hint}" if -up in floors else
                          ": no horizontal plane holds 5 % of the points; the floor places the rig, capture with it "
                          "in view"))
    normal, offset, _ = floors[up]
    if feet is not None and len(feet):
        feet = np.asarray(feet, dtype=float)
        height = float(np.median(feet @ normal + offset))
        if abs(height) > 0.25:
            if -up in floors:  # the feet, turned into the other convention, on the floor found there?
                n2, d2, _ = floors[-up]
                if abs(float(np.median((feet * [-1.0, -1.0, 1.0]) @ n2 + d2))) < 0.15:
                    raise ValueError(f"{where}: its floor lies where the feet that sensor {sensor}'s skeletons saw "
                                     f"would be with x and y negated: {hint}")
            raise ValueError(f"{where}: its floor lies {height:+.2f} m from the feet that sensor {sensor}'s skeletons "
                             "saw: is it another sensor's cloud, or from another set-up?")
    return np.asarray(normal), float(offset)


def weakest_translation(information: np.ndarray) -> tuple[np.ndarray, float]:
    """Where a pair's registration is least sure: the unit direction (in the information's frame)
    along which its translation is pinned down least, the rotation marginalised out, and the
    standard deviation along it (m). Two sensors that share only the floor and one wall leave the
    line where those meet."""
    info = 0.5 * (np.asarray(information, dtype=float) + np.asarray(information, dtype=float).T)
    schur = info[3:, 3:] - info[3:, :3] @ np.linalg.pinv(info[:3, :3]) @ info[:3, 3:]
    values, vectors = np.linalg.eigh(0.5 * (schur + schur.T))
    return vectors[:, 0], float(1.0 / np.sqrt(max(values[0], 1e-300)))


def veil_points(points: np.ndarray) -> np.ndarray:
    """A mask of the mixed pixels (`VEIL_INCIDENCE_DEG`) of a depth view, (P, 3) in its camera's
    frame (z forward, metres; either axis convention). The view's rays are rebuilt from the points
    (x/z, y/z) on a grid of about one point a cell, so any thinned or unorganised cloud will do."""
    points = np.asarray(points, dtype=float)
    mask = np.zeros(len(points), dtype=bool)
    ahead = points[:, 2] > 1e-6
    if ahead.sum() < 100:
        return mask
    p = points[ahead]
    u, v = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    pitch = np.sqrt((np.ptp(u) * np.ptp(v)) / len(p))  # the rays' spacing (tan of the angle)
    r = np.linalg.norm(p, axis=1)
    iu = np.floor((u - u.min()) / pitch).astype(np.int64)
    iv = np.floor((v - v.min()) / pitch).astype(np.int64)
    width = int(iv.max()) + 3
    keys = (iu + 1) * width + (iv + 1)
    order = np.argsort(keys, kind="stable")
    cells, starts = np.unique(keys[order], return_index=True)
    nearest = np.minimum.reduceat(r[order], starts)
    farthest = np.maximum.reduceat(r[order], starts)
    near, far = np.full(len(p), np.inf), np.full(len(p), -np.inf)
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            k = keys + du * width + dv
            at = np.clip(np.searchsorted(cells, k), 0, len(cells) - 1)
            hit = cells[at] == k
            near = np.where(hit, np.minimum(near, nearest[at]), near)
            far = np.where(hit, np.maximum(far, farthest[at]), far)
    # Across two cells a surface at incidence a changes the range by about 2 r pitch tan(a).
    jump = np.maximum(2.0 * r * pitch * np.tan(np.radians(VEIL_INCIDENCE_DEG)), VEIL_MIN_JUMP_M)
    mask[np.flatnonzero(ahead)] = (r - near > jump) & (far - r > jump)
    return mask


def _angle_deg(t) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(t.rotation) - 1) / 2, -1, 1))))


def _wrong_sensor(cells: dict, poses: dict, clouds: dict, paths: dict) -> None:
    """ValueError when a sensor's cloud, placed at its own pose, barely agrees with the others (less
    than twice MIN_OVERLAP of its cells with all of them, less than MIN_OVERLAP with those of
    neither sensor) but clearly does at another sensor's pose (three times as much, at least twice
    MIN_OVERLAP, against the clouds of neither): the files swapped, or one sensor's view given for
    another. A heuristic: views of one room from one height look alike."""
    for s in clouds:
        others = [cells[o] for o in clouds if o != s]
        if not others:
            continue
        rest = np.unique(np.concatenate(others))
        own = _overlap(cells[s], rest)
        if own >= 2.0 * MIN_OVERLAP:  # it fits where it is: whatever fits better elsewhere is a similar view
            continue
        best = None
        for o in clouds:
            if o == s:
                continue
            moved = _cells(poses[o].apply(clouds[s]))
            rest_o = np.unique(np.concatenate([cells[x] for x in clouds if x not in (s, o)] or [np.zeros(0, np.int64)]))
            if len(rest_o) == 0:
                continue
            there = _overlap(moved, rest_o)
            here = _overlap(cells[s], rest_o)
            if here < MIN_OVERLAP and there > max(3.0 * here, 2.0 * MIN_OVERLAP) and (best is None or there > best[1]):
                best = (o, there, here)
        if best:
            o, there, here = best
            raise ValueError(f"{paths.get(s, s)} (sensor {s}'s cloud): it looks like sensor {o}'s view: placed at sensor "
                             f"{o}'s pose it agrees with the other clouds on {there:.0%} of its surface, at sensor "
                             f"{s}'s on {here:.0%} (all clouds: {own:.0%})")


def refine_rig_with_clouds(guess: RigCalibration, clouds: dict, paths: dict | None = None, feet: dict | None = None,
                           icp_options=None, min_overlap: float = MIN_OVERLAP, floor: bool = True,
                           conventions: dict | None = None) -> CloudRefinement:
    """The skeleton fit `guess` refined by ICP on `clouds` ({sensor id: (P, 3) points in that
    sensor's Kinect camera space, metres}; sensors without a cloud keep their skeleton pose):

    1. every cloud checked (`check_cloud`: points, axis convention, its floor under the feet of
       that sensor's skeletons when `feet` {sensor: (M, 3)} is given), its mixed pixels left out
       (`veil_points`), and placed by the guess; a cloud that fits clearly better at another
       sensor's pose is an error;
    2. every pair whose clouds overlap (`min_overlap` of the smaller one's 10 cm cells) registered
       by PCL ICP (`mvmocap.icp`; `icp_options`, default `rig_icp_options()`: point-to-plane on a
       2 cm grid from 30 cm) from the guess, each cloud cropped to what lies near the other;
    3. one pose graph over the sensors with clouds, the reference fixed: the pairs as edges
       (information from ICP's final matches / `ICP_CORRELATION`), the skeleton guess as each
       sensor's prior (the inverse of its covariance), with `floor` every sensor's floor the
       reference's (0.1 deg, 5 mm);
    4. a sensor moved further from its guess than `MOVE_LIMIT_SIGMAS` x its expected error (at
       least `MIN_MOVE_LIMIT_M` / `MIN_MOVE_LIMIT_DEG`), or whose best pair overlaps less than
       `min_overlap`, or whose pairs all failed, is refused: it keeps its skeleton pose, and the
       graph is solved again without it.

    `paths` ({sensor: file name}) names the files in errors; `conventions` ({sensor: "kinect" or
    "optical"}, default "kinect") each sensor's axis convention, its skeletons' and its cloud's.
    Returns a CloudRefinement whose report gives per sensor the overlap, fitness, RMSE, how far ICP
    moved it from the guess, the pose's standard deviation from the graph, and its status;
    ValueError for bad clouds."""
    paths = {s: str(p) for s, p in (paths or {}).items()}
    reference = guess.reference
    options = icp_options or rig_icp_options()
    unknown = sorted(set(clouds) - set(guess.poses))
    if unknown:
        raise ValueError(f"{paths.get(unknown[0], unknown[0])}: a cloud for sensor {unknown[0]}, which the skeletons "
                         f"do not have (their sensors: {', '.join(map(str, sorted(guess.poses)))})")
    if reference not in clouds:
        raise ValueError(f"--clouds: the reference sensor {reference}'s cloud is needed (the others are registered "
                         "against it and each other)")
    clouds = {s: np.asarray(c, dtype=float) for s, c in sorted(clouds.items())}
    floors = {s: check_cloud(c, paths.get(s, f"sensor {s}'s cloud"), s, (feet or {}).get(s),
                             (conventions or {}).get(s, "kinect")) for s, c in clouds.items()}
    clouds = {s: c[np.all(np.isfinite(c), axis=1)] for s, c in clouds.items()}
    veils = {s: veil_points(c) for s, c in clouds.items()}
    clouds = {s: c[~veils[s]] for s, c in clouds.items()}
    poses = dict(guess.poses)
    world = {s: poses[s].apply(c) for s, c in clouds.items()}
    cells = {s: _cells(w) for s, w in world.items()}
    _wrong_sensor(cells, poses, clouds, paths)

    report: dict = {"method": "skeletons+icp", "reference": reference, "pairs": [], "sensors": {}}
    warnings = list(guess.warnings)
    edges = []
    sensors = list(clouds)
    best_overlap = {s: 0.0 for s in sensors}
    for i, a in enumerate(sensors):
        for b in sensors[i + 1:]:
            overlap = _overlap(cells[a], cells[b])
            best_overlap[a], best_overlap[b] = max(best_overlap[a], overlap), max(best_overlap[b], overlap)
            pair = {"sensors": [a, b], "overlap": round(overlap, 3)}
            report["pairs"].append(pair)
            if overlap < min_overlap:
                pair["status"] = f"skipped: overlap {overlap:.0%} below {min_overlap:.0%}"
                continue
            init = poses[a].inverse() @ poses[b]
            source = clouds[b][_near(world[b], world[a])]
            if options.voxel_size > 0 and len(source) > 0:
                source = _core.voxel_downsample(source, max(options.voxel_size, RIG_SOURCE_VOXEL_M))
            target = clouds[a][_near(world[a], world[b])]
            try:
                r = _core.icp(source, target, init, options=options)
            except RuntimeError as exc:  # CalibrationError: no convergence, too little overlap, a large residual
                pair["status"] = f"refused: {exc}"
                continue
            information = np.asarray(r.information) / ICP_CORRELATION
            direction, sigma = weakest_translation(information)
            pair.update(status="registered", fitness=round(r.fitness, 4), rmse_m=r.rmse, iterations=r.iterations,
                        moved_m=float(np.linalg.norm(_pose_difference(r.T_target_source, init)[3:])),
                        moved_deg=_angle_deg(init.inverse() @ r.T_target_source),
                        weak_direction=[round(float(x), 3) for x in poses[a].rotation @ direction],
                        weak_sigma_m=round(sigma, 5))
            edges.append((a, b, r, information))

    refused: dict = {}
    for s in sensors:
        if s != reference and best_overlap[s] < min_overlap:
            refused[s] = f"its cloud overlaps the others' by {best_overlap[s]:.0%} at most ({min_overlap:.0%} needed)"
        elif s != reference and not any(s in (a, b) for a, b, _, _ in edges):
            refused[s] = "ICP refused every pair it is in (see the pairs)"
    solved, graph = _solve(reference, sensors, refused, poses, guess.covariance, edges, floors if floor else None)
    while True:  # refuse the worst mover beyond its limit, then solve again without it
        worst, worst_ratio, why = None, 1.0, ""
        for s, t in solved.items():
            if s == reference:
                continue
            moved_m, moved_deg = _moves(t, poses[s])
            limit_m, limit_deg = _limits(guess, s)
            ratio = max(moved_m / limit_m, moved_deg / limit_deg)
            if ratio > worst_ratio:
                worst, worst_ratio = s, ratio
                why = (f"ICP moved it {moved_m * 100:.1f} cm and {moved_deg:.2f} deg from its skeleton pose, beyond "
                       f"what the skeleton fit's uncertainty allows ({limit_m * 100:.1f} cm, {limit_deg:.2f} deg): "
                       "check its cloud and that the sensor did not move between the skeletons and the cloud")
        if worst is None:
            break
        refused[worst] = why
        solved, graph = _solve(reference, sensors, refused, poses, guess.covariance, edges, floors if floor else None)

    methods, out = {}, dict(poses)
    for s in sorted(guess.poses):
        row: dict = {}
        if s in clouds:
            mine = [p for p in report["pairs"] if s in p["sensors"]]
            fits = [p for p in mine if p.get("status") == "registered"]
            row.update(overlap=round(best_overlap[s], 3),
                       fitness=round(float(np.mean([p["fitness"] for p in fits])), 4) if fits else None,
                       rmse_m=float(np.sqrt(np.mean([p["rmse_m"] ** 2 for p in fits]))) if fits else None,
                       pairs=len(fits), floor_height_m=round(floors[s][1], 4), veil_points=int(veils[s].sum()))
        if s == reference:
            row["status"] = "reference"
            methods[s] = {"method": "reference"}
        elif s in solved:
            out[s] = solved[s]
            moved_m, moved_deg = _moves(solved[s], poses[s])
            sigma = graph["sigma"][s]
            row.update(status="refined", moved_m=moved_m, moved_deg=moved_deg, sigma_m=sigma[0], sigma_deg=sigma[1])
            methods[s] = {"method": "skeletons+icp", "pairs": row["pairs"],
                          "fitness": row["fitness"], "rmse_m": row["rmse_m"], "overlap": row["overlap"],
                          "moved_m": round(moved_m, 4), "moved_deg": round(moved_deg, 3),
                          "sigma_m": round(sigma[0], 5), "sigma_deg": round(sigma[1], 4), "floor": bool(floor)}
        else:
            why = refused.get(s, "no cloud given")
            row.update(status="skeletons only", reason=why)
            if s in clouds:
                warnings.append(f"sensor {s}: ICP refused, it keeps its skeleton pose: {why}")
            expected = guess.report["sensors"].get(str(s), {}).get("expected_error_m")
            methods[s] = {"method": "skeletons", "icp": "refused: " + why if s in clouds else "no cloud",
                          **({"expected_error_m": round(expected, 4)} if expected is not None else {})}
        report["sensors"][str(s)] = row
    if graph:
        report["graph"] = {k: graph[k] for k in ("initial_cost", "final_cost", "iterations")}
    return CloudRefinement(reference, out, report, warnings, methods, floors)


def _moves(t, guess) -> tuple[float, float]:
    d = _pose_difference(t, guess)
    return float(np.linalg.norm(t.translation - guess.translation)), float(np.degrees(np.linalg.norm(d[:3])))


def _limits(guess: RigCalibration, sensor: int) -> tuple[float, float]:
    row = guess.report["sensors"].get(str(sensor), {})
    m = row.get("expected_error_m", MIN_MOVE_LIMIT_M)
    deg = row.get("expected_error_deg", MIN_MOVE_LIMIT_DEG)
    return max(MOVE_LIMIT_SIGMAS * m, MIN_MOVE_LIMIT_M), max(MOVE_LIMIT_SIGMAS * deg, MIN_MOVE_LIMIT_DEG)


def _solve(reference, sensors, refused, poses, covariance, edges, floors):
    """The pose graph over the sensors with clouds not refused: ({sensor: T_reference_sensor},
    {"sigma": {sensor: (m, deg)}, costs...}); empty when only the reference is left."""
    nodes = [s for s in sensors if s not in refused]
    if len(nodes) < 2:
        return {}, {}
    index = {s: k for k, s in enumerate(nodes)}
    graph_edges = [(index[a], index[b], r.T_target_source, info) for a, b, r, info in edges
                   if a in index and b in index]
    priors = []
    for s in nodes:
        if s == reference:
            continue
        cov = covariance.get(s)
        if cov is None:  # no uncertainty known: a weak prior (10 cm, 3 deg)
            cov = np.diag([np.radians(3.0) ** 2] * 3 + [0.1**2] * 3)
        priors.append((index[s], poses[s], np.linalg.inv(np.asarray(cov))))
    planes = []
    if floors is not None:
        world_floor = floors[reference]  # the reference's frame is the world
        planes = [(index[s], floors[s], world_floor, FLOOR_ANGLE_SIGMA_RAD, FLOOR_OFFSET_SIGMA_M)
                  for s in nodes if s != reference]
    r = _core.optimize_pose_graph([poses[s] for s in nodes], [index[reference]], graph_edges, priors, planes)
    sigma = {s: (float(np.sqrt(np.trace(r["covariance"][index[s]][3:, 3:]))),
                 float(np.degrees(np.sqrt(np.trace(r["covariance"][index[s]][:3, :3]))))) for s in nodes}
    return ({s: r["poses"][index[s]] for s in nodes if s != reference},
            {"sigma": sigma, "initial_cost": r["initial_cost"], "final_cost": r["final_cost"],
             "iterations": r["iterations"]})
