"""Global log-odds occupancy grid fed by camera rays (DESIGN §5.4, paper Eqs. 5–7).

Sign convention: log-odds ``L = log(p_occ / (1 − p_occ))``, **positive = occupied**. The paper writes
``Odd(s) = P(s=1)/P(s=0)`` with s = 1 meaning *free*, so its log-odds is our −L; Eq. 6 (an obstacle
observation, ``+K1/dis`` in our sign) and Eq. 7 (a free observation, ``−K2/dis``) are transcribed with
that flip. ``dis`` is the length of the ray (camera floor point to its end, m), floored at
``min_dist_m`` so near observations cannot blow up.

Grid layout: ``logodds[row, col]``, row 0 at the bottom (lowest y), as nav_msgs/OccupancyGrid;
cell (row, col) covers ``[x0 + col·res, x0 + (col+1)·res) × [y0 + row·res, y0 + (row+1)·res)``.

Per frame, all rays are traced in one vectorised pass: integer Bresenham from the camera's cell to
each end cell (closed form ``minor_i = ⌊(2·i·d_minor + d_major − 1) / (2·d_major)⌋``, equal cell for
cell to the textbook decision-variable loop, see :func:`bresenham_reference`). Per frame each cell is
updated **at most once**: a cell that ends an obstacle ray gets the largest ``+K1/dis`` among those rays
and no decrement this frame (a hit wins, as in OctoMap); every other traversed cell gets the largest
``K2/dis`` decrement among the rays crossing it (one frame is one measurement: 80 rays fanning out of
the camera's cell must not count as 80 observations of it). Cells nearer than a column's visible floor
(the blind zone under the camera) are not cleared. Values are clamped to [l_min, l_max].

**The band before a camera junction.** A lidar's return is exact to a centimetre; a segmenter's junction
is not: its row is off by a pixel or two, and a thin pole's junction falls in a different cell from
frame to frame, while the columns beside the pole pass through the pole's 5 cm cell to the floor
behind. With clearing up to the end cell, each frame clears whichever of the pole's cells it did not
hit, and they sink to ``l_min`` however often the network sees the pole (probed on train-split worlds:
a coat stand's cells stayed at −1.6 with 30–60 rays a frame ending on it, until the robot touched it).
So for frames that give ``end_band_m`` (the camera's; see ``frame_obstacles``' ``end_band_rows``):

- an obstacle ray leaves untouched every traversed cell whose centre lies within ``end_band_m / res``
  cells of its end cell: Thrun, Burgard and Fox's inverse range sensor model, in which the cells
  within the sensor's depth uncertainty before a hit are no evidence of free space;
- no cell within ``hit_guard_cells`` (Chebyshev, in cells) of a cell hit in the same frame is cleared
  by that frame: the cell-level jitter of the hits.

A cell is cleared as before once the frame has no hit near it. Frames without ``end_band_m`` (the
lidar's) clear up to the end cell.

Numbers with the defaults (K1 = 0.4, K2 = 0.5, min_dist 0.5 m, threshold 0.7 → L_th = 0.847):
one sighting adds at most 0.4/0.5 = 0.8 < L_th, so a single spurious obstacle never becomes credible;
a saturated cell (3.5) seen through by rays of length D drops below the threshold after
``ceil((3.5 − 0.847)/(0.5/D))`` frames (D = 2 m: 11 frames; D = 5 m: 27 frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.compiled import lazy_kernel
from floorline.mapping import cells
from floorline.mapping.errors import MappingInputError

if TYPE_CHECKING:
    from floorline.io.map_server import OccupancyMap
    from floorline.perception.obstacle_points import FrameObstacles


@dataclass(frozen=True)
class OccupancyConfig:
    """Parameters of the occupancy grid.

    Attributes:
        resolution: cell size (m).
        k_hit: K1 of Eq. 6 (log-odds · m): an obstacle end cell gets ``+k_hit / dis``.
        k_miss: K2 of Eq. 7 (log-odds · m): traversed cells get ``−k_miss / dis``.
        l_min, l_max: clamping bounds of the log-odds (OctoMap's −2.0 / +3.5).
        threshold_prob: a cell with probability above this is a credible obstacle.
        max_range_m: rays are cut here; a cut ray's end is no obstacle.
        min_dist_m: floor of ``dis`` in the increments.
        hit_guard_cells: in frames that carry ``end_band_m``, a traversed cell within this many cells
            (Chebyshev) of a cell hit in the same frame is not cleared by it: 1 is the hit cell's eight
            neighbours, a junction that moves by one cell between frames.
    """

    resolution: float = 0.05
    k_hit: float = 0.4
    k_miss: float = 0.5
    l_min: float = -2.0
    l_max: float = 3.5
    threshold_prob: float = 0.7
    max_range_m: float = 5.0
    min_dist_m: float = 0.5
    hit_guard_cells: int = 1

    def __post_init__(self) -> None:
        checks = [
            (self.resolution > 0, "resolution", "must be positive"),
            (self.k_hit > 0, "k_hit", "must be positive"),
            (self.k_miss > 0, "k_miss", "must be positive"),
            (self.l_min < 0 < self.l_max, "l_min", "needs l_min < 0 < l_max"),
            (0.5 < self.threshold_prob < 1.0, "threshold_prob", "must lie in (0.5, 1)"),
            (self.max_range_m > 0, "max_range_m", "must be positive"),
            (self.min_dist_m > 0, "min_dist_m", "must be positive"),
            (
                not isinstance(self.hit_guard_cells, bool)
                and isinstance(self.hit_guard_cells, int | np.integer)
                and self.hit_guard_cells >= 0,
                "hit_guard_cells",
                "must be an integer >= 0",
            ),
        ]
        for ok, name, msg in checks:
            if not ok:
                raise MappingInputError(f"{msg}, got {getattr(self, name)!r}", field=f"occupancy.{name}")
        if math.log(self.threshold_prob / (1 - self.threshold_prob)) >= self.l_max:
            raise MappingInputError(
                "threshold above l_max: nothing could become credible", field="occupancy.threshold_prob"
            )

    @property
    def l_threshold(self) -> float:
        """Log-odds of ``threshold_prob``."""
        return math.log(self.threshold_prob / (1.0 - self.threshold_prob))

    def frames_to_clear(self, ray_length_m: float) -> int:
        """Frames of misses by rays of length ``ray_length_m`` that take a saturated cell below the threshold."""
        step = self.k_miss / max(ray_length_m, self.min_dist_m)
        return math.ceil((self.l_max - self.l_threshold) / step)


def bresenham_reference(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Cells (x, y) of the line from (x0, y0) to (x1, y1), both included: the textbook integer loop.

    The scalar reference the vectorised tracer is tested against; works in every octant by stepping
    the major axis and mirroring the signs.
    """
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    steep = dy > dx
    dmaj, dmin = (dy, dx) if steep else (dx, dy)
    err = 2 * dmin - dmaj
    minor = 0
    out = []
    for i in range(dmaj + 1):
        out.append((x0 + sx * minor, y0 + sy * i) if steep else (x0 + sx * i, y0 + sy * minor))
        if err > 0:
            minor += 1
            err -= 2 * dmaj
        err += 2 * dmin
    return out


def bresenham_rays(
    x0: int, y0: int, x1: ArrayLike, y1: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """All cells of the lines from one start cell (x0, y0) to many end cells, in one pass.

    Returns ``(ray, i, x, y)``: flat arrays with one entry per traversed cell, ``ray`` the line's index,
    ``i`` the step along it (0 = start, ``max(|dx|, |dy|)`` = end cell); cells of a line are consecutive.
    """
    x1 = np.asarray(x1, dtype=np.int64).reshape(-1)
    y1 = np.asarray(y1, dtype=np.int64).reshape(-1)
    dx, dy = x1 - x0, y1 - y0
    adx, ady = np.abs(dx), np.abs(dy)
    steep = ady > adx
    dmaj = np.maximum(adx, ady)
    dmin = np.minimum(adx, ady)
    counts = dmaj + 1
    ray = np.repeat(np.arange(len(x1), dtype=np.int64), counts)
    starts = np.cumsum(counts) - counts
    i = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(starts, counts)
    dmaj_r, dmin_r = dmaj[ray], dmin[ray]
    minor = (2 * i * dmin_r + dmaj_r - 1) // np.maximum(2 * dmaj_r, 1)
    minor = np.where(dmaj_r > 0, minor, 0)
    sx = np.where(dx[ray] >= 0, 1, -1)
    sy = np.where(dy[ray] >= 0, 1, -1)
    st = steep[ray]
    x = x0 + sx * np.where(st, minor, i)
    y = y0 + sy * np.where(st, i, minor)
    return ray, i, x, y


class OccupancyGrid:
    """A fixed-extent log-odds grid in the map frame (see the module docstring for conventions)."""

    def __init__(
        self, origin_xy: ArrayLike, shape: tuple[int, int], config: OccupancyConfig | None = None
    ) -> None:
        self.config = config if config is not None else OccupancyConfig()
        ny, nx = (int(v) for v in shape)
        if ny <= 0 or nx <= 0:
            raise MappingInputError(f"grid shape must be positive, got {shape}", field="occupancy.shape")
        self.origin = np.asarray(origin_xy, dtype=float).reshape(2)
        self.logodds = np.zeros((ny, nx), dtype=np.float64)
        self.observed = np.zeros((ny, nx), dtype=bool)

    @classmethod
    def from_bounds(
        cls,
        bounds: tuple[float, float, float, float],
        config: OccupancyConfig | None = None,
        margin_m: float = 0.0,
    ) -> OccupancyGrid:
        """Grid covering ``(xmin, ymin, xmax, ymax)`` (m) plus ``margin_m`` on every side."""
        cfg = config if config is not None else OccupancyConfig()
        x0, y0, x1, y1 = (float(v) for v in bounds)
        if not (x1 > x0 and y1 > y0):
            raise MappingInputError(f"empty bounds {bounds}", field="occupancy.bounds")
        x0, y0, x1, y1 = x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m
        nx = math.ceil((x1 - x0) / cfg.resolution - 1e-9)
        ny = math.ceil((y1 - y0) / cfg.resolution - 1e-9)
        return cls((x0, y0), (ny, nx), cfg)

    # --- geometry ----------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.logodds.shape  # type: ignore[return-value]

    @property
    def resolution(self) -> float:
        return self.config.resolution

    def cell_of(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(rows, cols) of the cells holding (N, 2) world points; may lie outside the grid."""
        return cells.cell_of(xy, self.origin, self.resolution)

    def cell_centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) world xy of cell centres."""
        return cells.cell_centers(rows, cols, self.origin, self.resolution)

    def inside(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.bool_]:
        ny, nx = self.shape
        r, c = np.asarray(rows), np.asarray(cols)
        return (r >= 0) & (r < ny) & (c >= 0) & (c < nx)

    # --- update ------------------------------------------------------------------------------
    def update(
        self, frame: FrameObstacles, weights: ArrayLike | None = None, *, kernel: str = "auto"
    ) -> None:
        """Fold one frame's rays into the grid (all rays at once; see the module docstring).

        ``weights`` (one per ray, in [0, 1]; default 1) scale both increments: a ray the segmenter is
        unsure of moves the map less. ``kernel``: ``"numba"`` (compiled, the default when numba is
        importable) or ``"numpy"`` (the vectorised reference); both give the same cells and values.
        """
        cfg = self.config
        cam = np.asarray(frame.camera_xy, dtype=float).reshape(2)
        end = np.asarray(frame.end_xy, dtype=float).reshape(-1, 2)
        dist = np.asarray(frame.dist, dtype=float).reshape(-1)
        hit = np.asarray(frame.is_obstacle, dtype=bool).reshape(-1)
        near = getattr(frame, "near_dist", None)
        near = np.zeros(len(end)) if near is None else np.asarray(near, dtype=float).reshape(-1)
        w = np.ones(len(end)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        band_m = getattr(frame, "end_band_m", None)
        has_band = band_m is not None
        band = np.zeros(len(end)) if band_m is None else np.asarray(band_m, dtype=float).reshape(-1)
        if not (len(end) == len(dist) == len(hit) == len(near) == len(w) == len(band)):
            raise MappingInputError(
                "end_xy, dist, is_obstacle, near_dist, end_band_m and weights must have one entry per ray",
                field="frame",
            )
        if not np.all(np.isfinite(cam)):
            return None
        ok = np.isfinite(end).all(axis=1) & np.isfinite(dist) & np.isfinite(w)
        end, dist, hit, near, w = end[ok], dist[ok], hit[ok], near[ok], np.clip(w[ok], 0.0, 1.0)
        band = np.where(np.isfinite(band[ok]), np.maximum(band[ok], 0.0), 0.0)
        if len(end) == 0:
            return None
        # Cut rays at the grid's own trusted range; a cut ray ends in free space.
        long = dist > cfg.max_range_m
        if long.any():
            end = end.copy()
            end[long] = cam + (end[long] - cam) * (cfg.max_range_m / dist[long])[:, None]
            dist = np.where(long, cfg.max_range_m, dist)
            hit = hit & ~long
        r0, c0 = self.cell_of(cam)
        r1, c1 = self.cell_of(end)
        d_eff = np.maximum(dist, cfg.min_dist_m)
        inc = w * cfg.k_hit / d_eff
        dec = w * cfg.k_miss / d_eff
        # Blind zone: cells whose centre is nearer than the column's first visible floor stay
        # untouched; compared as squared distances in cells.
        near_c2 = np.maximum(near / self.resolution - 0.5, 0.0) ** 2
        # The uncleared band before a camera junction (module docstring), squared cells; 0: none.
        band_c2 = np.where(hit, (band / self.resolution) ** 2, 0.0)
        guard = int(cfg.hit_guard_cells) if has_band else 0
        # Camera position in cell units relative to the centre of its own cell.
        cam_off = (cam - self.origin) / self.resolution - np.array([c0[0] + 0.5, r0[0] + 0.5])
        use_numba = kernel == "numba" or (kernel == "auto" and _numba_kernel() is not None)
        args = (self.logodds, self.observed, int(r0[0]), int(c0[0]), float(cam_off[1]), float(cam_off[0]),
                r1.astype(np.int64), c1.astype(np.int64), hit, inc, dec, near_c2, band_c2, guard, float(cfg.l_min), float(cfg.l_max))  # fmt: skip
        if use_numba:
            fn = _numba_kernel()
            if fn is None:
                raise MappingInputError("numba is not installed", field="kernel")
            fn(*args)
        else:
            _apply_rays_numpy(*args)
        ny, nx = self.shape
        rmin, rmax = max(int(min(r0[0], r1.min())), 0), min(int(max(r0[0], r1.max())), ny - 1)
        cmin, cmax = max(int(min(c0[0], c1.min())), 0), min(int(max(c0[0], c1.max())), nx - 1)
        if rmax < rmin or cmax < cmin:
            return None
        return rmin, rmax, cmin, cmax

    # --- queries -----------------------------------------------------------------------------
    def probability(self) -> NDArray[np.float64]:
        """Occupancy probability per cell, ``1 / (1 + e^−L)`` (0.5 for never-observed cells)."""
        return 1.0 / (1.0 + np.exp(-self.logodds))

    def credible_mask(self) -> NDArray[np.bool_]:
        """Cells whose probability exceeds ``threshold_prob``: obstacles the planner should trust."""
        return self.logodds > self.config.l_threshold

    def credible_points(self) -> NDArray[np.float64]:
        """(N, 2) world xy (m) of the centres of credible cells."""
        rows, cols = np.nonzero(self.credible_mask())
        return self.cell_centers(rows, cols)

    def to_ros(self) -> OccupancyMap:
        """nav_msgs/OccupancyGrid-style map: int8 0..100 (probability × 100), −1 where never observed."""
        from floorline.io.map_server import OccupancyMap

        data = np.rint(self.probability() * 100.0).astype(np.int8)
        data[~self.observed] = -1
        return OccupancyMap(
            data=data,
            resolution=self.resolution,
            origin=(float(self.origin[0]), float(self.origin[1]), 0.0),
            occupied_thresh=self.config.threshold_prob,
        )


def _apply_rays_numpy(
    logodds, observed, r0, c0, cam_dr, cam_dc, r1, c1, hit, inc, dec, near_c2, band_c2, guard, l_min, l_max
) -> None:  # type: ignore[no-untyped-def]
    """Vectorised reference of the per-frame update (see :meth:`OccupancyGrid.update`)."""
    ny, nx = logodds.shape
    ray, i, cx, ry = bresenham_rays(c0, r0, c1, r1)
    last = i == np.maximum(np.abs(c1 - c0), np.abs(r1 - r0))[ray]
    is_hit_cell = last & hit[ray]
    d2 = (cx - c0 - cam_dc) ** 2 + (ry - r0 - cam_dr) ** 2
    in_band = (cx - c1[ray]) ** 2 + (ry - r1[ray]) ** 2 < band_c2[ray]
    seen = ((d2 >= near_c2[ray]) & ~in_band) | is_hit_cell
    keep = (ry >= 0) & (ry < ny) & (cx >= 0) & (cx < nx) & seen
    ray, cx, ry, is_hit_cell = ray[keep], cx[keep], ry[keep], is_hit_cell[keep]
    if len(ray) == 0:
        return
    # Aggregate in a scratch window around the frame's cells: one value per cell and sign.
    rmin, rmax, cmin, cmax = ry.min(), ry.max(), cx.min(), cx.max()
    wh, ww = int(rmax - rmin + 1), int(cmax - cmin + 1)
    local = (ry - rmin) * ww + (cx - cmin)
    hit_inc = np.zeros(wh * ww)
    miss_dec = np.zeros(wh * ww)
    np.maximum.at(hit_inc, local[is_hit_cell], inc[ray[is_hit_cell]])
    np.maximum.at(miss_dec, local[~is_hit_cell], dec[ray[~is_hit_cell]])
    hit_any = np.zeros(wh * ww, dtype=bool)
    hit_any[local[is_hit_cell]] = True
    if guard > 0:
        # no clearing within ``guard`` cells of this frame's hits (a square dilation of the hit cells)
        hg = np.zeros((wh + 2 * guard, ww + 2 * guard), dtype=bool)
        hr, hc = np.divmod(local[is_hit_cell], ww)
        for a in range(-guard, guard + 1):
            for b in range(-guard, guard + 1):
                hg[hr + guard + a, hc + guard + b] = True
        miss_dec[hg[guard : guard + wh, guard : guard + ww].reshape(-1)] = 0.0
    delta = np.where(hit_any, hit_inc, -miss_dec).reshape(wh, ww)
    touched = np.zeros(wh * ww, dtype=bool)
    touched[local] = True
    win = (slice(int(rmin), int(rmax) + 1), slice(int(cmin), int(cmax) + 1))
    sub = logodds[win]
    np.clip(sub + delta, l_min, l_max, out=sub)
    observed[win] |= touched.reshape(wh, ww)


def _build_apply(numba):  # type: ignore[no-untyped-def]
    """The compiled ray update (``_apply_rays_numpy``'s cells and values, tested)."""

    @numba.njit(cache=True, nogil=True)
    def apply(
        logodds,
        observed,
        r0,
        c0,
        cam_dr,
        cam_dc,
        r1,
        c1,
        hit,
        inc,
        dec,
        near_c2,
        band_c2,
        guard,
        l_min,
        l_max,
    ):  # type: ignore[no-untyped-def]
        ny, nx = logodds.shape
        n = len(r1)
        # Bounding box of all rays (clipped to the grid), for the per-frame scratch arrays.
        rmin, rmax, cmin, cmax = r0, r0, c0, c0
        for k in range(n):
            rmin = min(rmin, r1[k])
            rmax = max(rmax, r1[k])
            cmin = min(cmin, c1[k])
            cmax = max(cmax, c1[k])
        rmin, cmin = max(rmin, 0), max(cmin, 0)
        rmax, cmax = min(rmax, ny - 1), min(cmax, nx - 1)
        if rmax < rmin or cmax < cmin:
            return
        wh, ww = rmax - rmin + 1, cmax - cmin + 1
        hit_inc = np.zeros((wh, ww))
        miss_dec = np.zeros((wh, ww))
        is_hit = np.zeros((wh, ww), dtype=np.bool_)
        touched = np.zeros((wh, ww), dtype=np.bool_)
        for k in range(n):
            dx, dy = c1[k] - c0, r1[k] - r0
            adx, ady = abs(dx), abs(dy)
            steep = ady > adx
            dmaj, dmin = (ady, adx) if steep else (adx, ady)
            sx = 1 if dx >= 0 else -1
            sy = 1 if dy >= 0 else -1
            for i in range(dmaj + 1):
                # Closed-form Bresenham (the same cells as ``bresenham_rays``).
                minor = (2 * i * dmin + dmaj - 1) // (2 * dmaj) if dmaj > 0 else 0
                if steep:
                    x, y = c0 + sx * minor, r0 + sy * i
                else:
                    x, y = c0 + sx * i, r0 + sy * minor
                if y < rmin or y > rmax or x < cmin or x > cmax:
                    continue
                end_hit = i == dmaj and hit[k]
                if not end_hit:
                    d2 = (x - c0 - cam_dc) ** 2 + (y - r0 - cam_dr) ** 2
                    if d2 < near_c2[k]:
                        continue
                    if (x - c1[k]) ** 2 + (y - r1[k]) ** 2 < band_c2[k]:
                        continue
                ly, lx = y - rmin, x - cmin
                touched[ly, lx] = True
                if end_hit:
                    is_hit[ly, lx] = True
                    if inc[k] > hit_inc[ly, lx]:
                        hit_inc[ly, lx] = inc[k]
                elif dec[k] > miss_dec[ly, lx]:
                    miss_dec[ly, lx] = dec[k]
        if guard > 0:
            # no clearing within ``guard`` cells of this frame's hits
            for a in range(wh):
                for b in range(ww):
                    if is_hit[a, b]:
                        for da in range(max(a - guard, 0), min(a + guard, wh - 1) + 1):
                            for db in range(max(b - guard, 0), min(b + guard, ww - 1) + 1):
                                miss_dec[da, db] = 0.0
        for a in range(wh):
            for b in range(ww):
                if touched[a, b]:
                    v = logodds[rmin + a, cmin + b] + (hit_inc[a, b] if is_hit[a, b] else -miss_dec[a, b])
                    logodds[rmin + a, cmin + b] = min(max(v, l_min), l_max)
                    observed[rmin + a, cmin + b] = True

    return apply


#: the compiled kernel, or None without numba (``floorline.compiled``)
_numba_kernel = lazy_kernel(_build_apply)
