"""Navigation metrics (DESIGN §6): shortest collision-free path length and SPL.

The shortest path is found on a fine grid (default 0.05 m) of the *true* world (walls and every
obstacle, also those that appear later): cells whose clearance is at least the robot radius are free;
Dijkstra on the 8-connected grid, then greedy line-of-sight shortening of the cell path (any-angle,
checked against the free grid at half-cell steps). 8-connected lengths alone overestimate by up to
8 %, which would flatter SPL; the shortening removes most of that.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.sparse.csgraph import dijkstra


def spl(success: bool, shortest_m: float, path_m: float) -> float:
    """Success weighted by path length (Anderson et al. 2018): S · ℓ / max(p, ℓ)."""
    if not success or not np.isfinite(shortest_m) or shortest_m <= 0:
        return 0.0
    return float(shortest_m / max(path_m, shortest_m))


def shortest_path_length(
    clearance_many: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    bounds: tuple[float, float, float, float],
    start_xy: ArrayLike,
    goal_xy: ArrayLike,
    radius_m: float,
    resolution: float = 0.05,
) -> float:
    """Length (m) of the shortest path for a disc of ``radius_m`` from start to goal; inf if none."""
    x0, y0, x1, y1 = bounds
    nx = max(2, math.ceil((x1 - x0) / resolution))
    ny = max(2, math.ceil((y1 - y0) / resolution))
    xs = x0 + (np.arange(nx) + 0.5) * resolution
    ys = y0 + (np.arange(ny) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    centers = np.column_stack([gx.ravel(), gy.ravel()])
    free = (clearance_many(centers) >= radius_m).reshape(ny, nx)

    def cell(p: ArrayLike) -> int:
        p = np.asarray(p, dtype=float)
        c = int(np.clip((p[0] - x0) // resolution, 0, nx - 1))
        r = int(np.clip((p[1] - y0) // resolution, 0, ny - 1))
        if free[r, c]:
            return r * nx + c
        # the start/goal may sit a hair inside the inflated margin: take the nearest free cell
        fr, fc = np.nonzero(free)
        if len(fr) == 0:
            return -1
        k = int(np.argmin((fr - r) ** 2 + (fc - c) ** 2))
        return int(fr[k] * nx + fc[k])

    s, g = cell(start_xy), cell(goal_xy)
    if s < 0 or g < 0:
        return math.inf
    idx = np.arange(nx * ny).reshape(ny, nx)
    rows, cols, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0 = slice(0, ny - dr)
        c0 = slice(max(0, -dc), nx - max(0, dc))
        r1 = slice(dr, ny)
        c1 = slice(max(0, dc), nx - max(0, -dc) if dc < 0 else nx)
        a, b = free[r0, c0], free[r1, c1]
        ok = a & b
        if dr and dc:  # no corner cutting
            ok &= free[r0, c1] & free[r1, c0]
        ia, ib = idx[r0, c0][ok], idx[r1, c1][ok]
        rows.append(ia)
        cols.append(ib)
        w.append(np.full(ia.shape, math.hypot(dr, dc) * resolution))
    graph = sparse.csr_matrix(
        (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2
    )
    dist, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return math.inf
    chain = [g]
    while chain[-1] != s:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    pts = np.column_stack([xs[np.array(chain) % nx], ys[np.array(chain) // nx]])
    pts[0] = np.asarray(start_xy, dtype=float)
    pts[-1] = np.asarray(goal_xy, dtype=float)

    def visible(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        n = max(2, math.ceil(np.hypot(*(b - a)) / (0.5 * resolution)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        q = a + t * (b - a)
        c = np.clip(((q[:, 0] - x0) // resolution).astype(int), 0, nx - 1)
        r = np.clip(((q[:, 1] - y0) // resolution).astype(int), 0, ny - 1)
        inner = free[r, c]
        inner[0] = inner[-1] = True  # endpoints were snapped
        return bool(inner.all())

    length, i = 0.0, 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not visible(pts[i], pts[j]):
            j = max(i + 1, i + (j - i) // 2) if j - i > 8 else j - 1
        length += float(np.hypot(*(pts[j] - pts[i])))
        i = j
    return min(length, float(dist[g]) + float(np.hypot(*(pts[0] - np.asarray(start_xy)))))
