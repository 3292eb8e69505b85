"""Global path: A* optimality against Dijkstra, the mean filter, doors on the 1 m grid, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from floorline.errors import InputError
from floorline.mapping.prior_map import PlanningGrid, PriorMap
from floorline.planning.errors import InWallError, OffMapError, PlanningError, UnreachableGoalError
from floorline.planning.global_path import astar, mean_filter, plan_global


def grid_dijkstra(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Independent truth: Dijkstra over the 8-connected free cells, diagonals only with both sides free."""
    import heapq

    ny, nx = blocked.shape
    dist = np.full((ny, nx), np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if (dr, dc) == (0, 0):
                    continue
                rr, cc = r + dr, c + dc
                if not (0 <= rr < ny and 0 <= cc < nx) or blocked[rr, cc]:
                    continue
                if dr and dc and (blocked[r + dr, c] or blocked[r, c + dc]):
                    continue
                nd = d + math.hypot(dr, dc)
                if nd < dist[rr, cc]:
                    dist[rr, cc] = nd
                    heapq.heappush(heap, (nd, (rr, cc)))
    return float(dist[goal])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.45))
def test_astar_is_optimal_against_dijkstra_on_random_grids(seed, density):
    rng = np.random.default_rng(seed)
    ny, nx = int(rng.integers(3, 14)), int(rng.integers(3, 14))
    blocked = rng.random((ny, nx)) < density
    free = np.argwhere(~blocked)
    if len(free) < 2:
        return
    s, g = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
    grid = PlanningGrid.from_blocked(blocked)
    nodes = {int(c): k for k, c in enumerate(grid.node_cell)}
    ns, ng = nodes[s[0] * nx + s[1]], nodes[g[0] * nx + g[1]]
    path, cost = astar(grid, ns, ng)
    truth = grid_dijkstra(blocked, s, g)
    assert math.isclose(cost, truth, rel_tol=1e-9) or (math.isinf(cost) and math.isinf(truth))
    # Also the graph's own Dijkstra (scipy): same graph, second solver.
    d = dijkstra(grid.adjacency, indices=ns)[ng]
    assert math.isclose(cost, d, rel_tol=1e-9) or (math.isinf(cost) and math.isinf(d))
    if path:
        cells = np.array([divmod(int(grid.node_cell[k]), nx) for k in path])
        steps = np.diff(cells, axis=0)
        assert np.all(np.abs(steps).max(axis=1) == 1)
        for (r, c), (dr, dc) in zip(cells[:-1], steps):
            assert not blocked[r + dr, c + dc]
            if dr and dc:  # no corner cutting
                assert not blocked[r + dr, c] and not blocked[r, c + dc]
        assert math.isclose(np.hypot(*steps.T).sum(), cost, rel_tol=1e-9)


def test_corner_cutting_is_refused():
    blocked = np.array([[0, 1], [1, 0]], dtype=bool)
    grid = PlanningGrid.from_blocked(blocked)
    with pytest.raises(UnreachableGoalError):
        plan_global(grid, (0.5, 0.5), (1.5, 1.5))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=30),
    st.sampled_from([1, 3, 5, 7]),
)
def test_mean_filter_keeps_endpoints_and_averages(points, window):
    p = np.array(points)
    out = mean_filter(p, window)
    assert out.shape == p.shape
    assert np.array_equal(out[0], p[0]) or np.allclose(out[0], p[0], atol=1e-12)
    assert np.allclose(out[-1], p[-1], atol=1e-9)
    h = window // 2
    for i in range(h, len(p) - h):
        assert np.allclose(out[i], p[i - h : i + h + 1].mean(axis=0), atol=1e-9)


def test_mean_filter_rejects_even_windows():
    with pytest.raises(InputError, match="window"):
        mean_filter(np.zeros((4, 2)), 4)


# --- doors on the 1 m grid ------------------------------------------------------------------
T = 0.1  # wall thickness


def room_with_door(door_lo: float, door_w: float, wall_y: float) -> PriorMap:
    """10 m × 6 m room split by a wall at y = wall_y with a door of *clear* width door_w at x = door_lo."""
    segs = [
        [0, 0, 10, 0],
        [10, 0, 10, 6],
        [10, 6, 0, 6],
        [0, 6, 0, 0],
        [0, wall_y, door_lo - T / 2, wall_y],  # box ends lie T/2 beyond the segment ends
        [door_lo + door_w + T / 2, wall_y, 10, wall_y],
    ]
    return PriorMap.from_walls(segs, T, (-T / 2, -T / 2, 10 + T / 2, 6 + T / 2))


@settings(max_examples=25, deadline=None)
@given(st.floats(1.0, 8.0), st.floats(2.0, 4.0), st.floats(0.9, 1.2))
def test_doors_of_0p9_m_stay_passable_wherever_they_fall(door_lo, wall_y, door_w):
    prior = room_with_door(door_lo, door_w, wall_y)
    fine = prior.fine_grid()
    # The rasterised opening really is ~door_w wide (within a fine cell either side).
    row = fine.cell_of([[door_lo + door_w / 2, wall_y]])[0][0]
    assert abs((~fine.occupied[row, 1:-1]).sum() * fine.resolution - door_w) <= 2 * fine.resolution + 1e-9
    grid = prior.planning_grid(1.0, inflate_m=0.2)
    path = plan_global(grid, (1.0, 0.7), (8.8, 5.3))
    assert np.allclose(path.astar_xy[0], (1.0, 0.7)) and np.allclose(path.astar_xy[-1], (8.8, 5.3))
    assert np.allclose(path.smoothed_xy[0], (1.0, 0.7)) and np.allclose(path.smoothed_xy[-1], (8.8, 5.3))
    # The route's fine cells connect through the door: consecutive nodes are graph neighbours.
    assert all(grid.adjacency[a, b] > 0 for a, b in zip(path.nodes[:-1], path.nodes[1:]))


@pytest.mark.parametrize("wall_y", [3.0, 3.5, 3.27])
def test_a_door_narrower_than_the_robot_blocks_and_a_wall_inside_cells_is_never_crossed(wall_y):
    # 0.35 m clear < 0.4 m robot diameter: no route, whether the wall lies on a cell border or inside cells.
    grid = room_with_door(4.3, 0.35, wall_y).planning_grid(1.0, inflate_m=0.2)
    with pytest.raises(UnreachableGoalError, match="no collision-free route"):
        plan_global(grid, (1.0, 1.0), (8.0, 5.0))


def test_a_cell_split_by_a_wall_has_two_nodes():
    grid = room_with_door(4.3, 0.35, 3.5).planning_grid(1.0, inflate_m=0.2)
    nx = grid.shape[1]
    cells, counts = np.unique(grid.node_cell, return_counts=True)
    row3 = cells // nx == 3
    assert np.all(counts[row3 & (cells % nx >= 1) & (cells % nx <= 8)] == 2)


def test_obstacles_added_for_replanning_change_the_route():
    prior = room_with_door(4.55, 0.9, 3.5)
    grid = prior.planning_grid()
    before = plan_global(grid, (1.0, 1.0), (8.0, 5.0))
    # Fill the door with credible obstacle points: the route is gone.
    xs = np.arange(4.5, 5.55, 0.05)
    blocked = prior.add_obstacles(np.column_stack([xs, np.full_like(xs, 3.5)]), radius_m=0.05)
    with pytest.raises(UnreachableGoalError):
        plan_global(blocked.planning_grid(), (1.0, 1.0), (8.0, 5.0))
    assert before.cost_m > 0


# --- start / goal errors and snapping ---------------------------------------------------------
def test_errors_for_off_map_in_wall_and_unreachable():
    grid = room_with_door(4.55, 0.9, 3.5).planning_grid()
    with pytest.raises(OffMapError, match=r"start.*off the map"):
        plan_global(grid, (-3.0, 1.0), (8.0, 5.0))
    with pytest.raises(InWallError, match=r"goal.*inside a wall"):
        plan_global(grid, (1.0, 1.0), (3.0, 3.5))
    closed = room_with_door(4.55, 0.0, 3.5).planning_grid()
    with pytest.raises(UnreachableGoalError) as exc:
        plan_global(closed, (1.0, 1.0), (8.0, 5.0))
    assert isinstance(exc.value, PlanningError) and isinstance(exc.value, InputError)


def test_start_in_the_inflated_margin_is_snapped():
    grid = room_with_door(4.55, 0.9, 3.5).planning_grid(inflate_m=0.2)
    # 0.1 m from the wall surface (wall face at y = 3.45): free space, but inside the 0.2 m margin.
    path = plan_global(grid, (2.0, 3.35), (8.0, 5.0))
    assert 0.05 <= path.start_snap_m <= 0.2
    assert np.allclose(path.astar_xy[0], (2.0, 3.35))


def test_from_blocked_validates_input():
    with pytest.raises(InputError):
        PlanningGrid.from_blocked(np.zeros((0, 3)))


def _polyline_clear(grid, pts) -> bool:
    """Independent check: sample every segment at 1 cm; every sample on a fine cell the robot may use."""
    free = grid.fine_labels > 0
    for a, b in itertools.pairwise(pts):
        n = max(2, int(np.hypot(*(b - a)) / 0.01) + 1)
        q = a + np.linspace(0, 1, n)[1:-1, None] * (b - a)
        r = np.floor((q[:, 1] - grid.origin[1]) / grid.fine_resolution).astype(int)
        c = np.floor((q[:, 0] - grid.origin[0]) / grid.fine_resolution).astype(int)
        if not free[r, c].all():
            return False
    return True


@settings(max_examples=25, deadline=None)
@given(st.floats(1.0, 8.0), st.floats(2.0, 4.0), st.floats(0.9, 1.2))
def test_waypoint_polylines_never_cut_a_wall_near_a_door(door_lo, wall_y, door_w):
    # Representatives of neighbouring 1 m cells joined straight can cut a door's wall end; the repaired
    # A* points and the smoothed points must both keep the robot's centre on free fine cells.
    grid = room_with_door(door_lo, door_w, wall_y).planning_grid(1.0, inflate_m=0.2)
    path = plan_global(grid, (1.0, 0.7), (8.8, 5.3))
    assert _polyline_clear(grid, path.astar_xy)
    assert _polyline_clear(grid, path.smoothed_xy)
