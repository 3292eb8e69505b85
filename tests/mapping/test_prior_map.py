"""Prior map: wall rasterisation, map_server maps, re-gridding, the planning grid."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.io.map_server import OccupancyMap, load_map
from floorline.mapping.errors import MappingInputError
from floorline.mapping.prior_map import PriorMap
from floorline.planning.global_path import plan_global
from floorline.worlds.schema import Floor, Lighting, Walls, World


def test_wall_box_rasterisation_matches_the_slab_geometry():
    rng = np.random.default_rng(1)
    for _ in range(10):
        seg = rng.uniform(0.5, 4.5, 4)
        t = float(rng.uniform(0.05, 0.3))
        prior = PriorMap.from_walls([seg], t, (0, 0, 5, 5), resolution=0.02)
        fine = prior.fine_grid()
        rr, cc = np.mgrid[0 : fine.shape[0], 0 : fine.shape[1]]
        p = fine.cell_centers(rr.ravel(), cc.ravel())
        a, b = seg[:2], seg[2:]
        u = (b - a) / np.linalg.norm(b - a)
        n = np.array([-u[1], u[0]])
        along, across = (p - a) @ u, (p - a) @ n
        # Independent: the box lengthened by t/2 at both ends, with a margin of 1e-6 m.
        L = np.linalg.norm(b - a)
        inside = (along > -t / 2 + 1e-6) & (along < L + t / 2 - 1e-6) & (np.abs(across) < t / 2 - 1e-6)
        outside = (along < -t / 2 - 1e-6) | (along > L + t / 2 + 1e-6) | (np.abs(across) > t / 2 + 1e-6)
        occ = fine.occupied.ravel()
        assert occ[inside].all() and not occ[outside].any()
        # Area agrees with the slab's.
        assert abs(occ.sum() * 0.02**2 - (L + t) * t) < 0.02 * 2 * (L + t + t) + 1e-9


def test_from_world_uses_walls_and_bounds():
    world = World(
        name="box",
        walls=Walls(thickness=0.1, segments=((0, 0, 4, 0), (4, 0, 4, 3), (4, 3, 0, 3), (0, 3, 0, 0))),
        floor=Floor(),
        obstacles=(),
        lighting=Lighting(),
        start=(1.0, 1.0, 0.0),
        goal=(3.0, 2.0),
    )
    prior = PriorMap.from_world(world)
    fine = prior.fine_grid()
    assert np.allclose(fine.origin, (-0.05, -0.05))
    assert fine.occupied[0].all() and fine.occupied[:, 0].all()
    path = plan_global(prior.planning_grid(), world.start[:2], world.goal)
    assert len(path.astar_xy) >= 2


def test_map_server_map_plans_and_keeps_unknown_blocked(nav2_maps):
    occ_map = load_map(nav2_maps / "depot.yaml")
    prior = PriorMap.from_map(occ_map)
    grid = prior.planning_grid(1.0, inflate_m=0.2)
    assert grid.shape == (int(np.ceil(occ_map.shape[0] / 20)), int(np.ceil(occ_map.shape[1] / 20)))
    # Two far-apart nodes of the largest connected region are joined by a route.
    from scipy.sparse.csgraph import connected_components

    _, comp = connected_components(grid.adjacency, directed=False)
    big = np.flatnonzero(comp == np.bincount(comp).argmax())
    xy = grid.node_xy[big]
    a, b = xy[np.argmin(xy[:, 0])], xy[np.argmax(xy[:, 0])]
    path = plan_global(grid, a, b)
    # Every representative lies in free space with room for the robot.
    clearance = prior.fine_grid().clearance_m()
    r, c = prior.fine_grid().cell_of(path.astar_xy[1:-1])
    assert np.all(clearance[r, c] >= 0.2 - 1e-9)


def test_regridding_a_0p03_map_never_opens_a_one_cell_wall():
    # A 0.03 m map with a wall one cell thick at every column offset, and no door: unreachable.
    data = np.zeros((200, 200), dtype=np.int8)
    data[:, 101] = 100
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    prior = PriorMap.from_map(OccupancyMap(data=data, resolution=0.03, origin=(0.0, 0.0, 0.0)))
    grid = prior.planning_grid(1.0, inflate_m=0.2)
    assert np.isclose(grid.fine_resolution, 1.0 / 33)
    from floorline.planning.errors import UnreachableGoalError

    with pytest.raises(UnreachableGoalError):
        plan_global(grid, (1.0, 3.0), (5.0, 3.0))
    data[90:130, 101] = 0  # a 1.2 m door
    prior = PriorMap.from_map(OccupancyMap(data=data, resolution=0.03, origin=(0.0, 0.0, 0.0)))
    assert len(plan_global(prior.planning_grid(), (1.0, 3.0), (5.0, 3.0)).astar_xy) >= 3


def test_unknown_cells_are_not_drivable():
    data = np.zeros((100, 100), dtype=np.int8)
    data[:, 45:55] = -1
    prior = PriorMap.from_map(OccupancyMap(data=data, resolution=0.05, origin=(0.0, 0.0, 0.0)))
    from floorline.planning.errors import InWallError, UnreachableGoalError

    with pytest.raises(UnreachableGoalError):
        plan_global(prior.planning_grid(), (0.5, 2.5), (4.5, 2.5))
    with pytest.raises(InWallError):
        plan_global(prior.planning_grid(), (2.5, 2.5), (4.5, 2.5))


def test_rotated_map_origin_is_refused():
    data = np.zeros((10, 10), dtype=np.int8)
    with pytest.raises(MappingInputError, match="origin"):
        PriorMap.from_map(OccupancyMap(data=data, resolution=0.05, origin=(0.0, 0.0, 0.3)))


def test_add_obstacles_marks_cells_and_leaves_the_original():
    prior = PriorMap.from_walls([[0, 0, 4, 0]], 0.1, (0, -1, 4, 3))
    more = prior.add_obstacles([[2.0, 1.0], [50.0, 50.0]], radius_m=0.1)
    r, c = more.fine_grid().cell_of([[2.0, 1.0], [2.0, 1.09], [2.0, 1.2]])
    occ = more.fine_grid().occupied
    assert occ[r[0], c[0]] and occ[r[1], c[1]] and not occ[r[2], c[2]]
    assert not prior.fine_grid().occupied[r[0], c[0]]
