"""The layered costmap (DESIGN §8, after Nav2's costmap_2d): one object that the global planner, the
local planner's lateral bounds and the controller's clearance all read.

Layers, composed on one *master* grid (``CostmapConfig.resolution``, default 0.05 m, origin and
extent of the prior map):

1. **static**: the prior map's walls and unknown cells at the prior map's *own* resolution (≤ 0.05 m
   for every shipped map; Nav2's warehouse map is 0.03 m). Its Euclidean distance field is computed
   once, at construction, and sampled onto the master grid once.
2. **obstacles**: the log-odds occupancy (:class:`~floorline.mapping.occupancy.OccupancyGrid`) in a
   *rolling window* of ``window_m`` around the robot, as Nav2's local costmap: memory and time do not
   grow with the map. When the robot nears the window's edge the window is moved by whole cells,
   keeping what overlaps; what falls outside is forgotten (an obstacle is seen again when the robot
   returns).
3. **denoise**: credible cells with fewer than ``denoise_min_group`` cells in their 8-connected group
   are dropped (Nav2's DenoiseLayer: single speckles from a mis-segmented pixel never block a door),
   unless their log-odds has reached ``denoise_keep_logodds`` (off by default, as Nav2's purely
   geometric filter; e.g. 2.5 keeps a cell seen again and again even alone: a thin post fills one
   5 cm cell. Off in the base config; the lidar's profile keeps a lone cell from 1.5, so that the
   padding below sees a pole).
4. **thin-obstacle padding** (off by default; the lidar turns it on): a planar scan cuts an object
   at one height, and a credible cell with at most ``thin_max_cells`` credible cells within
   ``thin_window_m`` is most likely a *pole* (a floor lamp's, a coat stand's, a pedestal table's),
   whose base lies below the scan plane and reaches farther than the pole. Such cells count as
   discs of ``thin_pad_m``: their distance field is ``max(d_thin − thin_pad_m, 0)``. A cell within
   ``thin_wall_m`` of the static layer's walls is a wall the scan sees, not a pole: a wall met at a
   grazing angle returns sparse, lone hits, and padding them would narrow every corridor. The
   camera modes pad as well since round 9: a lone cell there is most often a pole the network saw,
   while the base beside it is missed in some columns. With ``thin_isolation_m`` (the lidar's
   profile, round 18) only *isolated* cells count in the window, those with few credible cells
   within that distance: a big object's outline beside a pole (a capsule 0.3 m from a lamp) is not
   another leg of the same furniture, and no longer hides the pole, while a chair's legs, each
   isolated, still count against each other.
   The padding is a guess, and four table legs are lone cells too: when it alone leaves no route, the
   navigator's recovery suspends it (:meth:`LayeredCostmap.suspend_padding`) for a stretch; thin
   cells then keep ``suspended_pad_m`` (the lidar's 0.10 m since round 30), a base's margin
   without the full guess.
   **Compact groups** (``compact_pad_m``, off by default): every credible cell of a small group
   (bounding box ≤ ``compact_max_m``, fragments ``compact_link_m`` apart linked) counts as a disc
   of that radius, for objects wider above or below the scan plane than where it cuts them (a
   potted plant's foliage over its pot). Walls' own hits (``thin_wall_m``) are left alone, and a
   suspension leaves them ``suspended_compact_pad_m``.
5. **inflation**: from the distance ``d`` to the nearest lethal cell centre (static or obstacle),
   Nav2's cost: ``LETHAL`` (254) inside the lethal radius (robot radius + ``lethal_margin_m``), then
   ``252 · exp(−k (d − r_lethal))`` out to ``inflation_radius_m``, 0 beyond.

**Incremental.** A frame changes the credible set only where its rays went. The obstacle distance
field is recomputed only in the bounding box of the cells whose (denoised) credible state changed,
grown by ``max_distance_m`` (cells whose capped distance can change) and read from a region grown by
twice that (the sources those cells can see); nothing is recomputed over the whole map per cycle.
Distances are capped at ``max_distance_m``: beyond it every consumer treats space as open.

**Clearance semantics.** ``clearance(xy)`` is the distance (m) from a world point to the nearest
lethal cell *centre*, bilinearly interpolated between cell centres — the same quantity the planners
used with obstacle *points* (cell centres) before, so every planner judges a gap the same way:
the global A* treats ``clearance < r_lethal`` as lethal, the local planner's rough path treats it as
infeasible, and its bounds keep ``radius + buffer`` where there is room, ``r_lethal`` where not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from floorline.compiled import lazy_kernel
from floorline.mapping import cells
from floorline.mapping.errors import MappingInputError
from floorline.mapping.occupancy import OccupancyConfig, OccupancyGrid
from floorline.mapping.prior_map import PriorMap

if TYPE_CHECKING:
    from floorline.perception.obstacle_points import FrameObstacles

#: Nav2's cost values (nav2_costmap_2d/cost_values.hpp).
LETHAL = 254
INSCRIBED = 253
MAX_NON_OBSTACLE = 252
FREE = 0


@dataclass(frozen=True)
class CostmapConfig:
    """Costmap parameters (SI units).

    Attributes:
        resolution: master grid cell (m) of the obstacle layer and the composed cost.
        window_m: side of the rolling window of the dynamic layers (m).
        recenter_fraction: the window moves when the robot is farther than this fraction of the
            window's side from its centre.
        robot_radius_m: the robot's disc (m).
        lethal_margin_m: the lethal radius is ``robot_radius_m + lethal_margin_m``: a centre closer
            than that to an obstacle cell centre is a collision for every planner (the half cell
            between a cell centre and its surface is inside this margin's budget).
        inflation_radius_m: distance (m) beyond which the inflation cost is 0.
        cost_scaling: k of the exponential decay (1/m); Nav2's ``cost_scaling_factor``.
        max_distance_m: distance fields are capped here (m); must cover the local planner's d0.
        denoise_min_group: credible 8-connected groups smaller than this are dropped (1: off).
        denoise_keep_logodds: ... unless a cell's log-odds is at least this (p ≈ 0.92 at 2.5; inf: off).
        thin_pad_m: a thin credible cell (see the module docstring) counts as a disc of this radius
            (m); 0: off.
        suspended_pad_m: the pad (m) thin cells keep while a recovery has suspended the padding
            (:meth:`LayeredCostmap.suspend_padding`); 0: none, the cells count as they are. A pole's
            base is still there while the guess is off; a smaller disc keeps the robot's body off a
            lamp's base without shutting the gaps between table legs that the suspension is for.
        compact_pad_m: the credible cells of a *compact* 8-connected group, one whose bounding box
            has no side longer than ``compact_max_m``, count as discs of this radius (m); 0: off.
            A planar scan cuts an object at one height: a potted plant's foliage or a small table's
            top reaches beyond the ring the scan sees, and only a small object's cut is likely to
            be so much smaller than the object. Cells nearer a static wall than ``thin_wall_m``
            are left alone (a wall's own hits), and the padding is off while it is suspended.
        suspended_compact_pad_m: the pad (m) compact cells keep while the padding is suspended
            (0: none, the cells count as they are), as ``suspended_pad_m`` for thin cells: a pole
            whose scan cut spans a few cells is compact rather than thin.
        compact_max_m: the longest bounding-box side (m) of a group that counts as compact.
        compact_link_m: for the compact test, credible cells with no more than this gap (m) between
            them belong to one group: a wall seen from afar returns hits a beam spacing apart, and
            its fragments must not each count as a small object.
        thin_max_cells: a credible cell is thin when at most this many credible cells (itself
            included) lie in the square of side ``thin_window_m`` around it.
        thin_window_m: side of that square (m).
        thin_wall_m: a credible cell whose centre is nearer than this (m) to a static wall cell
            centre is never thin (0: no such test).
        thin_isolation_m: > 0: only *isolated* credible cells count towards ``thin_max_cells`` in
            the window, those with at most ``thin_max_cells`` credible cells in the square of
            half side ``thin_isolation_m`` (m) around them. A larger object's outline near a pole
            (a capsule 0.3 m from a lamp) then no longer hides the pole, while a chair's other legs
            still count. 0: every credible cell counts (the window test alone).
        occupancy: the obstacle layer's log-odds parameters (its resolution is ``resolution``).
    """

    resolution: float = 0.05
    window_m: float = 14.0
    recenter_fraction: float = 0.2
    robot_radius_m: float = 0.2
    lethal_margin_m: float = 0.03
    inflation_radius_m: float = 1.0
    cost_scaling: float = 3.0
    max_distance_m: float = 1.2
    denoise_min_group: int = 2
    denoise_keep_logodds: float = math.inf
    thin_pad_m: float = 0.0
    suspended_pad_m: float = 0.0
    compact_pad_m: float = 0.0
    suspended_compact_pad_m: float = 0.0
    compact_max_m: float = 0.45
    compact_link_m: float = 0.10
    thin_max_cells: int = 2
    thin_window_m: float = 0.35
    thin_wall_m: float = 0.0
    thin_isolation_m: float = 0.0
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)

    def __post_init__(self) -> None:
        checks = (
            (self.resolution > 0 and math.isfinite(self.resolution), "resolution", "must be positive"),
            (self.window_m >= 4 * self.resolution, "window_m", "must hold a few cells"),
            (0 < self.recenter_fraction < 0.5, "recenter_fraction", "must be in (0, 0.5)"),
            (self.robot_radius_m > 0, "robot_radius_m", "must be positive"),
            (self.lethal_margin_m >= 0, "lethal_margin_m", "must be >= 0"),
            (self.inflation_radius_m >= 0, "inflation_radius_m", "must be >= 0"),
            (self.cost_scaling > 0, "cost_scaling", "must be positive"),
            (self.max_distance_m > self.lethal_radius_m, "max_distance_m", "must exceed the lethal radius"),
            (self.denoise_min_group >= 1, "denoise_min_group", "must be >= 1"),
            (0 <= self.thin_pad_m < self.max_distance_m, "thin_pad_m", "must be in [0, max_distance_m)"),
            (
                0 <= self.suspended_pad_m <= self.thin_pad_m,
                "suspended_pad_m",
                f"must be in [0, thin_pad_m = {self.thin_pad_m}]",
            ),
            (
                0 <= self.compact_pad_m < self.max_distance_m,
                "compact_pad_m",
                "must be in [0, max_distance_m)",
            ),
            (
                0 <= self.suspended_compact_pad_m <= self.compact_pad_m,
                "suspended_compact_pad_m",
                f"must be in [0, compact_pad_m = {self.compact_pad_m}]",
            ),
            (
                0 < self.compact_max_m < self.window_m and math.isfinite(self.compact_max_m),
                "compact_max_m",
                "must be in (0, window_m)",
            ),
            (
                0 <= self.compact_link_m < self.compact_max_m,
                "compact_link_m",
                "must be in [0, compact_max_m)",
            ),
            (self.thin_max_cells >= 1, "thin_max_cells", "must be >= 1"),
            (
                self.thin_window_m > 0 and math.isfinite(self.thin_window_m),
                "thin_window_m",
                "must be positive",
            ),
            (0 <= self.thin_wall_m < self.max_distance_m, "thin_wall_m", "must be in [0, max_distance_m)"),
            (
                0 <= self.thin_isolation_m < 0.5 * self.thin_window_m,
                "thin_isolation_m",
                "must be in [0, thin_window_m / 2)",
            ),
        )
        for ok, name, why in checks:
            if not ok:
                raise MappingInputError(f"{why}, got {getattr(self, name)}", field=f"costmap.{name}")

    @property
    def lethal_radius_m(self) -> float:
        return self.robot_radius_m + self.lethal_margin_m


def inflation_cost(d: ArrayLike, config: CostmapConfig) -> NDArray[np.uint8]:
    """Nav2 inflation cost of distances ``d`` (m) to the nearest lethal cell centre."""
    d = np.asarray(d, dtype=float)
    r = config.lethal_radius_m
    decay = MAX_NON_OBSTACLE * np.exp(-config.cost_scaling * np.maximum(d - r, 0.0))
    cost = np.where(d > config.inflation_radius_m, FREE, np.rint(decay))
    cost = np.where(d < r, LETHAL, cost)
    return cost.astype(np.uint8)


def _bilinear(field_: NDArray[np.float32], origin: NDArray[np.float64], res: float,
              xy: NDArray[np.float64], outside: float) -> NDArray[np.float64]:  # fmt: skip
    """Bilinear interpolation of a cell-centred field at world points; ``outside`` beyond the grid.

    The planner asks this some 16 times a cycle, for up to 51 × 81 points; the compiled kernel
    (numba) takes 0.05 ms for 4131 points where numpy's dozen array passes take 0.3 ms, and 1.5 µs
    for one point against 37 µs (2-core AMD EPYC, under load). Both do the same float64 operations in the same
    order, so they agree bit for bit (tested): the episodes do not depend on which one ran.
    """
    kernel = _bilinear_kernel()
    if kernel is None:  # pragma: no cover - numba is a dependency
        return _bilinear_numpy(field_, origin, res, xy, outside)
    return kernel(field_, float(origin[0]), float(origin[1]), float(res),
                  np.ascontiguousarray(xy, dtype=np.float64), float(outside))  # fmt: skip


def _bilinear_numpy(field_: NDArray[np.float32], origin: NDArray[np.float64], res: float,
                    xy: NDArray[np.float64], outside: float) -> NDArray[np.float64]:  # fmt: skip
    """:func:`_bilinear` in numpy (the reference the compiled kernel is tested against)."""
    ny, nx = field_.shape
    u = (xy[:, 0] - origin[0]) / res - 0.5
    v = (xy[:, 1] - origin[1]) / res - 0.5
    ok = np.isfinite(u) & np.isfinite(v) & (u >= -0.5) & (v >= -0.5) & (u <= nx - 0.5) & (v <= ny - 0.5)
    out = np.full(len(xy), outside, dtype=float)
    if not ok.any():
        return out
    u, v = np.clip(u[ok], 0, nx - 1), np.clip(v[ok], 0, ny - 1)
    c0 = np.minimum(np.floor(u).astype(np.int64), max(nx - 2, 0))
    r0 = np.minimum(np.floor(v).astype(np.int64), max(ny - 2, 0))
    c1, r1 = np.minimum(c0 + 1, nx - 1), np.minimum(r0 + 1, ny - 1)
    fu, fv = u - c0, v - r0
    f00, f01 = field_[r0, c0], field_[r0, c1]
    f10, f11 = field_[r1, c0], field_[r1, c1]
    out[ok] = (f00 * (1 - fu) + f01 * fu) * (1 - fv) + (f10 * (1 - fu) + f11 * fu) * fv
    return out


def _build_bilinear(numba):  # type: ignore[no-untyped-def]
    @numba.njit(cache=True, nogil=True)
    def bilinear(field_, ox, oy, res, xy, outside):  # type: ignore[no-untyped-def]
        ny, nx = field_.shape
        out = np.empty(xy.shape[0])
        c_hi, r_hi = max(nx - 2, 0), max(ny - 2, 0)
        for k in range(xy.shape[0]):
            u = (xy[k, 0] - ox) / res - 0.5
            v = (xy[k, 1] - oy) / res - 0.5
            inside = np.isfinite(u) and np.isfinite(v) and u >= -0.5 and v >= -0.5
            if not (inside and u <= nx - 0.5 and v <= ny - 0.5):
                out[k] = outside
                continue
            u = min(max(u, 0.0), nx - 1.0)
            v = min(max(v, 0.0), ny - 1.0)
            c0 = min(int(np.floor(u)), c_hi)
            r0 = min(int(np.floor(v)), r_hi)
            c1, r1 = min(c0 + 1, nx - 1), min(r0 + 1, ny - 1)
            fu, fv = u - c0, v - r0
            f00, f01 = np.float64(field_[r0, c0]), np.float64(field_[r0, c1])
            f10, f11 = np.float64(field_[r1, c0]), np.float64(field_[r1, c1])
            out[k] = (f00 * (1 - fu) + f01 * fu) * (1 - fv) + (f10 * (1 - fu) + f11 * fu) * fv
        return out

    return bilinear


#: the compiled :func:`_bilinear` (``floorline.compiled``)
_bilinear_kernel = lazy_kernel(_build_bilinear)


def _capped_edt(sources: NDArray[np.bool_], res: float, cap: float) -> NDArray[np.float32]:
    """Distance (m) from each cell centre to the nearest ``True`` cell centre, capped at ``cap``.

    OpenCV's exact Euclidean transform (``DIST_MASK_PRECISE``, Felzenszwalb–Huttenlocher), equal to
    ``scipy.ndimage.distance_transform_edt`` to float32 precision (tested) and ~2.5× faster here.
    """
    import cv2

    if not sources.any():
        return np.full(sources.shape, cap, dtype=np.float32)
    d = cv2.distanceTransform((~sources).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # OpenCV's last step (the square root) is not bit-reproducible: on some widths the same input
    # gives results one float32 ulp apart from call to call, depending on the buffers' alignment
    # (measured: 168 of 300 calls on a 97 x 133 grid). One ulp of clearance changed a robot's speed
    # and, in obstacle fields, the episode's outcome from run to run (BENCHMARKS, round 15). The
    # squared distance between cell centres is an integer (in cells²), so it is recovered exactly
    # and its root taken again with numpy's correctly rounded sqrt. In place and in float32 (0.1 ms
    # on a 280² window; float64 cost 1 ms): capped first, d² stays below 2^20, where a float32 square
    # one ulp off still rounds to the right integer.
    cap_cells = cap / res + 1.5
    if cap_cells * cap_cells >= 2.0**20:
        d2 = np.rint(np.square(d, dtype=np.float64))
        return np.minimum(np.sqrt(d2).astype(np.float32) * np.float32(res), np.float32(cap))
    np.minimum(d, np.float32(cap_cells), out=d)
    np.multiply(d, d, out=d)
    np.rint(d, out=d)
    np.sqrt(d, out=d)
    d *= np.float32(res)
    return np.minimum(d, np.float32(cap), out=d)


def _pad_thin(
    d: NDArray[np.float32],
    thin: NDArray[np.bool_],
    res: float,
    cap: float,
    pad: float,
    keep: tuple[slice, slice] | None = None,
) -> None:
    """In place: ``d = min(d, max(d_thin − pad, 0))``, ``d_thin`` the distance (m) to the nearest
    ``thin`` cell centre capped at ``cap + pad``, so that each thin cell acts as a disc of ``pad``.
    ``keep``: only this part of ``d`` is wanted (the caller discards the rest, which is then left
    as it may be); None: all of it.

    A frame holds some ten thin cells in a 200² block, so the compiled kernel stamps each one's disc
    (radius ``cap + pad``) instead of a second distance transform over the block: 0.14 ms a call
    against 0.99 ms (a lidar field episode under load, cProfile). Both give ``min(sqrt(k)·res, cap + pad)`` in float32 for a squared distance of ``k``
    cells² (what :func:`_capped_edt` recovers exactly), so they agree bit for bit (tested).
    """
    kernel = _thin_kernel()
    if kernel is None:  # pragma: no cover - numba is a dependency
        _pad_thin_numpy(d, thin, res, cap, pad)
        return
    ny, nx = d.shape
    (r_lo, r_hi), (c_lo, c_hi) = (0, ny), (0, nx)
    if keep is not None:
        (r_lo, r_hi), (c_lo, c_hi) = keep[0].indices(ny)[:2], keep[1].indices(nx)[:2]
    rows, cols = np.nonzero(thin)
    kernel(d, rows.astype(np.int64), cols.astype(np.int64), np.float32(res), np.float32(cap + pad),
           np.float32(pad), math.ceil((cap + pad) / res) + 1, r_lo, r_hi, c_lo, c_hi)  # fmt: skip


def _pad_thin_numpy(
    d: NDArray[np.float32], thin: NDArray[np.bool_], res: float, cap: float, pad: float
) -> None:
    """:func:`_pad_thin` through a second distance transform (the reference the kernel is tested
    against). Distances to thin cells are taken up to cap + pad, so that after padding they still
    reach the cap."""
    d_thin = _capped_edt(thin, res, cap + pad)
    np.minimum(d, np.maximum(d_thin - np.float32(pad), np.float32(0.0)), out=d)


def _build_thin(numba):  # type: ignore[no-untyped-def]
    @numba.njit(cache=True, nogil=True)
    def pad_thin(d, rows, cols, res32, capp32, pad32, radius, r_lo, r_hi, c_lo, c_hi):  # type: ignore[no-untyped-def]
        # rows r_lo..r_hi-1 and columns c_lo..c_hi-1 are the part of d the caller keeps
        zero = np.float32(0.0)
        # Beyond every disc the reference's d_thin is cap + pad: d meets at most cap + pad − pad.
        far = max(capp32 - pad32, zero)
        for r in range(r_lo, r_hi):
            for c in range(c_lo, c_hi):
                if far < d[r, c]:
                    d[r, c] = far
        # One disc's values, once per call (the same for every source): a source then costs a
        # comparison per cell, not a square root.
        side = 2 * radius + 1
        disc = np.empty((side, side), dtype=np.float32)
        for i in range(side):
            dr = i - radius
            for j in range(side):
                dc = j - radius
                # float32 throughout, each operation rounded once, as numpy's on the reference
                v = np.float32(np.sqrt(np.float32(dr * dr + dc * dc))) * res32
                if capp32 < v:
                    v = capp32
                v = v - pad32
                if v < zero:
                    v = zero
                disc[i, j] = v
        for k in range(rows.shape[0]):
            r0, c0 = rows[k], cols[k]
            for r in range(max(r0 - radius, r_lo), min(r0 + radius + 1, r_hi)):
                i = r - r0 + radius
                for c in range(max(c0 - radius, c_lo), min(c0 + radius + 1, c_hi)):
                    v = disc[i, c - c0 + radius]
                    if v < d[r, c]:
                        d[r, c] = v

    return pad_thin


#: the compiled :func:`_pad_thin` (``floorline.compiled``)
_thin_kernel = lazy_kernel(_build_thin)


def _box_count(mask: NDArray[np.bool_], side: int) -> NDArray[np.float32]:
    """Number of ``True`` cells in the ``side`` × ``side`` square centred on each cell (cells beyond the
    edge count as False): OpenCV's unnormalised box filter, exact integers in float32 and about 3×
    faster here than ``scipy.ndimage.uniform_filter`` (tested against a brute-force count)."""
    import cv2

    src = np.ascontiguousarray(mask, dtype=np.uint8)
    return cv2.boxFilter(src, cv2.CV_32F, (side, side), normalize=False, borderType=cv2.BORDER_CONSTANT)


@dataclass(frozen=True)
class UpdateStats:
    """What one :meth:`LayeredCostmap.update` did: cells whose credible state changed, the
    recomputed region's cell count, and whether the window moved."""

    changed_cells: int
    recomputed_cells: int
    recentered: bool


class LayeredCostmap:
    """Static + obstacle + denoise + inflation layers (see the module docstring)."""

    def __init__(self, prior: PriorMap, config: CostmapConfig | None = None,
                 start_xy: ArrayLike | None = None) -> None:  # fmt: skip
        cfg = config if config is not None else CostmapConfig()
        if cfg.occupancy.resolution != cfg.resolution:
            cfg = replace(cfg, occupancy=replace(cfg.occupancy, resolution=cfg.resolution))
        self.config = cfg
        fine = prior.fine_grid()
        # --- static layer, at the prior map's own resolution -------------------------------------
        self.static_resolution = float(fine.resolution)
        self.static_origin = np.asarray(fine.origin, dtype=float)
        self.static_blocked = fine.blocked
        # Beyond the map's edge nothing is known: the edge itself is treated as blocked.
        padded = np.pad(self.static_blocked, 1, constant_values=True)
        self._static_dist = _capped_edt(padded, self.static_resolution, cfg.max_distance_m)[1:-1, 1:-1]
        # --- master grid over the prior map's extent --------------------------------------------
        ny_s, nx_s = self.static_blocked.shape
        width = nx_s * self.static_resolution
        height = ny_s * self.static_resolution
        self.resolution = cfg.resolution
        self.origin = self.static_origin.copy()
        self.shape = (
            max(1, math.ceil(height / cfg.resolution - 1e-9)),
            max(1, math.ceil(width / cfg.resolution - 1e-9)),
        )
        # Sampled a band of rows at a time: peak memory stays a few MB whatever the map's size.
        self._static_master = np.empty(self.shape, dtype=np.float32)
        ny, nx = self.shape
        band = max(1, 200_000 // nx)
        cols_ = np.arange(nx)
        for r0 in range(0, ny, band):
            rr = np.arange(r0, min(r0 + band, ny))
            centres = cells.cell_centers(
                np.repeat(rr, nx), np.tile(cols_, len(rr)), self.origin, self.resolution
            )
            self._static_master[rr[0] : rr[-1] + 1] = self._static_clearance(centres).reshape(len(rr), nx)
        # --- dynamic layers in the rolling window -----------------------------------------------
        self._pad_suspended = False
        self.window_cells = max(4, round(cfg.window_m / cfg.resolution))
        self._win_rc = np.zeros(2, dtype=np.int64)  # master (row, col) of the window's cell (0, 0)
        self.obstacles = OccupancyGrid(self.origin, (self.window_cells, self.window_cells), cfg.occupancy)
        self._credible = np.zeros((self.window_cells,) * 2, dtype=bool)
        self._dyn_dist = np.full((self.window_cells,) * 2, cfg.max_distance_m, dtype=np.float32)
        self._static_win = np.zeros((self.window_cells,) * 2, dtype=np.float32)
        centre = (
            np.asarray(start_xy, dtype=float)
            if start_xy is not None
            else self.origin + 0.5 * np.array([width, height])
        )
        self._place_window(centre, keep=False)

    # --- geometry ---------------------------------------------------------------------------------
    @property
    def window_origin(self) -> NDArray[np.float64]:
        """World xy (m) of the window's lower-left corner."""
        return self.origin + self._win_rc[::-1] * self.resolution

    @property
    def window_bounds(self) -> tuple[float, float, float, float]:
        x0, y0 = self.window_origin
        side = self.window_cells * self.resolution
        return (float(x0), float(y0), float(x0 + side), float(y0 + side))

    def _static_clearance(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        return _bilinear(self._static_dist, self.static_origin, self.static_resolution, xy, 0.0)

    def _place_window(self, centre_xy: NDArray[np.float64], keep: bool = True) -> bool:
        """Move the window so it is centred on ``centre_xy`` (whole master cells); keep the overlap."""
        half = self.window_cells // 2
        c = np.floor((np.asarray(centre_xy, dtype=float) - self.origin) / self.resolution).astype(np.int64)
        new_rc = np.array([c[1] - half, c[0] - half], dtype=np.int64)
        shift = new_rc - self._win_rc
        if keep and not shift.any():
            return False
        n = self.window_cells
        lo = np.zeros((n, n))
        obs = np.zeros((n, n), dtype=bool)
        cred = np.zeros((n, n), dtype=bool)
        if keep:
            dr, dc = int(shift[0]), int(shift[1])
            src = (slice(max(dr, 0), n + min(dr, 0)), slice(max(dc, 0), n + min(dc, 0)))
            dst = (slice(max(-dr, 0), n + min(-dr, 0)), slice(max(-dc, 0), n + min(-dc, 0)))
            lo[dst] = self.obstacles.logodds[src]
            obs[dst] = self.obstacles.observed[src]
            cred[dst] = self._credible[src]
        self._win_rc = new_rc
        self.obstacles.logodds = lo
        self.obstacles.observed = obs
        self.obstacles.origin = self.window_origin.copy()
        self._credible = cred
        self._static_win = self._static_in_window()
        self._recompute_dist(None)
        return True

    def _static_in_window(self) -> NDArray[np.float32]:
        """The static layer's distance field (master grid) under the window; 0 off the map."""
        n = self.window_cells
        out = np.zeros((n, n), dtype=np.float32)
        r0, c0 = (int(v) for v in self._win_rc)
        ny, nx = self.shape
        rs, cs = slice(max(r0, 0), min(r0 + n, ny)), slice(max(c0, 0), min(c0 + n, nx))
        if rs.stop > rs.start and cs.stop > cs.start:
            out[rs.start - r0 : rs.stop - r0, cs.start - c0 : cs.stop - c0] = self._static_master[rs, cs]
        return out

    # --- update -----------------------------------------------------------------------------------
    def update(self, rays: FrameObstacles | None, robot_xy: ArrayLike,
               weights: ArrayLike | None = None) -> UpdateStats:  # fmt: skip
        """Fold one frame's rays (or none) into the obstacle layer and refresh the derived layers.

        ``robot_xy`` (m, map frame) keeps the window around the robot; ``weights`` (per ray, 0..1)
        scale the log-odds increments (the segmenter's confidence).
        """
        cfg = self.config
        robot_xy = np.asarray(robot_xy, dtype=float).reshape(2)
        recentered = False
        centre = self.window_origin + 0.5 * self.window_cells * self.resolution
        if (
            np.all(np.isfinite(robot_xy))
            and np.max(np.abs(robot_xy - centre)) > cfg.recenter_fraction * cfg.window_m
        ):
            recentered = self._place_window(robot_xy)
        if rays is None:
            return self._refresh(recentered)
        touched = self.obstacles.update(rays, weights=weights)
        if recentered or touched is None or cfg.denoise_min_group > 2:
            # a moved window changes neighbourhoods at its edges, and groups of 3+ can span the
            # window: the whole window, as before
            return self._refresh(recentered)
        return self._refresh(touched=touched)

    def _refresh(
        self, recentered: bool = False, touched: tuple[int, int, int, int] | None = None
    ) -> UpdateStats:
        """Denoise the credible cells again and update the distance field where they changed.

        ``touched`` (window rows/cols, inclusive): the box a frame's rays stayed in; None: the whole
        window. Only cells whose log-odds changed, and their 8-neighbours (denoise looks one cell
        around), can change their denoised state; their counts read one cell further. So a pass over
        that box equals a pass over the whole window (tested after every frame)."""
        n = self.window_cells
        r0, r1, c0, c1 = touched if touched is not None else (0, n - 1, 0, n - 1)
        inner = (slice(max(r0 - 1, 0), min(r1 + 1, n - 1) + 1), slice(max(c0 - 1, 0), min(c1 + 1, n - 1) + 1))
        outer = (slice(max(r0 - 2, 0), min(r1 + 2, n - 1) + 1), slice(max(c0 - 2, 0), min(c1 + 2, n - 1) + 1))
        lo = self.obstacles.logodds[outer]
        # the log-odds go in too: without them denoise cannot keep a lone cell seen again and again
        cred = self._denoise(lo > self.obstacles.config.l_threshold, lo)
        ir = slice(inner[0].start - outer[0].start, inner[0].stop - outer[0].start)
        ic = slice(inner[1].start - outer[1].start, inner[1].stop - outer[1].start)
        new = cred[ir, ic]
        changed = new != self._credible[inner]
        n_changed = int(changed.sum())
        if n_changed == 0:
            return UpdateStats(0, 0, recentered)
        self._credible[inner] = new
        rows, cols = np.nonzero(changed)
        rows, cols = rows + inner[0].start, cols + inner[1].start
        recomputed = self._recompute_dist(
            (int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max()))
        )
        return UpdateStats(n_changed, recomputed, recentered)

    def _denoise(
        self, cred: NDArray[np.bool_], logodds: NDArray[np.float64] | None = None
    ) -> NDArray[np.bool_]:
        k = self.config.denoise_min_group
        if k <= 1 or not cred.any():
            return cred
        strong = cred & (logodds >= self.config.denoise_keep_logodds) if logodds is not None else False
        if k == 2:
            # An isolated cell has no credible 8-neighbour: a 3×3 box count of 1 is the cell itself.
            count = _box_count(cred, 3)
            return (cred & (count > 1.5)) | strong
        labels, n = ndimage.label(cred, structure=np.ones((3, 3), dtype=bool))
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        keep = sizes >= k
        keep[0] = False
        return keep[labels] | strong

    @property
    def padding_active(self) -> bool:
        """Is the thin-obstacle padding on (configured, and not suspended by a recovery)?"""
        return self.config.thin_pad_m > 0 and not self._pad_suspended

    def suspend_padding(self, suspended: bool) -> None:
        """Suspend (True) or restore (False) the thin-obstacle padding, and refresh the distance field.

        The padding is a guess: a lone pole *may* stand on a base the scan cannot see. Four table
        legs are lone cells too, and their padded discs can shut the way under the table that the
        robot fits through (corridor-train-10510). The navigator suspends the guess when it alone
        leaves no route, and restores it further on."""
        if bool(suspended) == self._pad_suspended:
            return
        self._pad_suspended = bool(suspended)
        self._recompute_dist(None)

    def _pad_m(self) -> float:
        """The pad (m) thin cells get now: ``thin_pad_m``, or ``suspended_pad_m`` while suspended."""
        cfg = self.config
        return cfg.suspended_pad_m if self._pad_suspended else cfg.thin_pad_m

    def _thin_half_cells(self) -> int:
        """Half side (cells) of the thin-cell neighbourhood; 0 when no cell is padded now."""
        cfg = self.config
        if self._pad_m() <= 0:
            return 0
        return max(1, round(0.5 * cfg.thin_window_m / self.resolution))

    def _isolation_half_cells(self) -> int:
        """Half side (cells) of the isolation square (``thin_isolation_m``); 0 when that test is off."""
        iso = self.config.thin_isolation_m
        return max(1, round(iso / self.resolution)) if iso > 0 else 0

    def _distance(
        self, cred: NDArray[np.bool_], static: NDArray[np.float32], keep: tuple[slice, slice] | None = None
    ) -> NDArray[np.float32]:
        """Capped distance field of a block of credible cells, thin and compact cells padded (module
        docstring); ``static``: the static distance field over the same block (for ``thin_wall_m``).
        ``keep``: the part of the block the caller uses (the padding is stamped there alone)."""
        cfg = self.config
        cap = cfg.max_distance_m
        d = _capped_edt(cred, self.resolution, cap)
        if not cred.any():
            return d
        thin = self._thin_cells(cred)
        if cfg.thin_wall_m > 0:
            thin &= static >= np.float32(cfg.thin_wall_m)
        if thin.any():
            _pad_thin(d, thin, self.resolution, cap, self._pad_m(), keep)
        compact_pad = cfg.suspended_compact_pad_m if self._pad_suspended else cfg.compact_pad_m
        if compact_pad > 0:
            compact = self._compact_cells(cred) & ~thin
            if cfg.thin_wall_m > 0:
                compact &= static >= np.float32(cfg.thin_wall_m)
            if compact.any():
                _pad_thin(d, compact, self.resolution, cap, compact_pad, keep)
        return d

    def _thin_cells(self, cred: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """The thin credible cells of a block (module docstring), before the wall test; none when no
        thin cell is padded now."""
        cfg = self.config
        k = self._thin_half_cells()
        if k == 0:
            return np.zeros_like(cred)
        side = 2 * k + 1
        few = np.float32(cfg.thin_max_cells + 0.5)
        counted = cred
        k_iso = self._isolation_half_cells()
        if k_iso:
            # Only isolated cells speak for or against a pole: a big object's outline beside it is
            # not another leg of the same piece of furniture. An isolated cell is itself a candidate,
            # so that every old thin cell (no more than thin_max_cells in the window) stays thin.
            counted = cred & (_box_count(cred, 2 * k_iso + 1) < few)
        count = _box_count(counted, side)
        return counted & (count < few)

    def _link_cells(self) -> int:
        """Half side (cells) of the square each credible cell is grown by before the compact test's
        groups are labelled: cells up to ``2h`` empty cells apart (``compact_link_m``) then join."""
        return math.floor(0.5 * self.config.compact_link_m / self.resolution + 1e-9)

    def _compact_cells(self, cred: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """The cells of a block's compact credible groups: cells ``compact_link_m`` apart or less
        linked (each grown by a square of half side ``h`` before an 8-connected labelling), and a
        group compact when the bounding box of its own cells has no side over ``compact_max_m``.

        Per cycle this runs on the recomputed block; the boxes come from the credible cells alone
        (a few hundred), sorted by group, not from a scan of the block per group."""
        out = np.zeros_like(cred)
        rows, cols = np.nonzero(cred)
        if len(rows) == 0:
            return out
        h = self._link_cells()
        grown = _box_count(cred, 2 * h + 1) > np.float32(0.5) if h else cred
        labels, _ = ndimage.label(grown, structure=np.ones((3, 3), dtype=bool))
        lab = labels[rows, cols]
        order = np.argsort(lab, kind="stable")
        lab_s, r_s, c_s = lab[order], rows[order], cols[order]
        starts = np.flatnonzero(np.concatenate([[True], lab_s[1:] != lab_s[:-1]]))
        height = np.maximum.reduceat(r_s, starts) - np.minimum.reduceat(r_s, starts) + 1
        width = np.maximum.reduceat(c_s, starts) - np.minimum.reduceat(c_s, starts) + 1
        longest = math.floor(self.config.compact_max_m / self.resolution + 1e-9)
        small = np.zeros(int(lab_s[-1]) + 1, dtype=bool)
        small[lab_s[starts]] = np.maximum(height, width) <= longest
        out[rows, cols] = small[lab]
        return out

    def _recompute_dist(self, box: tuple[int, int, int, int] | None) -> int:
        """Recompute the obstacle distance field in ``box`` (window rows/cols, inclusive) grown by the
        cap; ``None``: the whole window (after the window moved)."""
        n = self.window_cells
        cfg = self.config
        if box is None:
            self._dyn_dist = self._distance(self._credible, self._static_win)
            return n * n
        # A changed cell can change the thin state of cells within k (plus the isolation square's
        # half side, through its neighbours' isolation), and a source's influence reaches cap + pad:
        # cells within g of the box can change, and read sources within 2g.
        k = self._thin_half_cells()
        if k:
            k += self._isolation_half_cells()
        if cfg.compact_pad_m > 0:
            # A changed cell can make or break a compact group whose cells lie within the diagonal
            # of its bounding box; and a group cut by the read region's border may look compact
            # there, up to that far in, so the read region reaches that much farther as well.
            k = max(
                k,
                math.ceil(math.sqrt(2.0) * cfg.compact_max_m / self.resolution) + 2 * self._link_cells() + 2,
            )
        pad = max(cfg.thin_pad_m, cfg.compact_pad_m)
        g = math.ceil((cfg.max_distance_m + pad) / self.resolution) + 1 + k
        r0, r1, c0, c1 = box
        inner = (slice(max(r0 - g, 0), min(r1 + g, n - 1) + 1), slice(max(c0 - g, 0), min(c1 + g, n - 1) + 1))
        outer = (
            slice(max(r0 - 2 * g, 0), min(r1 + 2 * g, n - 1) + 1),
            slice(max(c0 - 2 * g, 0), min(c1 + 2 * g, n - 1) + 1),
        )
        ir = slice(inner[0].start - outer[0].start, inner[0].stop - outer[0].start)
        ic = slice(inner[1].start - outer[1].start, inner[1].stop - outer[1].start)
        d = self._distance(self._credible[outer], self._static_win[outer], (ir, ic))
        self._dyn_dist[inner] = d[ir, ic]
        return int(d.size)

    # --- recovery ---------------------------------------------------------------------------------
    def clear_beyond(self, robot_xy: ArrayLike, keep_radius_m: float, keep_logodds: float = math.inf) -> int:
        """Reset the obstacle layer farther than ``keep_radius_m`` from the robot (Nav2's
        ClearCostmapExceptRegion), except cells whose log-odds has reached ``keep_logodds``
        (confirmed over many frames; inf: none is kept); returns the number of credible cells
        forgotten."""
        robot_xy = np.asarray(robot_xy, dtype=float).reshape(2)
        n = self.window_cells
        x0, y0 = self.window_origin
        xs = x0 + (np.arange(n) + 0.5) * self.resolution
        ys = y0 + (np.arange(n) + 0.5) * self.resolution
        far = np.hypot(xs[None, :] - robot_xy[0], ys[:, None] - robot_xy[1]) > keep_radius_m
        if math.isfinite(keep_logodds):
            far &= self.obstacles.logodds < keep_logodds
        forgotten = int((self._credible & far).sum())
        self.obstacles.logodds[far] = 0.0
        self.obstacles.observed[far] = False
        self._refresh()
        return forgotten

    # --- queries ----------------------------------------------------------------------------------
    def obstacle_clearance(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Distance (m, capped) from (N, 2) world points to the nearest credible obstacle cell centre."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return _bilinear(self._dyn_dist, self.window_origin, self.resolution, xy, self.config.max_distance_m)

    def static_clearance(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Distance (m, capped) from (N, 2) world points to the nearest wall/unknown cell centre (0 off the map)."""
        return self._static_clearance(np.asarray(xy, dtype=float).reshape(-1, 2))

    def clearance(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Distance (m, capped at ``max_distance_m``) from (N, 2) world points to the nearest lethal
        cell centre of any layer; 0 off the map."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.minimum(self._static_clearance(xy), self.obstacle_clearance(xy))

    def cost(self, xy: ArrayLike) -> NDArray[np.uint8]:
        """Nav2 cost (0..254) at (N, 2) world points."""
        return inflation_cost(self.clearance(xy), self.config)

    def credible_points(self) -> NDArray[np.float64]:
        """(N, 2) world xy (m) of the denoised credible obstacle cells in the window."""
        rows, cols = np.nonzero(self._credible)
        return self.obstacles.cell_centers(rows, cols)

    def static_points(self, stride: int = 2) -> NDArray[np.float64]:
        """(N, 2) world xy of the static layer's blocked cells that touch free space (every
        ``stride``-th; for figures)."""
        b = self.static_blocked
        edge = b & ~ndimage.binary_erosion(b, border_value=1)
        rows, cols = np.nonzero(edge)
        keep = ((rows + cols) % stride) == 0
        return cells.cell_centers(rows[keep], cols[keep], self.static_origin, self.static_resolution)

    def clearance_grid(self) -> NDArray[np.float32]:
        """The composed distance field on the master grid (m, capped): static everywhere, the
        obstacle layer inside the window. A copy of the master grid: for global planning only."""
        d = self._static_master.copy()
        n = self.window_cells
        r0, c0 = (int(v) for v in self._win_rc)
        ny, nx = self.shape
        rs, cs = slice(max(r0, 0), min(r0 + n, ny)), slice(max(c0, 0), min(c0 + n, nx))
        if rs.stop > rs.start and cs.stop > cs.start:
            wr = slice(rs.start - r0, rs.stop - r0)
            wc = slice(cs.start - c0, cs.stop - c0)
            np.minimum(d[rs, cs], self._dyn_dist[wr, wc], out=d[rs, cs])
        return d

    def cost_grid(self) -> NDArray[np.uint8]:
        """Nav2 cost (0..254) on the master grid (see :meth:`clearance_grid`)."""
        return inflation_cost(self.clearance_grid(), self.config)

    def cell_of(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Master (rows, cols) of (N, 2) world points."""
        return cells.cell_of(xy, self.origin, self.resolution)

    def cell_centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) world xy of master cell centres."""
        return cells.cell_centers(rows, cols, self.origin, self.resolution)

    def nbytes(self) -> int:
        """Bytes held by the layers' arrays (for the memory bound)."""
        arrays = (self.static_blocked, self._static_dist, self._static_master, self.obstacles.logodds,
                  self.obstacles.observed, self._credible, self._dyn_dist, self._static_win)  # fmt: skip
        return int(sum(a.nbytes for a in arrays))
