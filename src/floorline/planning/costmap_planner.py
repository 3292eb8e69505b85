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
four named steps:

1. **pull**: any-angle shortcuts (string pulling) of the cell route: a shortcut is taken when it keeps
   the lethal clearance and meets no higher cost than the stretch of route it replaces, so the taut
   route stays in the A* route's passage and keeps its preference for open space;
2. **thin**: keep every ``waypoint_spacing_m`` of the pulled route (plus its ends);
3. **smooth**: a mean filter, except where a smoothed segment would come closer than the lethal radius
   (there the segment keeps its unsmoothed points, as the 1 m planner does);
4. **spline**: the reference line's cubic spline; if the spline itself cuts a corner into the lethal
   zone, the waypoints are densified and fitted again.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.mapping.costmap import LETHAL, MAX_NON_OBSTACLE, LayeredCostmap, inflation_cost
from floorline.planning.errors import PlanningError
from floorline.planning.global_path import mean_filter
from floorline.planning.reference_line import ReferenceLine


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
    """

    cost_weight: float = 3.0
    waypoint_spacing_m: float = 0.3
    smooth_window: int = 5
    goal_snap_m: float = 0.3
    route_margin_cells: float = 0.5


@dataclass(frozen=True, eq=False)
class CostmapPath:
    """A replanned route: ``cells_xy`` (K, 2) cell centres of the A* route, ``waypoints`` (M, 2) the
    smoothed waypoints, ``reference`` the splined line (all m, map frame), ``cost`` the A* cost."""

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


def _weights(costmap: LayeredCostmap, weight: float) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    clear = costmap.clearance_grid()
    cost = inflation_cost(clear, costmap.config)
    w = quantize_weights(
        1.0 + weight * np.minimum(cost, MAX_NON_OBSTACLE).astype(np.float64) / MAX_NON_OBSTACLE
    )
    w[cost == LETHAL] = np.inf
    return w, clear


def _segments_clear(costmap: LayeredCostmap, pts: NDArray[np.float64], lethal: float) -> NDArray[np.bool_]:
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
    costmap: LayeredCostmap,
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
            raise NoRouteError(f"the {what} {tuple(np.round(p, 3))} is off the costmap")
        return r, c

    sr, sc = cell(start, "robot")
    gr, gc = cell(goal, "goal")
    route = None
    margin = max(cfg.route_margin_cells, 0.0) * res
    tiers = ([lethal + margin] if margin > 0 else []) + [lethal]
    for k_tier, need in enumerate(tiers):
        last = k_tier == len(tiers) - 1
        w_t = w
        if not last:
            w_t = np.where(clear < need, np.float32(np.inf), w)
            # The goal's own neighbourhood keeps the lethal radius alone: a goal beside a wall is
            # not an obstacle to avoid, and snapping it would move the goal.
            kg = int(np.ceil(margin / res)) + 1
            near_goal = (slice(max(gr - kg, 0), gr + kg + 1), slice(max(gc - kg, 0), gc + kg + 1))
            w_t[near_goal] = w[near_goal]
        route = _search(w_t, (sr, sc), (gr, gc), need, res, cfg, goal, raise_on_goal=last)
        if route is not None:
            break
    if route is None:
        raise NoRouteError(
            f"no route from {tuple(np.round(start, 2))} to {tuple(np.round(goal, 2))} through cells "
            f"with at least {lethal:.2f} m clearance"
        )
    route = np.asarray(route, dtype=np.int64)
    cost = float(np.sum(w[route[:, 0], route[:, 1]]))
    cells_xy = costmap.cell_centers(route[:, 0], route[:, 1])
    cells_xy[0], cells_xy[-1] = start, goal
    del clear
    # The later steps keep the lethal radius itself: a shortcut may meet no higher cost than the
    # stretch it replaces, so it cannot cut back into a gap the stricter tier avoided.
    pulled = _pull_string(costmap, cells_xy, lethal)
    waypoints = _thin(_densify(pulled, cfg.waypoint_spacing_m), cfg.waypoint_spacing_m)
    smooth = _smooth_keeping_clear(costmap, waypoints, cfg.smooth_window, lethal)
    reference = _spline_keeping_clear(costmap, smooth, waypoints, lethal)
    return CostmapPath(cells_xy=cells_xy, waypoints=smooth, reference=reference, cost=cost)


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
                    f"the goal {tuple(np.round(goal, 3))} lies inside an obstacle's lethal zone"
                )
            return None
        j = int(np.argmin((fr + gw[0].start - gr) ** 2 + (fc + gw[1].start - gc) ** 2))
        gr, gc = int(fr[j] + gw[0].start), int(fc[j] + gw[1].start)
    route = pyastar2d.astar_path(w, (sr, sc), (gr, gc), allow_diagonal=True)
    if route is None or len(route) == 0:
        return None
    return np.asarray(route, dtype=np.int64)


def _segment_ok(costmap: LayeredCostmap, a: NDArray[np.float64], b: NDArray[np.float64], lethal: float,
                max_cost: float) -> bool:  # fmt: skip
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / (0.5 * costmap.resolution))) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    d = costmap.clearance(pts)
    if np.any(d < lethal):
        return False
    return bool(np.max(inflation_cost(d, costmap.config)) <= max_cost)


def _pull_string(costmap: LayeredCostmap, route: NDArray[np.float64], lethal: float,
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


def _thin(pts: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Every ``spacing`` m of arc length along ``pts`` (its end points kept)."""
    if len(pts) <= 2:
        return pts.copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if s[-1] <= spacing:
        return pts[[0, -1]].copy()
    idx = np.unique(np.searchsorted(s, np.arange(0.0, s[-1], spacing)))
    idx = np.unique(np.concatenate([idx, [len(pts) - 1]]))
    return pts[idx].copy()


def _smooth_keeping_clear(costmap: LayeredCostmap, pts: NDArray[np.float64], window: int,
                          lethal: float) -> NDArray[np.float64]:  # fmt: skip
    smooth = mean_filter(pts, window) if len(pts) > 2 else pts.copy()
    for _ in range(len(smooth)):
        bad = np.nonzero(~_segments_clear(costmap, smooth, lethal))[0]
        if len(bad) == 0:
            break
        for k in bad:
            smooth[k], smooth[k + 1] = pts[k], pts[k + 1]
    return smooth


def _spline_keeping_clear(costmap: LayeredCostmap, smooth: NDArray[np.float64], raw: NDArray[np.float64],
                          lethal: float) -> ReferenceLine:  # fmt: skip
    ref = ReferenceLine.from_waypoints(smooth)
    # The spline may swing past its waypoints: where it cuts into the lethal zone, fall back to
    # the unsmoothed waypoints, then to a densified polyline (a spline through close points hugs it).
    for pts in (raw, _densify(raw, 0.1)):
        if np.all(costmap.clearance(ref.xy[1:-1]) >= lethal) or len(ref.xy) < 3:
            return ref
        ref = ReferenceLine.from_waypoints(pts)
    return ref


def _densify(pts: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    out = [pts[0]]
    for a, b in itertools.pairwise(pts):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.extend(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.asarray(out)
