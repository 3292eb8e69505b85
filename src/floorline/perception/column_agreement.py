"""How well a predicted mask's column scan agrees with a reference's, in metres on the floor.

meanIoU weighs pixels, so a wall that fills half the image counts for far more than a pole two pixels
wide, yet the robot hits the pole. What the map is built from is one ray per column
(:mod:`floorline.perception.obstacle_points`): its end is the key obstacle point on the floor. This
module compares those rays, column by column, for a prediction and a reference (weak lidar labels or
ground truth), both scanned with the rig's camera from the same pose:

- a **near obstacle** is a column whose reference has an obstacle junction within ``near_m`` of the
  camera's floor point;
- it is **missed** unless the prediction has an obstacle in that column no farther than the
  reference's plus ``tol_m``: a miss leaves floor that the robot believes free in front of an
  obstacle, which is how a collision starts;
- a **false near** column is one where the prediction has an obstacle within ``near_m`` while the
  reference knows the floor drivable for more than ``tol_m`` beyond it: a false blockage.

In a weak label, 255 marks pixels the lidar says nothing about. A column whose bottom pixel is 255 is
left out. Where the first pixel above a column's drivable run is 255, not 0, the reference knows the
floor only as far as that run reaches: it is known free there and has no obstacle. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.errors import InputError
from floorline.perception.obstacle_points import frame_obstacles
from floorline.rig import RigConfig

IGNORE = 255
#: Obstacles nearer than this (m, on the floor from the camera's floor point) count as near: at the
#: robot's 0.5 m/s top speed that is 5 s of driving, the horizon within which a missed obstacle matters.
NEAR_M = 2.5
#: How much farther (m) a predicted junction may lie than the reference's and still count as seen: the
#: robot's radius. The obstacle layer pads a lone cell by about that much.
TOL_M = 0.2


@dataclass(frozen=True)
class ColumnRays:
    """One frame's columns compared (see the module docstring), arrays over the compared columns.

    Attributes:
        columns: image columns compared.
        labelled: the reference's bottom pixel is labelled (not 255).
        ref_dist: horizontal distance (m) from the camera's floor point to the end of the reference's
            ray: its obstacle junction, or as far as it knows the floor free.
        ref_obstacle: the reference's ray ends at a real obstacle (a 0 key pixel, not 255).
        near: ``ref_obstacle`` within ``near_m``.
        missed: near, and the prediction has no obstacle within ``tol_m`` beyond it.
        false_near: the prediction has an obstacle within ``near_m``, more than ``tol_m`` in front of the
            end of the reference's ray.
    """

    columns: NDArray[np.int64]
    labelled: NDArray[np.bool_]
    ref_dist: NDArray[np.float64]
    ref_obstacle: NDArray[np.bool_]
    near: NDArray[np.bool_]
    missed: NDArray[np.bool_]
    false_near: NDArray[np.bool_]


def compare_columns(
    pred: ArrayLike,
    ref: ArrayLike,
    rig: RigConfig,
    near_m: float = NEAR_M,
    tol_m: float = TOL_M,
    column_step: int = 1,
) -> ColumnRays:
    """Compare one frame's column rays: ``pred`` and ``ref`` are H×W masks (1 drivable, 0 not, 255
    unknown in ``ref``), both seen from the same pose by ``rig``'s camera."""
    p, r = np.asarray(pred), np.asarray(ref)
    if p.shape != r.shape or p.ndim != 2:
        raise InputError(f"masks must be H×W of one shape, got {p.shape} and {r.shape}", field="mask")
    pose = (0.0, 0.0, 0.0)
    # far enough that every floor point the camera sees is inside the trusted range
    far = 1e3
    fp = frame_obstacles(p, rig, pose, max_range_m=far, column_step=column_step)
    fr = frame_obstacles(r, rig, pose, max_range_m=far, column_step=column_step)
    cols = fr.columns
    labelled = r[r.shape[0] - 1, cols] != IGNORE
    # a reference junction counts as an obstacle only where its key pixel is a real 0, not 255
    rows = _key_rows(r, cols)
    ref_obstacle = fr.is_obstacle & (rows >= 0)
    ref_obstacle[ref_obstacle] = r[rows[ref_obstacle], cols[ref_obstacle]] == 0
    ref_obstacle &= labelled
    near = ref_obstacle & (fr.dist <= near_m)
    seen = fp.is_obstacle & (fp.dist <= fr.dist + tol_m)
    # the reference knows the floor free up to its ray's end, obstacle or not
    false_near = labelled & fp.is_obstacle & (fp.dist <= near_m) & (fr.dist > fp.dist + tol_m)
    return ColumnRays(cols, labelled, fr.dist, ref_obstacle, near, near & ~seen, false_near)


@dataclass
class ColumnAgreement:
    """Counts pooled over frames (see the module docstring); ``update`` adds one frame."""

    rig: RigConfig
    near_m: float = NEAR_M
    tol_m: float = TOL_M
    column_step: int = 4
    columns: int = 0
    near_obstacles: int = 0
    missed: int = 0
    false_near: int = 0

    def __post_init__(self) -> None:
        if not (self.near_m > 0 and np.isfinite(self.near_m)):
            raise InputError(f"must be positive and finite, got {self.near_m}", field="near_m")
        if not (self.tol_m >= 0 and np.isfinite(self.tol_m)):
            raise InputError(f"must be ≥ 0 and finite, got {self.tol_m}", field="tol_m")
        if int(self.column_step) < 1:
            raise InputError(f"must be ≥ 1, got {self.column_step}", field="column_step")

    def update(self, pred: ArrayLike, ref: ArrayLike) -> None:
        """Add one frame: ``pred`` and ``ref`` are H×W masks (1 drivable, 0 not, 255 unknown in ``ref``)."""
        c = compare_columns(pred, ref, self.rig, self.near_m, self.tol_m, self.column_step)
        self.columns += int(c.labelled.sum())
        self.near_obstacles += int(c.near.sum())
        self.missed += int(c.missed.sum())
        self.false_near += int(c.false_near.sum())

    def stats(self) -> dict[str, float | int | None]:
        """``{columns, near_obstacles, missed, miss_rate, false_near, false_near_rate, near_m, tol_m}``;
        a rate with nothing to count is None."""
        return {
            "columns": self.columns,
            "near_obstacles": self.near_obstacles,
            "missed": self.missed,
            "miss_rate": self.missed / self.near_obstacles if self.near_obstacles else None,
            "false_near": self.false_near,
            "false_near_rate": self.false_near / self.columns if self.columns else None,
            "near_m": self.near_m,
            "tol_m": self.tol_m,
        }


def _key_rows(mask: NDArray[np.uint8], cols: NDArray[np.int64]) -> NDArray[np.int64]:
    """Row of each of ``cols``' key pixel (the first non-drivable pixel above the bottom drivable
    run), −1 where the run reaches the top of the image."""
    from floorline.perception.column_scan import key_obstacle_pixels

    rows, has = key_obstacle_pixels(mask)
    return np.where(has, rows, -1)[cols].astype(np.int64)
