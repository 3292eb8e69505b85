"""Dropping objects into an existing world's free space without closing the way from start to goal.

Shared by the appearance pass (distractor objects) and the site re-arrangement. The free space is a
5 cm clearance raster (``generator._Raster``) of the walls and the obstacles already there; a new
object is kept when its footprint keeps ``gap`` from everything, stays off the start and goal discs,
and a disc of ``passage_radius`` (plus a 5 cm margin) can still go from start to goal on the raster
(connected-component search over the cells with enough clearance), and it cuts no part of the free
space off from the start (no room sealed behind a blocked door).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy import ndimage

from floorline.worlds.generator import _MARGIN_M, _connected, _Raster
from floorline.worlds.schema import Obstacle, World, obstacle_primitives, placement_problem, wall_primitives


class FreeSpace:
    """The clearance raster of ``world`` with ``obstacles`` (default: the world's own) in it.

    Args:
        world: gives the walls, start, goal and the folder meshes resolve against.
        obstacles: the obstacles standing in the world now.
        passage_radius: robot disc radius (m) that must still reach the goal from the start.
        keep_clear_m: extra distance (m) beyond ``passage_radius`` kept free around start and goal.
        max_cut_m2: free area (m²) a new object may cut off from the start's region besides what it
            covers itself (objects that would close a door or seal a pocket are refused).
    """

    def __init__(self, world: World, obstacles: Iterable[Obstacle] | None = None, passage_radius: float = 0.2,
                 keep_clear_m: float = 0.3, max_cut_m2: float = 0.1) -> None:  # fmt: skip
        self.world = world
        self.base = world.base_dir
        self.passage_radius = passage_radius
        self.clear = passage_radius + _MARGIN_M
        self.max_cut_m2 = max_cut_m2
        x0, y0, x1, y1 = world.bounds()
        self.ras = _Raster(x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5)
        for prim in wall_primitives(world):
            self.ras.add(*self.ras.prim_field(prim))
        self.wall_dist = self.ras.dist.copy()
        self.obstacles: list[Obstacle] = []
        for ob in world.obstacles if obstacles is None else obstacles:
            self._add(ob)
        # start and goal discs stay clear of new objects
        i, j = np.mgrid[0 : self.ras.ny, 0 : self.ras.nx]
        x, y = self.ras.xy(i, j)
        for xy in (world.start[:2], world.goal):
            self.ras.reserved |= np.hypot(x - xy[0], y - xy[1]) < passage_radius + keep_clear_m

    def _add(self, ob: Obstacle) -> None:
        for p in obstacle_primitives(ob, self.base):
            self.ras.add(*self.ras.prim_field(p))
        self.obstacles.append(ob)

    def connected(self) -> bool:
        """True when a disc of ``passage_radius`` (+ margin) goes from start to goal now."""
        return _connected(self.ras, self.clear, self.world.start[:2], self.world.goal)

    def try_add(self, ob: Obstacle, gap: float = 0.05) -> bool:
        """Add ``ob`` when it fits (``gap`` m from everything, off start/goal) and keeps the passage."""
        fields = [self.ras.prim_field(p) for p in obstacle_primitives(ob, self.base)]
        if not self.ras.fits(fields, gap):
            return False
        saved = self.ras.dist.copy()
        before = self._start_region()
        for f in fields:
            self.ras.add(*f)
        after = self._start_region()
        # cells lost to the region beyond those the object itself covers: it cut a pocket off
        # (a room behind a blocked door); allow a few cells for rasterisation noise
        cut_off = int((before & ~after).sum()) - int((before & ~self.ras.free(self.clear)).sum())
        if not self.connected() or cut_off * self.ras.res**2 > self.max_cut_m2:
            self.ras.dist = saved
            return False
        self.obstacles.append(ob)
        return True

    def _start_region(self) -> np.ndarray:
        lab, _ = ndimage.label(self.ras.free(self.clear))
        i0, j0 = self.ras.cell(*self.world.start[:2])
        return (lab == lab[i0, j0]) & (lab[i0, j0] != 0)

    def reachable_cells(self, clearance: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) of the cell centres with ``clearance`` (m) in the start's free region."""
        i, j = np.nonzero(self._start_region() & (self.ras.dist >= clearance))
        return self.ras.xy(i, j)

    def inside_walls(self, xy: tuple[float, float], radius: float) -> bool:
        """True when a disc of ``radius`` at ``xy`` keeps off the walls (decals must not poke through)."""
        i, j = self.ras.cell(*xy)
        if not (0 <= i < self.ras.ny and 0 <= j < self.ras.nx):
            return False
        return bool(self.wall_dist[i, j] >= radius)

    def stands_free(self, world: World) -> bool:
        """True when start and goal of ``world`` are clear for the passage radius."""
        return all(
            placement_problem(world, xy, self.passage_radius) is None for xy in (world.start[:2], world.goal)
        )
