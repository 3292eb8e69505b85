"""Lateral bounds around the rough path (DESIGN §5.5): expand left and right from each rough point.

At station ``i`` the rough point sits on lateral sample ``j_i``. The bound is the last sample reached
by walking left (+l) and right (−l) while the clearance to the nearest obstacle point stays at or
above ``radius + buffer``; the walk is vectorised over all stations at once (first blocked sample on
each side via ``argmax`` on a boolean mask). The bounds are then capped to ``±half_width`` (a corridor
around the reference line). Two edge cases:

- a rough point with clearance in ``[radius, radius + buffer)`` (the DP only requires ``radius``) is
  expanded with the ``radius`` threshold instead, so the bounds still contain it;
- stations past a blockage (``rough.reached < n``) hold the last reachable station's bounds.

The bounds are the last *free sample*, so the true free interval is at least as wide (conservative
by up to one lateral step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from floorline.planning.rough_path import LateralGrid, RoughPath


@dataclass(frozen=True, eq=False)
class LateralBounds:
    """``l_min``, ``l_max`` (n,) [m] per station."""

    l_min: np.ndarray
    l_max: np.ndarray


def _expand(free: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest index of the run of True in each row of ``free`` that contains ``index``."""
    J = free.shape[1]
    cols = np.arange(J)[None, :]
    j = index[:, None]
    blocked_up = (~free) & (cols > j)
    has_up = blocked_up.any(axis=1)
    hi = np.where(has_up, np.argmax(blocked_up, axis=1) - 1, J - 1)
    blocked_dn = ((~free) & (cols < j))[:, ::-1]
    has_dn = blocked_dn.any(axis=1)
    lo = np.where(has_dn, J - np.argmax(blocked_dn, axis=1), 0)
    return lo, hi


def lateral_bounds(
    grid: LateralGrid,
    rough: RoughPath,
    radius: float | np.ndarray,
    buffer: float,
    half_width: float | None = None,
) -> LateralBounds:
    """Bounds ``(l_min, l_max)`` per station around ``rough`` (see module docstring); ``radius`` [m]
    is one number or one per station (n,)."""
    n, _ = grid.clearance.shape
    idx = rough.index
    r = np.broadcast_to(np.asarray(radius, dtype=float), (n,))[:, None]
    free_b = grid.clearance >= r + buffer
    free_r = grid.clearance >= r
    rows = np.arange(n)
    use_r = ~free_b[rows, idx]
    free = np.where(use_r[:, None], free_r, free_b)
    # Station 0 is the robot: it is free by definition (the QP's initial state fixes it anyway).
    free[0, idx[0]] = True
    lo, hi = _expand(free, idx)
    l_min, l_max = grid.l[lo].astype(float), grid.l[hi].astype(float)
    if half_width is not None:
        l_min = np.maximum(l_min, -half_width)
        l_max = np.minimum(l_max, half_width)
    if rough.reached < n:
        k = max(rough.reached - 1, 0)
        l_min[k + 1 :] = l_min[k]
        l_max[k + 1 :] = l_max[k]
    # Keep the rough path inside its own bounds (the cap may cut it off at the corridor edge).
    l_min = np.minimum(l_min, rough.l)
    l_max = np.maximum(l_max, rough.l)
    return LateralBounds(l_min=l_min, l_max=l_max)
