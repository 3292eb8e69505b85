"""Cell indexing shared by the map-frame grids (row 0 at the bottom, as nav_msgs/OccupancyGrid).

Cell (row, col) covers ``[x0 + col·res, x0 + (col+1)·res) × [y0 + row·res, y0 + (row+1)·res)`` for a
grid whose lower-left corner is ``origin = (x0, y0)`` (m) and whose cells are ``res`` m wide.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def cell_of(
    xy: ArrayLike, origin: tuple[float, float], resolution: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(rows, cols) of the cells holding (N, 2) world points (m); they may lie outside the grid."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    cols = np.floor((p[:, 0] - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((p[:, 1] - origin[1]) / resolution).astype(np.int64)
    return rows, cols


def cell_centers(
    rows: ArrayLike, cols: ArrayLike, origin: tuple[float, float], resolution: float
) -> NDArray[np.float64]:
    """(N, 2) world xy (m) of the centres of cells (rows, cols)."""
    r = np.asarray(rows, dtype=float).reshape(-1)
    c = np.asarray(cols, dtype=float).reshape(-1)
    return np.column_stack([origin[0] + (c + 0.5) * resolution, origin[1] + (r + 0.5) * resolution])
