# ruff: noqa: E741  (``l`` is the Frenet lateral offset, the paper's name)
"""DP rough path over a station × lateral grid (paper Sec. IV-C, Eq. 8; DESIGN §5.5).

Stations ``s_i = s_0 + iΔs`` (Δs = 0.2 m, the paper's L) over the horizon; lateral samples every
``dl`` m in ``[−l_max, l_max]`` (l positive left). The cost of reaching ``(s_i, l_j)`` from
``(s_{i−1}, l_k)`` is Eq. 8::

    C_i = w1 |l_j| + w2 max(−d_minobs, −d0) + w3 |l_j − l_k|

with ``d_minobs`` the distance from the sample to the nearest obstacle point. Samples closer than the
robot radius are infeasible. Two additions a robot needs: a transition may change ``l`` by at most
``max_step`` per station (otherwise the chain could "jump" through an obstacle between stations, and
the resulting bounds describe a path no robot can drive), and station 0 is the robot's own ``l``
(never infeasible: the robot is where it is).

Clearances are computed in the **world frame**: the grid samples are mapped to (x, y) through the
reference line and queried against a KD-tree of the obstacle points. Distances measured in Frenet
(s, l) are distorted by ``1 − κ l`` on curved lines, and projecting every obstacle point is slower and
ambiguous far from the line; the world-frame distance is the one the collision check uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.spatial import cKDTree

from floorline.compiled import lazy_kernel
from floorline.planning.reference_line import ReferenceLine


@dataclass(frozen=True)
class RoughPathConfig:
    """DP parameters: Δs [m], lateral step and half-range [m], radius [m], Eq. 8 weights and d0 [m]."""

    ds: float = 0.2
    dl: float = 0.05
    l_max: float = 2.0
    radius: float = 0.25
    d0: float = 1.0
    w1: float = 1.0
    w2: float = 4.0
    w3: float = 2.0
    max_step: float = 0.3


@dataclass(frozen=True, eq=False)
class LateralGrid:
    """Station × lateral sample grid with clearances.

    ``s`` (n,) [m], ``l`` (J,) [m], ``xy`` (n, J, 2) world [m], ``clearance`` (n, J) [m] to the nearest
    obstacle point (``inf`` when none within ``max_range``).
    """

    s: np.ndarray
    l: np.ndarray
    xy: np.ndarray
    clearance: np.ndarray


@dataclass(frozen=True, eq=False)
class RoughPath:
    """DP result: ``status`` "ok" or "blocked"; ``s``, ``l`` (n,) [m], ``index`` (n,) lateral grid
    index per station (station 0 holds the index nearest the start), ``reached`` stations reached
    (``n`` when ok), ``cost`` of the chain (``inf`` when blocked)."""

    status: str
    s: np.ndarray
    l: np.ndarray
    index: np.ndarray
    reached: int
    cost: float

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def obstacle_tree(points_xy: np.ndarray) -> cKDTree | None:
    """KD-tree over finite obstacle points (N, 2) [m], or None when there are none."""
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    return cKDTree(pts) if len(pts) else None


@runtime_checkable
class ClearanceField(Protocol):
    """Anything that answers "how far is the nearest obstacle?" for world points: the layered
    costmap (:class:`floorline.mapping.costmap.LayeredCostmap`) or a set of obstacle points."""

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """(N,) distance [m] from (N, 2) world points [m] to the nearest obstacle (may be capped)."""
        ...


class PointClearance:
    """A :class:`ClearanceField` over obstacle points (N, 2) [m]: KD-tree nearest-neighbour distance,
    ``inf`` beyond ``max_range`` (a KD-tree query is cut there, which is all the planners need)."""

    def __init__(self, points_xy: np.ndarray, max_range: float = np.inf) -> None:
        self.tree = obstacle_tree(points_xy)
        self.max_range = float(max_range)

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.tree is None:
            return np.full(len(xy), np.inf)
        d, _ = self.tree.query(xy, distance_upper_bound=self.max_range)
        return d


def lateral_grid(
    ref: ReferenceLine,
    s_stations: np.ndarray,
    l_samples: np.ndarray,
    tree: cKDTree | ClearanceField | None,
    max_range: float,
    free_beyond_s: float | None = None,
) -> LateralGrid:
    """Grid of world points and clearances; stations with ``s > free_beyond_s`` get ``inf`` clearance
    (beyond the goal the straight extension of the line is not driven, see ``LocalPlanner``).
    ``tree`` is a KD-tree of obstacle points or any :class:`ClearanceField` (the costmap)."""
    s_stations = np.asarray(s_stations, dtype=float)
    l_samples = np.asarray(l_samples, dtype=float)
    # The reference is evaluated once per station; each lateral sample is then (rx − l sinθ, ry + l cosθ).
    rx, ry, th, _ = ref.interpolate(s_stations)
    xs = rx[:, None] - np.sin(th)[:, None] * l_samples[None, :]
    ys = ry[:, None] + np.cos(th)[:, None] * l_samples[None, :]
    xy = np.stack([xs, ys], axis=-1)
    S = xs
    if tree is None:
        clearance = np.full(S.shape, np.inf)
    elif isinstance(tree, cKDTree):
        d, _ = tree.query(xy.reshape(-1, 2), distance_upper_bound=max_range)
        clearance = d.reshape(S.shape)
    else:
        clearance = np.asarray(tree.clearance(xy.reshape(-1, 2)), dtype=float).reshape(S.shape)
    if free_beyond_s is not None:
        clearance[s_stations > free_beyond_s] = np.inf
    return LateralGrid(s=s_stations, l=l_samples, xy=xy, clearance=clearance)


def lateral_samples(config: RoughPathConfig) -> np.ndarray:
    """Symmetric lateral samples ``[−l_max, l_max]`` every ``dl`` (0 included) [m]."""
    k = round(config.l_max / config.dl)
    return np.arange(-k, k + 1) * config.dl


def rough_path(
    grid: LateralGrid, l_start: float, config: RoughPathConfig, need: np.ndarray | None = None
) -> RoughPath:
    """Dynamic programming over the grid from ``l_start`` at station 0 (Eq. 8).

    ``need`` (n,) [m]: the least clearance of a feasible sample per station (default ``config.radius``
    everywhere); for a robot already closer than the radius, the local planner ramps it from the
    robot's own clearance up to the radius over a plan's first stretch."""
    c = config
    n, J = grid.clearance.shape
    lg = grid.l
    d = grid.clearance
    node = c.w1 * np.abs(lg)[None, :] + c.w2 * np.maximum(-d, -c.d0)
    thr = np.full(n, c.radius) if need is None else np.asarray(need, dtype=float).reshape(n)
    node = np.where(d < thr[:, None], np.inf, node)
    K = max(1, int(np.floor(c.max_step / c.dl + 1e-9)))
    offsets = np.arange(-K, K + 1)
    edge = c.w3 * np.abs(offsets) * c.dl

    cost = np.full((n, J), np.inf)
    choice = np.zeros((n, J), dtype=np.int64)  # offset index taken into (i, j)
    j_start = int(np.clip(np.rint((l_start - lg[0]) / c.dl), 0, J - 1))
    # Station 1 from the exact start (which may lie between samples or outside the grid).
    step0 = np.abs(lg - l_start)
    cost[1] = np.where(step0 <= c.max_step + 1e-9, node[1] + c.w3 * step0, np.inf)
    kernel = _dp_kernel()
    if kernel is not None:
        kernel(cost, choice, node, edge)
    else:  # pragma: no cover - numba is a dependency
        _dp_numpy(cost, choice, node, edge)
    # Once a station is unreachable every later one is too: the last finite row ends the chain.
    finite_rows = np.isfinite(cost).any(axis=1)
    finite_rows[0] = True
    last = n - 1 if finite_rows.all() else int(np.argmin(finite_rows)) - 1
    index = np.full(n, j_start, dtype=np.int64)
    l = np.full(n, float(l_start))
    if last >= 1:
        j = int(np.argmin(cost[last]))
        total = float(cost[last, j])
        for i in range(last, 0, -1):
            index[i] = j
            l[i] = lg[j]
            if i >= 2:
                j = j + int(offsets[choice[i, j]])
        # Stations past a blockage hold the last reachable sample (for plotting and bounds).
        index[last + 1 :] = index[last]
        l[last + 1 :] = l[last]
    else:
        total = float("inf")
    ok = last == n - 1
    return RoughPath(
        status="ok" if ok else "blocked",
        s=grid.s.copy(),
        l=l,
        index=index,
        reached=last + 1,
        cost=total if ok else float("inf"),
    )


def _dp_numpy(cost: np.ndarray, choice: np.ndarray, node: np.ndarray, edge: np.ndarray) -> None:
    """Stations 2.. of the DP in place: ``cost[i, j] = node[i, j] + min_o (cost[i−1, j + o − K] +
    edge[o])`` (inf beyond the grid), ``choice[i, j]`` the first minimising ``o``."""
    n, J = cost.shape
    K = (len(edge) - 1) // 2
    # buf holds cost[i−1] padded with inf; its sliding window view is cost[i−1, j + offsets[o]].
    buf = np.full(J + 2 * K, np.inf)
    window = sliding_window_view(buf, 2 * K + 1)
    cand = np.empty((J, 2 * K + 1))
    cols = np.arange(J)
    for i in range(2, n):
        buf[K : K + J] = cost[i - 1]
        np.add(window, edge[None, :], out=cand)
        o = cand.argmin(axis=1)
        choice[i] = o
        np.add(node[i], cand[cols, o], out=cost[i])


def _build_dp(numba):  # type: ignore[no-untyped-def]
    """:func:`_dp_numpy` as loops: the same sums, and the candidate ``argmin`` takes (the first NaN
    if there is one, else the first minimum; offset 0 when all are inf), so the two agree bit for
    bit (tested)."""

    @numba.njit(cache=True, nogil=True)
    def dp(cost, choice, node, edge):  # type: ignore[no-untyped-def]
        n, J = cost.shape
        n_off = len(edge)
        K = (n_off - 1) // 2
        for i in range(2, n):
            for j in range(J):
                best_o = 0
                best = np.inf if j - K < 0 else cost[i - 1, j - K] + edge[0]
                for o in range(1, n_off):
                    jj = j + o - K
                    v = np.inf if (jj < 0 or jj >= J) else cost[i - 1, jj] + edge[o]
                    if best == best and (v < best or v != v):
                        best, best_o = v, o
                choice[i, j] = best_o
                cost[i, j] = node[i, j] + best
        return cost

    return dp


#: the compiled DP (``floorline.compiled``)
_dp_kernel = lazy_kernel(_build_dp)
