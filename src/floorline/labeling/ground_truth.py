"""Column-wise free space from the simulator's floor segmentation (DESIGN §5.1)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from floorline.labeling.errors import LabelError


def bottom_run_length(flags: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Per column of an H×W boolean array, how many consecutive True cells rise from the bottom row."""
    h = flags.shape[0]
    # First False from the bottom; argmax returns 0 when a column has none, so check that case apart.
    not_flag = ~flags[::-1]
    first = np.argmax(not_flag, axis=0)
    return np.where(not_flag.any(axis=0), first, h)


def ground_truth_mask(floor: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """H×W uint8 mask: per column, the floor pixels from the bottom up to the first non-floor pixel are 1
    (drivable), everything above is 0. ``floor`` is the simulator's ``Render.floor``: floor the robot
    could stand on, so the floor it sees beneath an overhang (a ball, a bench board) is not floor here
    and the column's drivable run ends where the robot would meet the solid. Floor seen *beyond* an obstacle (above it in the image) stays 0:
    the robot cannot drive through the obstacle to reach it, and the weak labels make the same cut.
    """
    floor = np.asarray(floor)
    if floor.ndim != 2:
        raise LabelError(f"floor mask must be H×W, got shape {floor.shape}", field="floor")
    floor = floor.astype(bool, copy=False)
    h = floor.shape[0]
    run = bottom_run_length(floor)
    rows = np.arange(h)[:, None]
    return (rows >= (h - run)[None, :]).astype(np.uint8)
