"""The prior map (walls only, DESIGN §5.5 "Global" and "Real maps") and the coarse planning grid.

A :class:`PriorMap` is a fine grid (default 0.05 m) of *occupied* cells (walls; later also credible
obstacles) and *unknown* cells (map_server −1: not drivable for planning). It comes from a world's
wall segments (each a box ``thickness`` wide, lengthened by half a thickness at both ends as the
simulator builds it; a cell is occupied when its centre lies in a box) or from a map_server map.

:meth:`PriorMap.planning_grid` makes the paper's 1 m planning grid without losing doors. The rule:

1. Inflate on the *fine* grid: a fine cell is free for the robot's centre (C-free) when its distance
   to the nearest occupied/unknown cell, minus half a cell (centre to surface), is at least the robot
   radius. Inflating coarse 1 m cells instead would close every door.
2. Inside each coarse cell, the C-free fine cells split into 4-connected components; each component
   is a node of the planning graph (one per cell in open space; two for a cell a wall runs through,
   so a route can never jump through that wall).
3. Two nodes of side-adjacent coarse cells are joined when a C-free fine cell of one touches a C-free
   fine cell of the other across the shared border. A diagonal edge needs a route through *both*
   side neighbours (no corner cutting), as on a plain 8-connected grid.
4. A coarse cell is ``blocked`` when it has no node. Edge weights are the distances between node
   representatives: the C-free point nearest the cell centre among those with at least
   ``min(radius + comfort, best clearance in the component)`` clearance.

A door of clear width w ≥ 2·radius + 2 fine cells therefore stays passable wherever it falls relative
to the coarse cell borders (0.9 m doors with a 0.2 m robot have a wide margin): its C-free strip is
connected across any border it straddles. Coarse-cell sizes that are not a multiple of the map's
resolution are handled by re-gridding the fine map at ``resolution / floor(resolution / res)``, each
original occupied or unknown cell marking the new cell under its centre (never opening a wall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage, sparse

from floorline.mapping import cells
from floorline.mapping.errors import MappingInputError

if TYPE_CHECKING:
    from floorline.io.map_server import OccupancyMap
    from floorline.worlds.schema import World

DEFAULT_FINE_RESOLUTION = 0.05
#: Most cells a prior map rasterised from walls may have: 16 M cells is a 200 m × 200 m floor at
#: 0.05 m. The distance transforms over the raster take ~40 bytes a cell at their peak, so this keeps
#: a map under ~1 GB; a 500 m × 500 m world (100 M cells) passed 6 GB and hung there (issue 12).
MAX_PRIOR_CELLS = 16_000_000


def check_prior_size(
    bounds: tuple[float, float, float, float], resolution: float, source: object | None = None
) -> None:
    """Refuse, before anything is allocated, a floor whose raster would exceed :data:`MAX_PRIOR_CELLS`."""
    x0, y0, x1, y1 = (float(v) for v in bounds)
    nx = math.ceil((x1 - x0) / resolution - 1e-9)
    ny = math.ceil((y1 - y0) / resolution - 1e-9)
    if nx * ny > MAX_PRIOR_CELLS:
        raise MappingInputError(
            f"floor of {x1 - x0:g} m x {y1 - y0:g} m is {nx * ny / 1e6:.0f} M cells at {resolution} m; "
            f"the prior map holds at most {MAX_PRIOR_CELLS / 1e6:.0f} M (e.g. 200 m x 200 m at 0.05 m)",
            path=source,
            field="walls",
        )


DEFAULT_ROBOT_RADIUS = 0.2
#: Extra clearance (m) a node representative tries to keep beyond the robot radius.
COMFORT_M = 0.3


@dataclass(frozen=True, eq=False)
class FineGrid:
    """A fine occupancy raster; row 0 at the bottom (lowest y), cell (r, c) with corner ``origin + (c, r)·res``.

    Attributes:
        occupied: (ny, nx) walls and added obstacles.
        unknown: (ny, nx) not known to be free (map_server −1): not drivable for planning.
        resolution: m per cell.
        origin: (x, y) of the lower-left corner of cell (0, 0), m.
    """

    occupied: NDArray[np.bool_]
    unknown: NDArray[np.bool_]
    resolution: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """Cells the robot may not overlap: occupied or unknown."""
        return self.occupied | self.unknown

    def cell_of(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(rows, cols) of the cells holding (N, 2) world points; may lie outside the grid."""
        return cells.cell_of(xy, self.origin, self.resolution)

    def cell_centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) world xy of cell centres."""
        return cells.cell_centers(rows, cols, self.origin, self.resolution)

    def clearance_m(self) -> NDArray[np.float64]:
        """Per cell, distance (m) from its centre to the nearest blocked cell's surface (0 inside one).

        Centre-to-centre Euclidean distance minus half a cell; cells beyond the grid count as blocked.
        """
        padded = np.pad(~self.blocked, 1, constant_values=False)
        d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution
        return np.maximum(d - 0.5 * self.resolution, 0.0) * (~self.blocked)


@dataclass(frozen=True, eq=False)
class PlanningGrid:
    """The coarse planning grid and its graph (see the module docstring for the rule).

    Attributes:
        blocked: (ny, nx) coarse cells without any place for the robot's centre.
        resolution: coarse cell size (m).
        origin: (x, y) of the lower-left corner of coarse cell (0, 0), m.
        node_cell: (M,) flat coarse index (row·nx + col) of each graph node.
        node_xy: (M, 2) representative point of each node (m).
        adjacency: (M, M) CSR matrix of edge lengths (m), symmetric.
        fine_labels: (NY, NX) node id + 1 of each fine cell, 0 where the robot's centre may not be.
        fine_wall: (NY, NX) fine cells inside a wall, an obstacle or unknown space.
        fine_resolution: size of the fine cells (m); ``resolution`` is a whole multiple of it.
    """

    blocked: NDArray[np.bool_]
    resolution: float
    origin: tuple[float, float]
    node_cell: NDArray[np.int64]
    node_xy: NDArray[np.float64]
    adjacency: sparse.csr_matrix
    fine_labels: NDArray[np.int32]
    fine_wall: NDArray[np.bool_]
    fine_resolution: float
    inflate_m: float = field(default=0.0)

    @classmethod
    def from_blocked(
        cls, blocked: ArrayLike, resolution: float = 1.0, origin: tuple[float, float] = (0.0, 0.0)
    ) -> PlanningGrid:
        """A plain 8-connected grid (no corner cutting): one node per free cell at its centre."""
        b = np.asarray(blocked, dtype=bool)
        if b.ndim != 2 or b.size == 0:
            raise MappingInputError(
                f"blocked must be a non-empty 2D array, got shape {b.shape}", field="blocked"
            )
        if not resolution > 0:
            raise MappingInputError(f"must be positive, got {resolution}", field="resolution")
        return _build_grid(~b, b, None, 1, float(resolution), (float(origin[0]), float(origin[1])), 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape  # type: ignore[return-value]

    @property
    def n_nodes(self) -> int:
        return len(self.node_cell)

    def cell_center(self, row: ArrayLike, col: ArrayLike) -> NDArray[np.float64]:
        r = np.asarray(row, dtype=float).reshape(-1)
        c = np.asarray(col, dtype=float).reshape(-1)
        return np.column_stack(
            [self.origin[0] + (c + 0.5) * self.resolution, self.origin[1] + (r + 0.5) * self.resolution]
        )

    def fine_cell_of(self, xy: ArrayLike) -> tuple[int, int]:
        p = np.asarray(xy, dtype=float).reshape(2)
        return (
            math.floor((p[1] - self.origin[1]) / self.fine_resolution),
            math.floor((p[0] - self.origin[0]) / self.fine_resolution),
        )

    @cached_property
    def _nearest_free(self) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        dist, idx = ndimage.distance_transform_edt(self.fine_labels == 0, return_indices=True)
        return dist * self.fine_resolution, idx


def _build_grid(
    cfree: NDArray[np.bool_],
    wall: NDArray[np.bool_],
    clearance: NDArray[np.float64] | None,
    f: int,
    fine_res: float,
    origin: tuple[float, float],
    inflate_m: float,
) -> PlanningGrid:
    """Components per coarse block of ``f``×``f`` fine cells, and the edges between them."""
    NY, NX = cfree.shape
    ny, nx = NY // f, NX // f
    # Label each block on its own: a 4D view (ny, nx, f, f) with 4-connectivity only inside a block.
    blocks = cfree.reshape(ny, f, nx, f).transpose(0, 2, 1, 3)
    structure = np.zeros((3, 3, 3, 3), dtype=bool)
    structure[1, 1] = ndimage.generate_binary_structure(2, 1)
    lab4, m = ndimage.label(blocks, structure=structure)
    labels = lab4.transpose(0, 2, 1, 3).reshape(NY, NX).astype(np.int32)
    coarse_res = f * fine_res
    idx = np.arange(1, m + 1)

    # Node's coarse cell, and its representative point.
    rr, cc = np.nonzero(labels)
    lab_flat = labels[rr, cc] - 1
    node_cell = np.zeros(m, dtype=np.int64)
    node_cell[lab_flat] = (rr // f) * nx + (cc // f)
    if f == 1 or clearance is None:
        node_xy = np.column_stack(
            [
                origin[0] + (node_cell % nx + 0.5) * coarse_res,
                origin[1] + (node_cell // nx + 0.5) * coarse_res,
            ]
        )
    else:
        best = np.asarray(ndimage.maximum(clearance, labels, idx), dtype=float).reshape(-1)
        target = np.minimum(best, inflate_m + COMFORT_M)
        local_y = ((rr % f) + 0.5) * fine_res - 0.5 * coarse_res
        local_x = ((cc % f) + 0.5) * fine_res - 0.5 * coarse_res
        score = np.full(labels.shape, np.inf)
        ok = clearance[rr, cc] >= target[lab_flat] - 1e-9
        score[rr[ok], cc[ok]] = np.hypot(local_x[ok], local_y[ok])
        pos = ndimage.minimum_position(score, labels, idx)
        pos_a = np.asarray(pos, dtype=float).reshape(-1, 2)
        node_xy = np.column_stack(
            [origin[0] + (pos_a[:, 1] + 0.5) * fine_res, origin[1] + (pos_a[:, 0] + 0.5) * fine_res]
        )

    def pairs(a: NDArray[np.int32], b: NDArray[np.int32]) -> sparse.csr_matrix:
        ok = (a > 0) & (b > 0)
        i, j = a[ok].astype(np.int64) - 1, b[ok].astype(np.int64) - 1
        mat = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(m, m)).tocsr()
        mat.data[:] = 1.0  # duplicates summed: back to 0/1
        return mat

    # Side moves across block borders: right (col + 1) and up (row + 1).
    H = pairs(labels[:, f - 1 : -1 : f], labels[:, f::f]) if nx > 1 else sparse.csr_matrix((m, m))
    V = pairs(labels[f - 1 : -1 : f, :], labels[f::f, :]) if ny > 1 else sparse.csr_matrix((m, m))
    Ht = H.T.tocsr()
    # Diagonals only where both side routes exist (no corner cutting).
    d_ur = (V @ H).astype(bool).multiply((H @ V).astype(bool))
    d_ul = (V @ Ht).astype(bool).multiply((Ht @ V).astype(bool))
    adj = (H + Ht + V + V.T + d_ur + d_ur.T + d_ul + d_ul.T).tocoo()
    keep = adj.row != adj.col
    r_i, c_i = adj.row[keep], adj.col[keep]
    w = np.hypot(*(node_xy[r_i] - node_xy[c_i]).T)
    # A zero-length edge would vanish from the sparse matrix; two distinct nodes never share a point,
    # but keep the edge alive regardless.
    w = np.maximum(w, 1e-9)
    adjacency = sparse.csr_matrix((w, (r_i, c_i)), shape=(m, m))
    adjacency.sum_duplicates()

    blocked = np.ones(ny * nx, dtype=bool)
    blocked[node_cell] = False
    return PlanningGrid(
        blocked=blocked.reshape(ny, nx),
        resolution=coarse_res,
        origin=origin,
        node_cell=node_cell,
        node_xy=node_xy,
        adjacency=adjacency,
        fine_labels=labels,
        fine_wall=wall,
        fine_resolution=fine_res,
        inflate_m=inflate_m,
    )


class PriorMap:
    """Walls (and unknown space) on a fine grid; the source of planning grids."""

    def __init__(self, fine: FineGrid) -> None:
        self._fine = fine

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_walls(
        cls,
        segments: ArrayLike,
        thickness: float,
        bounds: tuple[float, float, float, float],
        resolution: float = DEFAULT_FINE_RESOLUTION,
    ) -> PriorMap:
        """Rasterise wall segments ``(x0, y0, x1, y1)`` (m), each a box ``thickness`` wide and
        ``thickness/2`` longer at both ends, over the floor ``bounds`` (xmin, ymin, xmax, ymax)."""
        if not resolution > 0:
            raise MappingInputError(f"must be positive, got {resolution}", field="prior_map.resolution")
        if not thickness > 0:
            raise MappingInputError(f"must be positive, got {thickness}", field="walls.thickness")
        x0, y0, x1, y1 = (float(v) for v in bounds)
        if not (x1 > x0 and y1 > y0):
            raise MappingInputError(f"empty floor bounds {bounds}", field="bounds")
        check_prior_size(bounds, resolution)
        nx = math.ceil((x1 - x0) / resolution - 1e-9)
        ny = math.ceil((y1 - y0) / resolution - 1e-9)
        occ = np.zeros((ny, nx), dtype=bool)
        fine = FineGrid(occ, np.zeros_like(occ), float(resolution), (x0, y0))
        segs = np.asarray(segments, dtype=float).reshape(-1, 4)
        for k, seg in enumerate(segs):
            if not np.all(np.isfinite(seg)):
                raise MappingInputError(f"not finite: {seg.tolist()}", field=f"walls.segments[{k}]")
            _raster_box(occ, fine, seg, thickness)
        return cls(fine)

    @classmethod
    def from_map(cls, occ_map: OccupancyMap) -> PriorMap:
        """A map_server map: occupied cells are walls, unknown cells are not drivable."""
        yaw = float(occ_map.origin[2]) if len(occ_map.origin) > 2 else 0.0
        if abs(yaw) > 1e-9:
            raise MappingInputError(
                f"rotated map origins are not supported (yaw {yaw} rad)", path=occ_map.source, field="origin"
            )
        return cls(
            FineGrid(
                np.asarray(occ_map.occupied, dtype=bool).copy(),
                np.asarray(occ_map.unknown, dtype=bool).copy(),
                float(occ_map.resolution),
                (float(occ_map.origin[0]), float(occ_map.origin[1])),
            )
        )

    @classmethod
    def from_world(cls, world: World, resolution: float = DEFAULT_FINE_RESOLUTION) -> PriorMap:
        """The world's walls (and its prior map, whose grid is then used): obstacles are *not* in it."""
        segs = world.walls.segments if world.walls is not None else ()
        thick = world.walls.thickness if world.walls is not None else 0.1
        if world.prior_map is not None:
            from floorline.io.map_server import load_map

            prior = cls.from_map(load_map(world.resolve(world.prior_map)))
            for seg in np.asarray(segs, dtype=float).reshape(-1, 4):
                _raster_box(prior._fine.occupied, prior._fine, seg, thick)
            return prior
        if not segs:
            raise MappingInputError(
                "the world has neither walls nor a prior map", path=world.source, field="walls"
            )
        check_prior_size(world.bounds(), resolution, world.source)
        return cls.from_walls(segs, thick, world.bounds(), resolution)

    # --- access ------------------------------------------------------------------------------
    def fine_grid(self) -> FineGrid:
        """The fine raster (copies: editing them does not change the map)."""
        f = self._fine
        return FineGrid(f.occupied.copy(), f.unknown.copy(), f.resolution, f.origin)

    def add_obstacles(self, points_xy: ArrayLike, radius_m: float = 0.0) -> PriorMap:
        """A new map with the fine cells under (N, 2) points (m) and within ``radius_m`` marked occupied.

        For replanning around credible occupancy cells; points off the map are ignored.
        """
        f = self._fine
        occ = f.occupied.copy()
        p = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        rows, cols = f.cell_of(p)
        inside = (rows >= 0) & (rows < occ.shape[0]) & (cols >= 0) & (cols < occ.shape[1])
        mark = np.zeros_like(occ)
        mark[rows[inside], cols[inside]] = True
        if radius_m > 0:
            d = ndimage.distance_transform_edt(~mark) * f.resolution
            mark = d <= radius_m
        return PriorMap(FineGrid(occ | mark, f.unknown.copy(), f.resolution, f.origin))

    def planning_grid(self, resolution: float = 1.0, inflate_m: float = DEFAULT_ROBOT_RADIUS) -> PlanningGrid:
        """The coarse planning grid for a robot of radius ``inflate_m`` (see the module docstring)."""
        if not resolution > 0:
            raise MappingInputError(f"must be positive, got {resolution}", field="planning_grid.resolution")
        if not inflate_m >= 0:
            raise MappingInputError(f"must be >= 0, got {inflate_m}", field="planning_grid.inflate_m")
        src = self._fine
        f = max(1, math.floor(resolution / src.resolution + 1e-9))
        fine_res = resolution / f
        fine = src if math.isclose(fine_res, src.resolution, rel_tol=1e-9) else _regrid(src, fine_res)
        ny = math.ceil(fine.shape[0] / f)
        nx = math.ceil(fine.shape[1] / f)
        pad = ((0, ny * f - fine.shape[0]), (0, nx * f - fine.shape[1]))
        # Beyond the map's edge nothing is known: padding is unknown.
        fine = FineGrid(
            np.pad(fine.occupied, pad, constant_values=False),
            np.pad(fine.unknown, pad, constant_values=True),
            fine.resolution,
            fine.origin,
        )
        clearance = fine.clearance_m()
        wall = fine.blocked
        cfree = ~wall & (clearance >= inflate_m)
        return _build_grid(cfree, wall, clearance, f, fine.resolution, fine.origin, float(inflate_m))


def _raster_box(occ: NDArray[np.bool_], fine: FineGrid, seg: NDArray[np.float64], thickness: float) -> None:
    """Mark cells whose centres lie in the wall box of one segment."""
    a, b = seg[:2], seg[2:]
    length = float(np.hypot(*(b - a)))
    h = thickness / 2.0
    if length <= 0:
        u = np.array([1.0, 0.0])
    else:
        u = (b - a) / length
    n = np.array([-u[1], u[0]])
    corners = np.array([a - h * u + h * n, a - h * u - h * n, b + h * u + h * n, b + h * u - h * n])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    c0, c1 = (np.floor((np.array([lo[0], hi[0]]) - fine.origin[0]) / fine.resolution)).astype(int)
    r0, r1 = (np.floor((np.array([lo[1], hi[1]]) - fine.origin[1]) / fine.resolution)).astype(int)
    c0, r0 = max(c0, 0), max(r0, 0)
    c1, r1 = min(c1, occ.shape[1] - 1), min(r1, occ.shape[0] - 1)
    if c1 < c0 or r1 < r0:
        return
    rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    pts = fine.cell_centers(rr.ravel(), cc.ravel()) - a
    along = pts @ u
    across = pts @ n
    inside = (along >= -h) & (along <= length + h) & (np.abs(across) <= h)
    occ[rr.ravel()[inside], cc.ravel()[inside]] = True


def _regrid(src: FineGrid, res: float) -> FineGrid:
    """Re-grid at a resolution ≥ the source's: each source occupied/unknown cell marks the new cell
    under its centre (with res ≥ source res every new cell holds a source centre: no gaps)."""
    x0, y0 = src.origin
    ny = math.ceil(src.shape[0] * src.resolution / res - 1e-9)
    nx = math.ceil(src.shape[1] * src.resolution / res - 1e-9)
    occ = np.zeros((ny, nx), dtype=bool)
    unk = np.zeros((ny, nx), dtype=bool)
    out = FineGrid(occ, unk, res, (x0, y0))
    for source, target in ((src.occupied, occ), (src.unknown, unk)):
        r, c = np.nonzero(source)
        rr, cc = out.cell_of(src.cell_centers(r, c))
        ok = (rr >= 0) & (rr < ny) & (cc >= 0) & (cc < nx)
        target[rr[ok], cc[ok]] = True
    return out
