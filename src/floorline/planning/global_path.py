"""Global path on the coarse planning grid: A* and a mean filter (DESIGN §5.5 "Global", paper Sec. IV-D-1).

A* runs on the graph of a :class:`~floorline.mapping.prior_map.PlanningGrid` (8-connected, no corner
cutting; nodes are the free components of the 1 m cells, edge lengths the distances between their
representative points, so the Euclidean heuristic is admissible and consistent and the path is
optimal on that graph). The route is ``start, representatives of the inner nodes, goal``; the mean
filter averages each waypoint with its neighbours over a window that shrinks symmetrically at the
ends, so the first and last points stay exactly the start and the goal.

Start and goal: off the grid → :class:`OffMapError`; inside a wall, obstacle or unknown fine cell →
:class:`InWallError`; in free space but within the robot radius of a wall (the inflated margin), the
point is **snapped** to the nearest fine cell where the robot's centre may be, provided that is at
most ``max_snap_m`` away (else :class:`InWallError`); the path still begins at the given start.
No route → :class:`UnreachableGoalError`. All are ``PlanningError`` and ``InputError``.

Door repair: the representatives of two neighbouring nodes are joined by a straight line, which near
a door inside a cell can cut a wall's end. Every such segment is checked on the fine grid (every
sample must lie where the robot's centre may be) and, where it fails, replaced by the shortest fine-
grid path through the two nodes' regions, simplified by line of sight. The mean filter then moves a
point only where the smoothed polyline stays clear; elsewhere the repaired point is kept.

The cubic-spline reference line over these points is ``planning.reference_line``.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.mapping.prior_map import PlanningGrid
from floorline.planning.errors import InWallError, OffMapError, PlanningInputError, UnreachableGoalError

DEFAULT_WINDOW = 3


@dataclass(frozen=True)
class GlobalPath:
    """A global route in the map frame (m).

    Attributes:
        astar_xy: (N, 2) start, the A* node representatives, goal.
        smoothed_xy: (N, 2) the same points after the mean filter (endpoints unchanged).
        nodes: (K,) graph node ids of the A* route (first = start node, last = goal node).
        cost_m: length of the A* route on the graph (representative to representative, m).
        start_snap_m, goal_snap_m: how far start and goal were moved to reach free space (m).
    """

    astar_xy: NDArray[np.float64]
    smoothed_xy: NDArray[np.float64]
    nodes: NDArray[np.int64]
    cost_m: float
    start_snap_m: float = 0.0
    goal_snap_m: float = 0.0

    @property
    def length_m(self) -> float:
        """Length of the smoothed polyline (m)."""
        return (
            float(np.hypot(*np.diff(self.smoothed_xy, axis=0).T).sum()) if len(self.smoothed_xy) > 1 else 0.0
        )


def mean_filter(points: ArrayLike, window: int = DEFAULT_WINDOW) -> NDArray[np.float64]:
    """Moving average of (N, 2) points over ``window`` (odd) samples; the window shrinks symmetrically
    near the ends, so point 0 and point N−1 are kept exactly."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if window < 1 or window % 2 == 0:
        raise PlanningInputError(f"must be a positive odd number, got {window}", field="window")
    n = len(p)
    half = np.minimum(np.minimum(np.arange(n), n - 1 - np.arange(n)), window // 2)
    csum = np.vstack([np.zeros((1, 2)), np.cumsum(p, axis=0)])
    lo = np.arange(n) - half
    hi = np.arange(n) + half + 1
    return (csum[hi] - csum[lo]) / (hi - lo)[:, None]


def locate(
    grid: PlanningGrid, xy: ArrayLike, what: str, max_snap_m: float | None = None
) -> tuple[int, float]:
    """Graph node holding point ``xy`` (m) and the snap distance (m); raises the errors above."""
    p = np.asarray(xy, dtype=float).reshape(-1)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise PlanningInputError(f"expected a finite (x, y), got {np.asarray(xy).tolist()}", field=what)
    r, c = grid.fine_cell_of(p)
    ny, nx = grid.fine_labels.shape
    if not (0 <= r < ny and 0 <= c < nx):
        x0, y0 = grid.origin
        raise OffMapError(
            f"({p[0]:g}, {p[1]:g}) is off the map (x {x0:g}..{x0 + nx * grid.fine_resolution:g}, "
            f"y {y0:g}..{y0 + ny * grid.fine_resolution:g})",
            field=what,
        )
    if grid.fine_wall[r, c]:
        raise InWallError(f"({p[0]:g}, {p[1]:g}) is inside a wall, an obstacle or unknown space", field=what)
    label = int(grid.fine_labels[r, c])
    if label > 0:
        return label - 1, 0.0
    dist, idx = grid._nearest_free
    limit = (grid.inflate_m + 2.0 * grid.fine_resolution) if max_snap_m is None else max_snap_m
    if not np.isfinite(dist[r, c]) or dist[r, c] > limit or grid.n_nodes == 0:
        raise InWallError(
            f"({p[0]:g}, {p[1]:g}) has no room for the robot within {limit:.2f} m (too close to walls)",
            field=what,
        )
    rr, cc = int(idx[0][r, c]), int(idx[1][r, c])
    return int(grid.fine_labels[rr, cc]) - 1, float(dist[r, c])


def astar(grid: PlanningGrid, start: int, goal: int) -> tuple[list[int], float]:
    """Shortest node path from ``start`` to ``goal`` on ``grid.adjacency`` (A*, Euclidean heuristic).

    Returns the node list and its length (m); an empty list and ``inf`` when the goal is unreachable.
    """
    adj = grid.adjacency
    indptr, indices, weights = adj.indptr, adj.indices, adj.data
    xy = grid.node_xy
    gx, gy = xy[goal]
    g = np.full(grid.n_nodes, np.inf)
    parent = np.full(grid.n_nodes, -1, dtype=np.int64)
    closed = np.zeros(grid.n_nodes, dtype=bool)
    g[start] = 0.0
    heap = [(math.hypot(xy[start, 0] - gx, xy[start, 1] - gy), 0.0, start)]
    while heap:
        _, gu, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == goal:
            break
        closed[u] = True
        lo, hi = indptr[u], indptr[u + 1]
        for v, w in zip(indices[lo:hi].tolist(), weights[lo:hi].tolist()):
            if closed[v]:
                continue
            nv = gu + w
            if nv < g[v]:
                g[v] = nv
                parent[v] = u
                heapq.heappush(heap, (nv + math.hypot(xy[v, 0] - gx, xy[v, 1] - gy), nv, v))
    if not np.isfinite(g[goal]):
        return [], math.inf
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return path[::-1], float(g[goal])


def plan_global(
    grid: PlanningGrid,
    start_xy: ArrayLike,
    goal_xy: ArrayLike,
    window: int = DEFAULT_WINDOW,
    max_snap_m: float | None = None,
) -> GlobalPath:
    """A* route from ``start_xy`` to ``goal_xy`` (m, map frame) with mean-filter smoothing.

    Args:
        grid: from ``PriorMap.planning_grid`` (or ``PlanningGrid.from_blocked``).
        window: mean-filter window (odd number of waypoints).
        max_snap_m: how far a start/goal in the inflated margin may be moved to free space
            (default: the inflation radius plus two fine cells).
    """
    s_node, s_snap = locate(grid, start_xy, "start", max_snap_m)
    g_node, g_snap = locate(grid, goal_xy, "goal", max_snap_m)
    nodes, cost = astar(grid, s_node, g_node)
    if not nodes:
        raise UnreachableGoalError(
            f"no collision-free route from {tuple(np.round(np.asarray(start_xy, dtype=float), 3).tolist())} "
            f"to {tuple(np.round(np.asarray(goal_xy, dtype=float), 3).tolist())} on the "
            f"{grid.resolution:g} m grid (robot radius {grid.inflate_m:g} m)",
            field="goal",
        )
    pts = np.vstack(
        [
            np.asarray(start_xy, dtype=float).reshape(1, 2),
            grid.node_xy[nodes[1:-1]],
            np.asarray(goal_xy, dtype=float).reshape(1, 2),
        ]
    )
    pts = repair_segments(grid, pts, np.asarray(nodes, dtype=np.int64))
    return GlobalPath(
        astar_xy=pts,
        smoothed_xy=smooth_keeping_clear(grid, pts, window),
        nodes=np.asarray(nodes, dtype=np.int64),
        cost_m=cost,
        start_snap_m=s_snap,
        goal_snap_m=g_snap,
    )


def _fine_free(grid: PlanningGrid) -> NDArray[np.bool_]:
    return np.asarray(grid.fine_labels) > 0


def _visible(
    grid: PlanningGrid, free: NDArray[np.bool_], a: NDArray[np.float64], b: NDArray[np.float64]
) -> bool:
    """Whether the straight segment a→b (m) keeps the robot's centre on free fine cells (ends excepted)."""
    fr = grid.fine_resolution
    n = max(2, math.ceil(float(np.hypot(*(b - a))) / (0.1 * fr)) + 1)
    t = np.linspace(0.0, 1.0, n)[1:-1, None]
    if len(t) == 0:
        return True
    q = a + t * (b - a)
    rows = np.floor((q[:, 1] - grid.origin[1]) / fr).astype(int)
    cols = np.floor((q[:, 0] - grid.origin[0]) / fr).astype(int)
    inside = (rows >= 0) & (rows < free.shape[0]) & (cols >= 0) & (cols < free.shape[1])
    if not inside.all():
        return False
    return bool(free[rows, cols].all())


def _fine_path(
    grid: PlanningGrid, allowed: NDArray[np.bool_], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Shortest 8-connected path (cell centres, m) from a to b over ``allowed`` fine cells, or None."""
    fr = grid.fine_resolution
    ys, xs = np.nonzero(allowed)
    if len(ys) == 0:
        return None
    r0, r1, c0, c1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    win = allowed[r0:r1, c0:c1]

    def cell(p: NDArray[np.float64]) -> tuple[int, int]:
        r = math.floor((p[1] - grid.origin[1]) / fr) - r0
        c = math.floor((p[0] - grid.origin[0]) / fr) - c0
        if 0 <= r < win.shape[0] and 0 <= c < win.shape[1] and win[r, c]:
            return r, c
        wr, wc = np.nonzero(win)  # a start/goal snapped off its cell: the nearest allowed cell
        k = int(np.argmin((wr - r) ** 2 + (wc - c) ** 2))
        return int(wr[k]), int(wc[k])

    start, goal = cell(a), cell(b)
    dist = {start: 0.0}
    prev: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, start)]
    steps = [(dr, dc, math.hypot(dr, dc)) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    while heap:
        d, u = heapq.heappop(heap)
        if u == goal:
            break
        if d > dist.get(u, math.inf):
            continue
        for dr, dc, w in steps:
            v = (u[0] + dr, u[1] + dc)
            if not (0 <= v[0] < win.shape[0] and 0 <= v[1] < win.shape[1]) or not win[v]:
                continue
            if dr and dc and not (win[u[0] + dr, u[1]] and win[u[0], u[1] + dc]):
                continue  # no corner cutting
            nd = d + w
            if nd < dist.get(v, math.inf):
                dist[v], prev[v] = nd, u
                heapq.heappush(heap, (nd, v))
    if goal not in dist:
        return None
    chain = [goal]
    while chain[-1] != start:
        chain.append(prev[chain[-1]])
    chain.reverse()
    rc = np.asarray(chain, dtype=float)
    return np.column_stack(
        [grid.origin[0] + (rc[:, 1] + c0 + 0.5) * fr, grid.origin[1] + (rc[:, 0] + r0 + 0.5) * fr]
    )


def _pull_string(
    grid: PlanningGrid, free: NDArray[np.bool_], path: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Keep only the points of ``path`` needed for straight, visible segments between them."""
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _visible(grid, free, path[i], path[j]):
            j -= 1
        out.append(path[j])
        i = j
    return np.asarray(out)


def repair_segments(
    grid: PlanningGrid, pts: NDArray[np.float64], nodes: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Replace waypoint segments that cut a wall by fine paths through the two nodes' regions.

    ``pts[k]`` lies in node ``nodes[k]`` (start, representatives, goal). Grids without fine labels
    (``PlanningGrid.from_blocked``) are returned unchanged.
    """
    labels = np.asarray(grid.fine_labels)
    if labels.size == 0 or len(pts) < 2 or len(nodes) != len(pts):
        return pts
    free = labels > 0
    out = [pts[0]]
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        if not _visible(grid, free, a, b):
            # the free fine cells of the two coarse cells and their neighbours (diagonal neighbours
            # connect through a third cell)
            cells = grid.node_cell[[nodes[k], nodes[k + 1]]]
            nx = grid.shape[1]
            f = round(grid.resolution / grid.fine_resolution)
            r_lo, r_hi = (int(cells.min() // nx) - 1) * f, (int(cells.max() // nx) + 2) * f
            cs = cells % nx
            c_lo, c_hi = (int(cs.min()) - 1) * f, (int(cs.max()) + 2) * f
            allowed = np.zeros_like(free)
            win = (slice(max(r_lo, 0), max(r_hi, 0)), slice(max(c_lo, 0), max(c_hi, 0)))
            allowed[win] = free[win]
            fine = _fine_path(grid, allowed, a, b)
            if fine is not None and len(fine) > 2:
                fine[0], fine[-1] = a, b
                out.extend(_pull_string(grid, free, fine)[1:-1])
        out.append(b)
    return np.asarray(out)


def smooth_keeping_clear(
    grid: PlanningGrid, pts: NDArray[np.float64], window: int = DEFAULT_WINDOW
) -> NDArray[np.float64]:
    """The mean filter, except where a smoothed segment would leave the free fine cells: there the
    segment's end points keep their unsmoothed positions."""
    smooth = mean_filter(pts, window)
    labels = np.asarray(grid.fine_labels)
    if labels.size == 0:
        return smooth
    free = labels > 0
    for _ in range(len(smooth)):  # each pass reverts at least two points; all reverted is clear
        bad = [k for k in range(len(smooth) - 1) if not _visible(grid, free, smooth[k], smooth[k + 1])]
        if not bad:
            break
        for k in bad:
            smooth[k], smooth[k + 1] = pts[k], pts[k + 1]
    return smooth
