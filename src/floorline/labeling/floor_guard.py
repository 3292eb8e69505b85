"""Floor labels near an obstacle that do not look like floor become "ignore" (issue 11, site adaptation).

Why: a planar lidar sees nothing below its scan plane (0.2 m on the default rig). A lamp's or a coat
stand's flat base, 3 cm high and up to 0.25 m in radius, lies below it, so the weak label calls the
base drivable floor: the scan hits the pole, and in the columns beside the pole it hits the wall
behind. Fine-tuning on a site's own weak labels then teaches the network that the base is floor.
Measured in round 27 (BENCHMARKS.md): every lamp collision of the site-adapted model on 12 test
worlds (4 of 6 failures) was the robot's body meeting the base disc, where the unadapted model had
none. The camera sees the base; only the label is wrong.

The step (after Dahlkamp et al. 2006, whose laser-labelled floor trains a colour model that then
judges the rest of the image): per frame,

1. each labelled column's **junction** (its lowest non-drivable pixel, the lidar hit dropped to the
   floor) is back-projected to a floor point ``(x, y)`` [m, level floor frame under the camera: x
   right, y forward]; so is every drivable-labelled pixel;
2. drivable pixels farther than ``radius_m`` on the floor from every junction are the **reference
   floor**; their colours fill a histogram of ``bins`` levels per channel, smoothed over the 3×3×3
   neighbouring bins so that shading and texture noise stay "floor";
3. a drivable pixel within ``radius_m`` of some junction whose smoothed bin holds less than
   ``min_share`` of the reference is **unlike floor**; a horizontal opening of ``open_px`` drops
   single-pixel specks (a base is wide and flat in the image, noise is not);
4. in each column, from its lowest unlike pixel up to the junction, every drivable label becomes 255.

Why the whole run up to the junction: the network's column head predicts one boundary per column and
P(drivable) is the cumulative sum below it, so a drivable label above the base says "the boundary is
higher still", which is the same as calling the base floor. Nothing becomes non-drivable: a floor
decal beside an obstacle is ignored, not taught as an obstacle (round 19's pasted bases raised false
near obstacles by 43 % because decals read as bases). Frames with fewer than ``min_reference_px``
reference pixels are left as they are.

Frames: the optical frame (z forward, x right, y down) of a camera ``height_m`` above a flat floor,
pitched down by ``tilt_rad`` with its x axis level; a floor point's level coordinates are
``x = X_c`` and ``y = P·f`` with ``f = (0, −sin θ, cos θ)`` (paper Eq. 3 for the point itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter
from scipy.spatial import cKDTree

from floorline.geometry.camera import PinholeCamera, floor_point_tilted_camera
from floorline.labeling.errors import LabelError
from floorline.labeling.metrics import IGNORE

__all__ = ["IGNORE", "FloorGuardConfig", "guard_floor_labels", "junction_rows"]

DRIVABLE = 1
NOT_DRIVABLE = 0


class CameraOverFloor(Protocol):
    """A level-mounted camera over a flat floor at the label's size (``segmentation.poles.FloorGeometry``)."""

    camera: PinholeCamera
    height_m: float
    tilt_rad: float


@dataclass(frozen=True)
class FloorGuardConfig:
    """Settings of :func:`guard_floor_labels` (metres, pixels at the label's size, shares in [0, 1]).

    ``radius_m``: floor distance from a junction within which drivable labels are checked; 0.3 m
    covers the widest base the worlds draw (a coat stand's, 0.25 m) and a contact shadow.
    ``bins``: colour levels per channel of the reference histogram (16: steps of 16 in uint8).
    ``min_share``: a pixel whose smoothed bin holds less than this share of the reference floor is
    unlike floor (0.002: a colour absent from the floor, not a rare shade of it).
    ``min_reference_px``: fewer reference pixels than this and the frame is left as it is.
    ``open_px``: width of the horizontal opening that drops specks (1 turns it off).
    ``max_range_m``: pixels whose floor point is farther than this are not checked (beyond it a
    base is a pixel or two and the floor geometry is coarse).
    """

    radius_m: float = 0.3
    bins: int = 16
    min_share: float = 0.002
    min_reference_px: int = 200
    open_px: int = 3
    max_range_m: float = 6.0

    def __post_init__(self) -> None:
        checks = (
            (self.radius_m > 0 and math.isfinite(self.radius_m), "radius_m", "a positive finite distance"),
            (2 <= self.bins <= 64, "bins", "an integer in [2, 64]"),
            (0.0 <= self.min_share < 1.0, "min_share", "a share in [0, 1)"),
            (self.min_reference_px >= 1, "min_reference_px", "≥ 1"),
            (self.open_px >= 1, "open_px", "≥ 1"),
            (self.max_range_m > 0 and math.isfinite(self.max_range_m), "max_range_m", "a positive distance"),
        )
        for ok, name, what in checks:
            if not ok:
                raise LabelError(f"must be {what}, got {getattr(self, name)}", field=f"floor_guard.{name}")


@lru_cache(maxsize=8)
def _floor_xy(camera: PinholeCamera, height_m: float, tilt_rad: float) -> tuple[NDArray, NDArray]:
    """Level floor coordinates (x right, y forward) [m] of every pixel centre, H×W each (NaN at and above the
    horizon). Cached: a dataset has one camera."""
    h, w = camera.height, camera.width
    vv, uu = np.mgrid[0:h, 0:w]
    uv = np.column_stack([uu.ravel(), vv.ravel()])  # pixel centres at integer (u, v), as the intrinsics
    p, valid = floor_point_tilted_camera(camera, uv, height_m, tilt_rad)
    x = np.where(valid, p[:, 0], np.nan).reshape(h, w)
    y = np.where(valid, -math.sin(tilt_rad) * p[:, 1] + math.cos(tilt_rad) * p[:, 2], np.nan).reshape(h, w)
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def junction_rows(label: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Per column, the lowest non-drivable row that has a drivable pixel right below it; −1 where a
    column has none (no obstacle seen, all ignored, or no floor labelled beneath)."""
    h = label.shape[0]
    below_is_floor = np.zeros_like(label, dtype=bool)
    below_is_floor[:-1] = (label[:-1] == NOT_DRIVABLE) & (label[1:] == DRIVABLE)
    rows_from_bottom = np.argmax(below_is_floor[::-1], axis=0)
    has = below_is_floor.any(axis=0)
    return np.where(has, h - 1 - rows_from_bottom, -1).astype(np.int64)


def guard_floor_labels(
    image: NDArray[np.uint8],
    label: NDArray[np.uint8],
    floor: CameraOverFloor,
    config: FloorGuardConfig | None = None,
) -> NDArray[np.uint8]:
    """The label with near-obstacle floor that does not look like floor set to 255 (module docstring).

    Args:
        image: H×W×3 uint8 RGB, undistorted, at the label's size.
        label: H×W uint8 (1 drivable, 0 not, 255 ignore), column-wise free space as the weak labeller
            makes it.
        floor: the camera at this size (its intrinsics must be H×W).
        config: the settings (defaults when None).

    Returns a new H×W uint8 label; only drivable pixels change, and only to 255.
    """
    cfg = config or FloorGuardConfig()
    label = np.asarray(label, dtype=np.uint8)
    image = np.asarray(image)
    h, w = label.shape
    if image.shape != (h, w, 3) or image.dtype != np.uint8:
        raise LabelError(f"image must be {h}×{w}×3 uint8 (the label's size), got {image.shape} {image.dtype}",
                         field="image")  # fmt: skip
    cam = floor.camera
    if (cam.height, cam.width) != (h, w):
        raise LabelError(f"camera is {cam.width}×{cam.height}, label is {w}×{h}", field="floor.camera")
    out = label.copy()
    rows = junction_rows(label)
    cols = np.flatnonzero(rows >= 0)
    if cols.size == 0:
        return out
    fx, fy = _floor_xy(cam, float(floor.height_m), float(floor.tilt_rad))
    jx, jy = fx[rows[cols], cols], fy[rows[cols], cols]
    ok = np.isfinite(jx) & np.isfinite(jy)
    if not ok.any():
        return out
    tree = cKDTree(np.column_stack([jx[ok], jy[ok]]))
    drivable = (label == DRIVABLE) & np.isfinite(fx) & (fy <= cfg.max_range_m)
    pv, pu = np.nonzero(drivable)
    dist, _ = tree.query(np.column_stack([fx[pv, pu], fy[pv, pu]]), distance_upper_bound=cfg.radius_m)
    near = np.isfinite(dist)  # the query returns inf beyond the bound
    reference = ~near
    if int(reference.sum()) < cfg.min_reference_px or not near.any():
        return out
    # colour histogram of the reference floor, smoothed over neighbouring bins
    q = (image.astype(np.int64) * cfg.bins) // 256  # H×W×3 bin indices
    flat = (q[..., 0] * cfg.bins + q[..., 1]) * cfg.bins + q[..., 2]
    counts = np.bincount(flat[pv[reference], pu[reference]], minlength=cfg.bins**3).astype(np.float64)
    smooth = uniform_filter(counts.reshape(cfg.bins, cfg.bins, cfg.bins), size=3, mode="constant") * 27.0
    share = smooth.ravel() / float(reference.sum())
    unlike = np.zeros((h, w), dtype=np.uint8)
    nv, nu = pv[near], pu[near]
    unlike[nv, nu] = share[flat[nv, nu]] < cfg.min_share
    if cfg.open_px > 1:
        unlike = cv2.morphologyEx(unlike, cv2.MORPH_OPEN, np.ones((1, cfg.open_px), np.uint8))
    # per column: from the lowest unlike pixel up to the junction, drivable labels are ignored
    has = unlike.any(axis=0) & (rows >= 0)
    lowest = h - 1 - np.argmax(unlike[::-1].astype(bool), axis=0)
    r = np.arange(h)[:, None]
    band = has[None, :] & (r > rows[None, :]) & (r <= lowest[None, :]) & (label == DRIVABLE)
    out[band] = IGNORE
    return out
