"""Key obstacle pixels: the column scan of a drivable mask (DESIGN §5.3). numpy only.

Per image column, scanning up from the bottom row: the pixels of the bottom run of drivable pixels are
floor the robot can see; the first non-drivable pixel above that run is the column's *key obstacle
pixel* — where an obstacle (or wall) meets the floor, the point to back-project onto z = 0.

- A column whose bottom pixel is already non-drivable has its obstacle at the bottom row (H − 1): the
  obstacle is closer than the nearest floor the camera sees.
- A column whose drivable run reaches the top of the image, or the horizon, has no obstacle in view:
  it still clears the floor it sees. Rows at or above the horizon cannot show the floor, so a run that
  reaches the horizon row is as good as one that reaches the top.

Image rows count down from the top (row 0 = top), as in the optical frame (y down).
"""

from __future__ import annotations

import math

import numpy as np

from floorline.perception.errors import PerceptionInputError

DRIVABLE = 1


def key_obstacle_pixels(mask: np.ndarray, horizon_row: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Column scan of an H×W mask (1 = drivable; anything else, 0 or 255, counts as not drivable).

    ``horizon_row``: the image row of the horizon (may be fractional or outside the image), or None for
    the top of the image. A first non-drivable pixel at a row ≤ ``horizon_row`` is not an obstacle.

    Returns ``rows`` (W,) int64 and ``has_obstacle`` (W,) bool. Where ``has_obstacle`` is True,
    ``rows[c]`` is the row of column c's key obstacle pixel; where it is False, ``rows[c]`` is the
    topmost row of the column's visible drivable run below the horizon (the farthest floor it clears),
    or −1 where no row is below the horizon.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.shape[0] < 1 or mask.shape[1] < 1:
        raise PerceptionInputError(f"expected an HxW mask, got shape {mask.shape}", field="mask")
    h = mask.shape[0]
    blocked = mask != DRIVABLE
    # first non-drivable pixel counting up from the bottom: argmax over the flipped column
    from_bottom = np.argmax(blocked[::-1], axis=0)
    any_blocked = blocked.any(axis=0)
    first = np.where(any_blocked, h - 1 - from_bottom, -1).astype(np.int64)
    # first row that can see the floor: strictly below the horizon
    if horizon_row is None:
        top_visible = 0
    else:
        horizon = float(horizon_row)
        if not math.isfinite(horizon):
            raise PerceptionInputError(
                f"horizon row must be finite, got {horizon_row!r}", field="horizon_row"
            )
        top_visible = max(0, math.floor(horizon) + 1)
    has_obstacle = first >= top_visible
    if top_visible >= h:
        free_top = np.full_like(first, -1)
    else:
        free_top = np.maximum(first + 1, top_visible)
    rows = np.where(has_obstacle, first, free_top)
    return rows, has_obstacle
