"""Global replanning on the layered costmap (DESIGN §8): cost-aware A* on the fine grid.

The paper's A* on the 1 m prior grid gives the first reference. Once the robot has seen what the floor
plan lacks, a replan searches the costmap's master grid (0.05 m): the cell cost is

    w(c) = 1 + cost_weight · cost(c) / 252          (cost: Nav2's inflation cost, 0..252)
    w(c) = ∞                                          (lethal: clearance < robot radius + margin)

so a route prefers wide passages but takes a narrow one when that is the only way, and never one the
local planner will refuse (both treat ``clearance < lethal radius`` as a collision).

**Two tiers.** A* tests clearance at cell centres; the local planner's DP tests it at samples every
5 cm across the reference, read from the same field by bilinear interpolation, so a sample may lie
half a cell from the nearest route cell, and the clearance falls by up to 1 m per metre of offset. A
gap whose best cells keep exactly the lethal radius is open to A* and shut to the DP: in a train-split
field (field-train-10960, `oracle`) the robot replanned through such a gap 60 times in 80 s, each
route refused. So the search first treats cells with less than ``lethal + route_margin_cells · res``
as lethal, and falls back to the lethal radius alone only when that finds no route: a narrow gap that
is the only way is still tried. The search is
pyastar2d's compiled A* (8-connected; every w ≥ 1 keeps its heuristic admissible), not a new
hand-written one. pyastar2d charges a diagonal step like a straight one (Chebyshev length), so its
cell routes zig-zag; the first step below pulls them taut. The cell route becomes a reference line in
named steps:

1. **pull**: any-angle shortcuts (string pulling) of the cell route: a shortcut is taken when it keeps
   the lethal clearance and meets no higher cost than the stretch of route it replaces, so the taut
   route stays in the A* route's passage and keeps its preference for open space;
2. **nudge** (``check_route``: ``lidar`` and ``oracle``, round 23): the pulled route, every half
   cell, is checked against the lethal radius the way the DP checks its samples (bilinear, between
   cell centres). A diagonal step between two cells that each keep the radius can cross a corner
   that does not (office-train-12012, ``oracle``: 0.243 m against 0.25 m). Each point short of it
   moves sideways, along the route's normal, to the nearest offset within 0.15 m that has the room,
   its neighbours bending with it (the DP's own question, asked at 5 mm steps);
3. **check** (``check_route``): a point that no offset clears marks a gap narrower than the lethal
   radius along any line: that gap is shut and the tier searches again (``gap_retries`` times), so
   a route handed to the local planner is one it can drive at l = 0 (issue 10 item 3: before this, on
   office-train-12012 the robot stood blocked from 27 s to the end of a 60 s run while the
   replanner handed over the same refused route 26 times);
4. **thin**: keep every ``waypoint_spacing_m`` of the route (plus its ends), and every point where
   a chord between kept points would cut into the lethal zone;
5. **smooth**: a mean filter, except where a smoothed segment would come closer than the lethal radius
   (there the segment keeps its unsmoothed points, as the 1 m planner does);
6. **spline**: the reference line's cubic spline, checked every 5 cm; where it cuts into the lethal
   zone, the spline through the unsmoothed waypoints, then through the whole nudged route (without
   ``check_route``: through the waypoints every 0.1 m), the last taken as it is.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.mapping.costmap import LETHAL, MAX_NON_OBSTACLE, CostmapConfig, inflation_cost
from floorline.planning.errors import PlanningError
from floorline.planning.global_path import mean_filter
from floorline.planning.reference_line import ReferenceLine


class CostGrid(Protocol):
    """What the replanner reads of a costmap (:class:`floorline.mapping.costmap.LayeredCostmap`):
    the master grid's resolution (m) and clearance field (m, cell-centred, bilinear between
    centres), its cells and the inflation settings."""

    resolution: float
    config: CostmapConfig

    def clearance(self, xy: ArrayLike) -> NDArray[np.float64]: ...
    def clearance_grid(self) -> NDArray[np.float32]: ...
    def cell_of(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]: ...
    def cell_centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class CostmapPlannerConfig:
    """Parameters of the costmap replanner.

    Attributes:
        cost_weight: weight of the inflation cost against path length (dimensionless; 0 = shortest).
        waypoint_spacing_m: spacing of the thinned waypoints (m).
        smooth_window: mean-filter window (odd, waypoints).
        goal_snap_m: a goal inside the lethal zone moves to the nearest free cell within this (m).
        route_margin_cells: the search first asks every cell of the route for this many cells of
            clearance beyond the lethal radius, and only when no such route exists takes one that
            merely keeps the lethal radius (module docstring, "two tiers"). 0: one tier. The
            episode runner takes each sensor's value (``Perception.route_margin_cells``: one tier
            for the camera segmenters, chosen on train-split worlds in round 16).
        check_route: steps 2 and 3 (nudge and check, module docstring) and the whole nudged route
            as the spline's last fall-back. Off here; the episode runner takes each sensor's
            (``Perception.check_route``): on for ``lidar`` and ``oracle`` since round 23 (two paired
            train-split runs, 64 worlds: won 1, lost 1, collisions 9 → 9; a tie adopts it by the
            rule written first), off for the camera segmenters, which were not measured with it.
        gap_retries: how many times a tier shuts a gap its route's line cannot pass at the lethal
            radius and searches again (module docstring, "the check"), before the next tier.
    """

    cost_weight: float = 3.0
    waypoint_spacing_m: float = 0.3
    smooth_window: int = 5
    goal_snap_m: float = 0.3
    route_margin_cells: float = 0.5
    check_route: bool = False
    gap_retries: int = 2


@dataclass(frozen=True, eq=False)
class CostmapPath:
    """A replanned route: ``cells_xy`` (K, 2) cell centres of the A* route, ``waypoints`` (M, 2) the
    smoothed waypoints, ``reference`` the splined line (all m, map frame), ``cost`` the A* cost (the
    sum of the weights the search used)."""

    cells_xy: NDArray[np.float64]
    waypoints: NDArray[np.float64]
    reference: ReferenceLine
    cost: float


class NoRouteError(PlanningError):
    """No route through non-lethal costmap cells joins the robot and the goal."""


#: Step weights are rounded to multiples of 1/WEIGHT_QUANTUM. pyastar2d sums them in float32 and
#: stores each node's path length when it is pushed; a rounding error that lets a node be reached
#: more cheaply *after* it was expanded leaves those lengths out of step with the predecessor chain,
#: and the chain walk then reads past the start (a segfault, reproduced on random 400×400 grids).
#: Multiples of 1/64 no larger than ~4 add exactly in float32 up to a cost of 2^24/64 = 262,144, far
#: beyond any route, so every comparison is exact and the Chebyshev heuristic stays consistent.
WEIGHT_QUANTUM = 64.0


def quantize_weights(w: NDArray[np.floating]) -> NDArray[np.float32]:
    """Round finite step weights (≥ 1) to multiples of ``1 / WEIGHT_QUANTUM``; ∞ stays ∞ (lethal)."""
    q = np.asarray(w, dtype=np.float64)
    q = np.where(np.isfinite(q), np.round(q * WEIGHT_QUANTUM) / WEIGHT_QUANTUM, q)
    return q.astype(np.float32)


def _weights(costmap: CostGrid, weight: float) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    clear = costmap.clearance_grid()
    cost = inflation_cost(clear, costmap.config)
    w = quantize_weights(
        1.0 + weight * np.minimum(cost, MAX_NON_OBSTACLE).astype(np.float64) / MAX_NON_OBSTACLE
    )
    w[cost == LETHAL] = np.inf
    return w, clear


def _segments_clear(costmap: CostGrid, pts: NDArray[np.float64], lethal: float) -> NDArray[np.bool_]:
    """Per segment of the polyline ``pts``: does it keep ``lethal`` clearance (sampled every half cell)?"""
    step = 0.5 * costmap.resolution
    ok = np.ones(max(len(pts) - 1, 0), dtype=bool)
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        u = np.linspace(0.0, 1.0, n)[:, None]
        ok[k] = bool(np.all(costmap.clearance(a + u * (b - a)) >= lethal))
    return ok


def plan_on_costmap(
    costmap: CostGrid,
    start_xy: ArrayLike,
    goal_xy: ArrayLike,
    config: CostmapPlannerConfig | None = None,
) -> CostmapPath:
    """Cost-aware A* from ``start_xy`` to ``goal_xy`` (m, map frame) on the costmap (module docstring).

    Raises :class:`NoRouteError` when no route exists (the navigator then runs its recovery).
    """
    cfg = config if config is not None else CostmapPlannerConfig()
    start = np.asarray(start_xy, dtype=float).reshape(2)
    goal = np.asarray(goal_xy, dtype=float).reshape(2)
    w, clear = _weights(costmap, cfg.cost_weight)
    ny, nx = w.shape
    lethal = costmap.config.lethal_radius_m
    res = costmap.resolution

    def cell(p: NDArray[np.float64], what: str) -> tuple[int, int]:
        r, c = (int(v[0]) for v in costmap.cell_of(p))
        if not (0 <= r < ny and 0 <= c < nx):
            raise NoRouteError(f"the {what} {tuple(np.round(p, 3).tolist())} is off the costmap")
        return r, c

    sr, sc = cell(start, "robot")
    gr, gc = cell(goal, "goal")
    margin = max(cfg.route_margin_cells, 0.0) * res
    tiers = ([lethal + margin] if margin > 0 else []) + [lethal]
    found: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float] | None = None
    narrow: NDArray[np.float64] = np.empty((0, 2))
    for k_tier, need in enumerate(tiers):
        last = k_tier == len(tiers) - 1
        w_t = w.copy()
        if not last:
            w_t[clear < need] = np.inf
            # The goal's own neighbourhood keeps the lethal radius alone: a goal beside a wall is
            # not an obstacle to avoid, and snapping it would move the goal.
            kg = int(np.ceil(margin / res)) + 1
            near_goal = (slice(max(gr - kg, 0), gr + kg + 1), slice(max(gc - kg, 0), gc + kg + 1))
            w_t[near_goal] = w[near_goal]
        for _ in range(cfg.gap_retries + 1):
            w_s = w_t.copy()  # the search lets the robot leave its own disc in these weights
            route = _search(w_s, (sr, sc), (gr, gc), need, res, cfg, goal, raise_on_goal=last)
            if route is None:
                break
            cells_xy = costmap.cell_centers(route[:, 0], route[:, 1])
            cells_xy[0], cells_xy[-1] = start, goal
            line, narrow = _route_line(
                costmap, cells_xy, start, goal, lethal, cfg.waypoint_spacing_m, cfg.check_route
            )
            if len(narrow) == 0:
                found = (cells_xy, *line, float(np.sum(w_s[route[:, 0], route[:, 1]])))
                break
            # Step 3 (check): the route's best line through some gap still dips below the lethal
            # radius (its cells keep it at their centres only): shut that gap and search again.
            rr, cc = costmap.cell_of(narrow)
            for dr, dc in itertools.product((-1, 0, 1), repeat=2):
                r_, c_ = np.clip(rr + dr, 0, ny - 1), np.clip(cc + dc, 0, nx - 1)
                w_t[r_, c_] = np.inf
        if found is not None:
            break
    if found is None:
        where = ""
        if len(narrow):
            near = tuple(np.round(narrow[0], 2).tolist())
            where = f"; the last gap tried, near {near}, is too narrow for that along any line"
        raise NoRouteError(
            f"no route from {tuple(np.round(start, 2).tolist())} to {tuple(np.round(goal, 2).tolist())} through cells "
            f"with at least {lethal:.2f} m clearance{where}"
        )
    cells_xy, dense, waypoints, cost = found
    del clear
    smooth = _smooth_keeping_clear(costmap, waypoints, cfg.smooth_window, lethal)
    reference = _spline_keeping_clear(costmap, smooth, waypoints, dense, lethal)
    return CostmapPath(cells_xy=cells_xy, waypoints=smooth, reference=reference, cost=cost)


def _route_line(costmap: CostGrid, cells_xy: NDArray[np.float64], start: NDArray[np.float64],
                goal: NDArray[np.float64], lethal: float, spacing_m: float, check: bool,
                ) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:  # fmt: skip
    """Steps 1, 2 and 4 for a cell route (``cells_xy``, its ends at start and goal): ((the pulled
    and nudged route every half cell, its
    thinned waypoints), the points (P, 2) that still fall short of the lethal radius, for step 3)."""
    res = costmap.resolution
    # The later steps keep the lethal radius itself: a shortcut may meet no higher cost than the
    # stretch it replaces, so it cannot cut back into a gap the stricter tier avoided.
    pulled = _pull_string(costmap, cells_xy, lethal)
    if not check:
        # Before round 23: the thinned waypoints, and a spline through them every 0.1 m at last.
        waypoints = _thin(_densify(pulled, spacing_m), spacing_m)
        return (_densify(waypoints, 0.1), waypoints), np.empty((0, 2))
    dense = _densify(pulled, 0.5 * res)
    nudged, short = _nudge_clear(costmap, dense, lethal, lethal + 0.1 * res)
    if nudged is dense:
        # Nothing to nudge: the waypoints every ``spacing_m`` of the pulled route, as before round 23.
        waypoints = _thin(_densify(pulled, spacing_m), spacing_m)
    else:
        waypoints = _thin_keeping_clear(costmap, nudged, spacing_m, lethal)
    # The robot may stand inside the lethal zone (A* lets it leave its own disc), and a goal beside
    # an obstacle may lie in it: points that near either end are not the route's fault.
    k = (np.ceil(lethal / res) + 1) * res
    for end in (start, goal):
        if float(costmap.clearance(end[None])[0]) < lethal:
            short &= np.hypot(*(nudged - end).T) > k
    return (nudged, waypoints), nudged[short]


def _nudge_clear(costmap: CostGrid, pts: NDArray[np.float64], need: float, target: float,
                 reach_m: float = 0.15, step_m: float = 0.005, passes: int = 4, spread_m: float = 0.2,
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:  # fmt: skip
    """Step 2: move each point of the dense polyline ``pts`` (its ends fixed) whose clearance falls
    short of ``need`` (m) sideways, along the route's normal, to the nearest offset within
    ``reach_m`` that reaches ``target`` (a little more than ``need``, so the spline through the
    points keeps ``need``; else to the offset of most clearance), then blend the offsets over the
    neighbouring points (a triangle ``spread_m`` wide each side, each moved point keeping its own
    shift), a few passes. This is the DP's own question (is there a lateral offset with room?) asked
    at 5 mm steps before the route is handed over. Returns the points (``pts`` itself when none
    falls short) and which still fall short of ``need``."""
    n = len(pts)
    if n < 3:
        return pts, np.zeros(n, dtype=bool)
    first_short = costmap.clearance(pts) < need
    first_short[[0, -1]] = False
    if not first_short.any():
        return pts, np.zeros(n, dtype=bool)
    out = pts.copy()
    offsets = np.arange(-reach_m, reach_m + 0.5 * step_m, step_m)
    order = np.argsort(np.abs(offsets), kind="stable")
    spacing = float(np.median(np.hypot(*np.diff(pts, axis=0).T)))
    h = max(1, round(spread_m / max(spacing, 1e-6)))
    tri = 1.0 - np.abs(np.arange(-h, h + 1)) / (h + 1)
    for k_pass in range(passes):
        c = costmap.clearance(out)
        bad = first_short if k_pass == 0 else c < need
        bad[[0, -1]] = False
        if not np.any(bad):
            break
        t = np.gradient(out, axis=0)
        t /= np.maximum(np.hypot(*t.T), 1e-12)[:, None]
        normal = np.column_stack([-t[:, 1], t[:, 0]])
        ib = np.nonzero(bad)[0]
        cand = out[ib, None, :] + offsets[None, :, None] * normal[ib, None, :]
        cc = costmap.clearance(cand.reshape(-1, 2)).reshape(len(ib), len(offsets))
        ok = cc[:, order] >= target
        first = np.where(ok.any(axis=1), order[np.argmax(ok, axis=1)], np.argmax(cc, axis=1))
        shift = np.zeros(n)
        shift[ib] = offsets[first]
        # Neighbours move with a point so the line bends instead of kinking; each moved point keeps
        # at least its own shift (a blend must not undo it).
        blend = np.convolve(shift, tri, mode="same")
        blend = np.clip(blend, -np.abs(shift).max(), np.abs(shift).max())
        blend[ib] = shift[ib]
        blend[[0, -1]] = 0.0
        moved = out + blend[:, None] * normal
        # A neighbour that had the room and would lose it keeps its place (a one-cell passage has
        # no room to bend in: the turn of an L-shaped one must not pull the line off its cells).
        lost = (costmap.clearance(moved) < need) & ~bad
        moved[lost] = out[lost]
        out = moved
    return out, costmap.clearance(out) < need


def _search(w: NDArray[np.float32], start_rc: tuple[int, int], goal_rc: tuple[int, int], lethal: float,
            res: float, cfg: CostmapPlannerConfig, goal: NDArray[np.float64],
            raise_on_goal: bool) -> NDArray[np.int64] | None:  # fmt: skip
    """pyastar2d's A* on the weights ``w`` (∞: lethal for this tier; changed in place), or None
    without a route. The robot may leave its own lethal disc; a goal inside the lethal zone snaps to a free cell near it
    (else :class:`NoRouteError` on the last tier, None on a stricter one)."""
    import pyastar2d

    ny, nx = w.shape
    sr, sc = start_rc
    gr, gc = goal_rc
    # The robot may stand inside the lethal zone of something it has just seen: let it leave the disc
    # around itself at a high (finite) cost rather than finding no route at all.
    rr, cc = np.ogrid[:ny, :nx]
    k = int(np.ceil(lethal / res)) + 1
    win = (slice(max(sr - k, 0), min(sr + k + 1, ny)), slice(max(sc - k, 0), min(sc + k + 1, nx)))
    disc = (rr[win[0]] - sr) ** 2 + (cc[:, win[1]] - sc) ** 2 <= k * k
    sub = w[win]
    sub[disc & ~np.isfinite(sub)] = quantize_weights(np.array(1.0 + cfg.cost_weight * 2.0))
    if not np.isfinite(w[gr, gc]):
        kg = int(np.ceil(cfg.goal_snap_m / res))
        gw = (slice(max(gr - kg, 0), min(gr + kg + 1, ny)), slice(max(gc - kg, 0), min(gc + kg + 1, nx)))
        fr, fc = np.nonzero(np.isfinite(w[gw]))
        if len(fr) == 0:
            if raise_on_goal:
                raise NoRouteError(
                    f"the goal {tuple(np.round(goal, 3).tolist())} lies inside an obstacle's lethal zone"
                )
            return None
        j = int(np.argmin((fr + gw[0].start - gr) ** 2 + (fc + gw[1].start - gc) ** 2))
        gr, gc = int(fr[j] + gw[0].start), int(fc[j] + gw[1].start)
    route = pyastar2d.astar_path(w, (sr, sc), (gr, gc), allow_diagonal=True)
    if route is None or len(route) == 0:
        return None
    return np.asarray(route, dtype=np.int64)


def _segment_ok(costmap: CostGrid, a: NDArray[np.float64], b: NDArray[np.float64], lethal: float,
                max_cost: float) -> bool:  # fmt: skip
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / (0.5 * costmap.resolution))) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    d = costmap.clearance(pts)
    if np.any(d < lethal):
        return False
    return bool(np.max(inflation_cost(d, costmap.config)) <= max_cost)


def _pull_string(costmap: CostGrid, route: NDArray[np.float64], lethal: float,
                 stride: int = 3, max_len_m: float = 4.0) -> NDArray[np.float64]:  # fmt: skip
    """Greedy line-of-sight shortcuts of a cell route (see the module docstring, step 1)."""
    if len(route) <= 2:
        return route.copy()
    cost = inflation_cost(costmap.clearance(route), costmap.config).astype(float)
    out = [route[0]]
    i, n = 0, len(route)
    while i < n - 1:
        best = i + 1
        j = min(i + stride, n - 1)
        while True:
            if np.hypot(*(route[j] - route[i])) > max_len_m:
                break
            if _segment_ok(costmap, route[i], route[j], lethal, float(cost[i : j + 1].max()) + 1.0):
                best = j
            else:
                break
            if j == n - 1:
                break
            j = min(j + stride, n - 1)
        out.append(route[best])
        i = best
    return np.asarray(out)


def _thin_index(pts: NDArray[np.float64], spacing: float) -> NDArray[np.int64]:
    """Indices of the points of ``pts`` every ``spacing`` m of arc length (its end points kept)."""
    n = len(pts)
    if n <= 2:
        return np.arange(n)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if s[-1] <= spacing:
        return np.array([0, n - 1])
    idx = np.unique(np.searchsorted(s, np.arange(0.0, s[-1], spacing)))
    return np.unique(np.concatenate([idx, [n - 1]]))


def _thin(pts: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Every ``spacing`` m of arc length along ``pts`` (its end points kept)."""
    return pts[_thin_index(pts, spacing)].copy()


def _thin_keeping_clear(costmap: CostGrid, dense: NDArray[np.float64], spacing: float,
                        lethal: float) -> NDArray[np.float64]:  # fmt: skip
    """Every ``spacing`` m of the densified pulled route ``dense``, except that where a chord between two
    kept points would cut into the lethal zone (across a corner of the pulled route), the dense
    points between them stay: the pulled route's own segments keep the lethal clearance, the chords
    of its thinned points need not (office-train-12012: a chord 3 cm inside it, so every spline
    through the thinned points cut the gap's edge and the local planner refused the route)."""
    idx = _thin_index(dense, spacing)
    bad = np.nonzero(~_segments_clear(costmap, dense[idx], lethal))[0]
    if len(bad) == 0:
        return dense[idx].copy()
    keep = [idx] + [np.arange(idx[k], idx[k + 1] + 1) for k in bad]
    return dense[np.unique(np.concatenate(keep))].copy()


def _smooth_keeping_clear(costmap: CostGrid, pts: NDArray[np.float64], window: int,
                          lethal: float) -> NDArray[np.float64]:  # fmt: skip
    smooth = mean_filter(pts, window) if len(pts) > 2 else pts.copy()
    for _ in range(len(smooth)):
        bad = np.nonzero(~_segments_clear(costmap, smooth, lethal))[0]
        if len(bad) == 0:
            break
        for k in bad:
            smooth[k], smooth[k + 1] = pts[k], pts[k + 1]
    return smooth


def _spline_keeping_clear(costmap: CostGrid, smooth: NDArray[np.float64], raw: NDArray[np.float64],
                          dense: NDArray[np.float64], lethal: float) -> ReferenceLine:  # fmt: skip
    """The reference line through ``smooth``, unless the spline (sampled every 5 cm) cuts into the
    lethal zone; then through the unsmoothed waypoints ``raw``, then through ``dense`` (with the
    route check, the nudged route every half cell: a spline through close points hugs the polyline,
    whose segments keep the lethal clearance; without it, the waypoints every 0.1 m), the last
    taken as it is."""
    ref = ReferenceLine.from_waypoints(smooth)
    for pts in (raw, dense):
        if len(ref.xy) < 3 or np.all(costmap.clearance(ref.xy[1:-1]) >= lethal):
            return ref
        ref = ReferenceLine.from_waypoints(pts)
    return ref


def _densify(pts: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    out = [pts[0]]
    for a, b in itertools.pairwise(pts):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.extend(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.asarray(out)
