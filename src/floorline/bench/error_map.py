"""The paper's 1-pixel error (Eq. 10): how far the floor point moves when the obstacle pixel is off by one.

For each pixel (x, y) below the horizon, d(x, y) is the distance of its floor point from the robot
(the ``base_link`` origin, in the floor plane); the 1-pixel error there is the mean over its 8
neighbours (m, n) of |d(x, y) − d(m, n)|. Neighbours that see no floor (at or above the horizon) or lie
outside the image are left out of the mean. The paper reports, for h = 0.4 m and θ = 40°, a mean under
5 cm within 4 m (its Figs. 10 and 11).

Pixels are those of the undistorted image (intrinsics K of the rig's camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from floorline.geometry.camera import PinholeCamera, backproject_to_floor, horizon_row
from floorline.geometry.transforms import T_base_optical


@dataclass(frozen=True)
class ErrorMap:
    """Result of :func:`compute_error_map` (distances and errors in m, H×W, NaN where no floor is seen)."""

    distance: NDArray[np.float64]
    error: NDArray[np.float64]
    curve: list[tuple[float, float]]  # (bin centre distance, mean error) in m
    mean_error_within_4m: float
    height_m: float
    tilt_rad: float
    horizon_row: float


def floor_distance_map(camera: PinholeCamera, T_base_opt: NDArray[np.float64]) -> NDArray[np.float64]:
    """H×W distance (m) from the base_link origin to the floor point each pixel sees; NaN above the horizon."""
    vv, uu = np.mgrid[0 : camera.height, 0 : camera.width]
    uv = np.column_stack([uu.ravel(), vv.ravel()]).astype(np.float64)
    pts, valid = backproject_to_floor(camera.undistorted(), T_base_opt, uv)
    d = np.hypot(pts[:, 0], pts[:, 1])
    d[~valid] = np.nan
    return d.reshape(camera.height, camera.width)


def one_pixel_error(distance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Eq. 10 on an H×W distance map: mean over the valid 8-neighbours of |d − d_neighbour| (NaN if none)."""
    h, w = distance.shape
    pad = np.pad(distance, 1, constant_values=np.nan)
    total = np.zeros((h, w))
    count = np.zeros((h, w))
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            nb = pad[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
            diff = np.abs(distance - nb)
            ok = ~np.isnan(diff)
            total[ok] += diff[ok]
            count[ok] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        err = total / count
    err[(count == 0) | np.isnan(distance)] = np.nan
    return err


def error_curve(
    distance: NDArray[np.float64], error: NDArray[np.float64], bin_m: float = 0.1, max_m: float = 8.0
) -> list[tuple[float, float]]:
    """Mean 1-pixel error per distance bin ``[k·bin_m, (k+1)·bin_m)`` up to ``max_m``; empty bins left out."""
    ok = ~np.isnan(distance) & ~np.isnan(error) & (distance < max_m)
    d, e = distance[ok], error[ok]
    k = np.floor(d / bin_m).astype(np.int64)
    n = int(k.max()) + 1 if k.size else 0
    sums = np.bincount(k, weights=e, minlength=n)
    cnts = np.bincount(k, minlength=n)
    return [((i + 0.5) * bin_m, float(sums[i] / cnts[i])) for i in range(n) if cnts[i] > 0]


def compute_error_map(
    camera: PinholeCamera,
    height_m: float = 0.4,
    tilt_rad: float = math.radians(40.0),
    forward_m: float = 0.0,
    bin_m: float = 0.1,
    max_m: float = 8.0,
) -> ErrorMap:
    """The 1-pixel error map and curve of a camera ``height_m`` above the floor pitched down by ``tilt_rad``."""
    T = T_base_optical(height_m, tilt_rad, forward_m)
    d = floor_distance_map(camera, T)
    e = one_pixel_error(d)
    within = ~np.isnan(e) & (d <= 4.0)
    mean4 = float(e[within].mean()) if within.any() else float("nan")
    return ErrorMap(
        d, e, error_curve(d, e, bin_m, max_m), mean4, height_m, tilt_rad, horizon_row(camera, tilt_rad)
    )


def save_map_png(result: ErrorMap, path: str | Path, vmax_cm: float | None = None) -> None:
    """Colour-mapped error (cm) per pixel, sky (no floor) masked grey, horizon marked.

    ``vmax_cm`` defaults to the 99th percentile of the errors within 8 m, so the near-horizon blow-up
    does not wash out the colours of the floor that matters.
    """
    if vmax_cm is None:
        near = result.error[~np.isnan(result.error) & (result.distance <= 8.0)]
        vmax_cm = float(np.percentile(near, 99) * 100.0) if near.size else 1.0
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    import matplotlib as mpl

    cmap = mpl.colormaps["viridis"].with_extremes(bad="0.6")
    im = ax.imshow(np.ma.masked_invalid(result.error * 100.0), cmap=cmap, vmin=0.0, vmax=vmax_cm)
    h = result.error.shape[0]
    if 0 <= result.horizon_row <= h - 1:
        ax.axhline(result.horizon_row, color="w", lw=0.8, ls="--")
    cs = ax.contour(result.distance, levels=[0.5, 1, 2, 3, 4, 6], colors="w", linewidths=0.6)
    ax.clabel(cs, fmt="%g m", fontsize=7)
    ax.set_title(
        f"1-pixel error (Eq. 10), h = {result.height_m:.2f} m, θ = {math.degrees(result.tilt_rad):.0f}°; "
        f"mean within 4 m = {100 * result.mean_error_within_4m:.2f} cm"
    )
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    fig.colorbar(im, ax=ax, label="error (cm)", shrink=0.8)
    fig.savefig(str(path))


def save_curve_png(result: ErrorMap, path: str | Path) -> None:
    """Mean 1-pixel error against distance (the paper's Fig. 11), with the paper's 5 cm line."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if result.curve:
        c = np.array(result.curve)
        ax.plot(c[:, 0], c[:, 1] * 100.0, "o-", ms=3)
    ax.axhline(5.0, color="r", ls="--", lw=0.8, label="paper: < 5 cm within 4 m")
    ax.axvline(4.0, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("distance from robot (m)")
    ax.set_ylabel("mean 1-pixel error (cm)")
    ax.set_title(f"h = {result.height_m:.2f} m, θ = {math.degrees(result.tilt_rad):.0f}°")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(str(path))
