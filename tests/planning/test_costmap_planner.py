"""Cost-aware A* on the costmap: never lethal, as short as Dijkstra when costs are off, narrow gaps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from floorline.mapping.costmap import CostmapConfig, LayeredCostmap
from floorline.mapping.prior_map import PriorMap
from floorline.planning.costmap_planner import CostmapPlannerConfig, NoRouteError, plan_on_costmap

ROOM = [[0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4], [0, 4, 0, 0]]


def costmap_with_wall(gap_lo: float, gap_hi: float) -> LayeredCostmap:
    """A room split by a wall at x = 4 with one gap [gap_lo, gap_hi] in y."""
    segs = [*ROOM, [4, 0, 4, gap_lo], [4, gap_hi, 4, 4]]
    prior = PriorMap.from_walls(segs, 0.1, (-0.05, -0.05, 8.05, 4.05))
    return LayeredCostmap(prior, CostmapConfig(), start_xy=(1.0, 2.0))


def dijkstra_length(free: np.ndarray, res: float, a: tuple[int, int], b: tuple[int, int]) -> float:
    """8-connected shortest path over ``free`` cells (scipy's Dijkstra: the independent solver)."""
    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = slice(0, ny - dr), slice(dr, ny)
        c0 = slice(max(0, -dc), nx - max(0, dc))
        c1 = slice(max(0, dc), nx - max(0, -dc) if dc < 0 else nx)
        ok = free[r0, c0] & free[r1, c1]
        rows.append(idx[r0, c0][ok])
        cols.append(idx[r1, c1][ok])
        w.append(np.full(int(ok.sum()), math.hypot(dr, dc) * res))
    g = sparse.csr_matrix(
        (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(ny * nx,) * 2
    )
    d = dijkstra(g, directed=False, indices=idx[a])
    return float(d[idx[b]])


def test_route_keeps_the_lethal_clearance_and_goes_through_the_gap() -> None:
    cm = costmap_with_wall(2.5, 3.5)
    path = plan_on_costmap(cm, (1.0, 1.0), (7.0, 1.0))
    lethal = cm.config.lethal_radius_m
    assert np.all(cm.clearance(path.reference.xy[2:-2]) >= lethal - 1e-6)
    through = path.reference.xy[np.argmin(np.abs(path.reference.xy[:, 0] - 4.0))]
    assert 2.5 < through[1] < 3.5


def test_without_costs_the_route_is_as_short_as_dijkstra() -> None:
    cm = costmap_with_wall(2.5, 3.5)
    path = plan_on_costmap(cm, (1.0, 1.0), (7.0, 1.0), CostmapPlannerConfig(cost_weight=0.0))
    a_len = path.reference.length
    free = cm.clearance_grid() >= cm.config.lethal_radius_m
    r, c = cm.cell_of(np.array([[1.0, 1.0], [7.0, 1.0]]))
    truth = dijkstra_length(free, cm.resolution, (int(r[0]), int(c[0])), (int(r[1]), int(c[1])))
    # An 8-connected grid path overestimates the Euclidean shortest path by at most 1/cos(22.5°)
    # (8.2 %); the pulled any-angle route must lie between the two (a cell's diagonal of slack for the
    # exact end points and the spline).
    slack = 2 * math.sqrt(2) * cm.resolution
    assert truth / 1.0824 - slack <= a_len <= truth + slack


def test_a_gap_narrower_than_the_lethal_diameter_is_no_route() -> None:
    cm = costmap_with_wall(2.0, 2.0 + 0.42)  # 0.32 m clear between the walls' faces < 2 × 0.23
    with pytest.raises(NoRouteError, match="no route"):
        plan_on_costmap(cm, (1.0, 1.0), (7.0, 1.0))
    wide = costmap_with_wall(2.0, 2.0 + 0.7)  # 0.6 m clear: a 0.4 m robot passes
    path = plan_on_costmap(wide, (1.0, 1.0), (7.0, 1.0))
    assert path.reference.xy[-1] == pytest.approx([7.0, 1.0], abs=1e-6)


def test_cost_weight_prefers_the_wide_passage_over_the_narrow_short_one() -> None:
    # Two gaps: a narrow one on the straight line, a wide one 1.2 m aside.
    segs = [*ROOM, [4, 0, 4, 0.8], [4, 1.45, 4, 2.2], [4, 3.8, 4, 4]]
    prior = PriorMap.from_walls(segs, 0.1, (-0.05, -0.05, 8.05, 4.05))
    # Start and goal 1.5 m from the wall: pyastar2d charges a diagonal step like a straight one, so
    # from farther away the detour through the wide gap would cost no more steps, and the "short"
    # route would be a tie broken by the search order.
    cm = LayeredCostmap(prior, CostmapConfig(), start_xy=(2.5, 1.1))
    short = plan_on_costmap(cm, (2.5, 1.1), (5.5, 1.1), CostmapPlannerConfig(cost_weight=0.0))
    safe = plan_on_costmap(cm, (2.5, 1.1), (5.5, 1.1), CostmapPlannerConfig(cost_weight=10.0))

    def y_at_wall(p):
        return p.reference.xy[np.argmin(np.abs(p.reference.xy[:, 0] - 4.0)), 1]

    assert 0.8 < y_at_wall(short) < 1.45
    assert 2.2 < y_at_wall(safe) < 3.8
    assert cm.clearance(safe.reference.xy).min() > cm.clearance(short.reference.xy).min()


def test_a_gap_at_the_lethal_radius_is_taken_only_when_it_is_the_only_way() -> None:
    """Two tiers: a gap whose best cells keep the lethal radius but not half a cell more is avoided
    while a wider way exists, and still taken when it is the only way (cost weight 0, so only the
    tiers decide)."""
    y_at_wall = lambda p: p.reference.xy[np.argmin(np.abs(p.reference.xy[:, 0] - 4.0)), 1]  # noqa: E731
    for walls, only_way in (([[4, 0, 4, 0.8], [4, 1.35, 4, 2.2], [4, 3.8, 4, 4]], False),
                            ([[4, 0, 4, 0.8], [4, 1.35, 4, 4]], True)):  # fmt: skip
        prior = PriorMap.from_walls([*ROOM, *walls], 0.1, (-0.05, -0.05, 8.05, 4.05))
        cm = LayeredCostmap(prior, CostmapConfig(), start_xy=(2.5, 1.05))
        lethal, res = cm.config.lethal_radius_m, cm.resolution
        # the precondition, read off the costmap: the narrow gap's best cells lie between the tiers
        clear = cm.clearance_grid()
        r0, c0 = (int(v[0]) for v in cm.cell_of(np.array([4.0, 0.8])))
        r1, _ = (int(v[0]) for v in cm.cell_of(np.array([4.0, 1.35])))
        peak = float(clear[r0 : r1 + 1, c0 - 1 : c0 + 2].max(axis=0).min())
        assert lethal <= peak < lethal + 0.5 * res
        one = plan_on_costmap(
            cm, (2.5, 1.05), (5.5, 1.05), CostmapPlannerConfig(cost_weight=0.0, route_margin_cells=0)
        )
        two = plan_on_costmap(cm, (2.5, 1.05), (5.5, 1.05), CostmapPlannerConfig(cost_weight=0.0))
        assert 0.8 < y_at_wall(one) < 1.35  # one tier: the short way through the narrow gap
        if only_way:
            assert 0.8 < y_at_wall(two) < 1.35
        else:
            assert 2.2 < y_at_wall(two) < 3.8
            assert cm.clearance(two.cells_xy).min() >= lethal + 0.5 * res - 1e-6


def test_start_inside_a_lethal_zone_can_still_leave() -> None:
    cm = costmap_with_wall(1.0, 3.0)
    path = plan_on_costmap(cm, (3.8, 2.0), (7.0, 2.0))  # 0.15 m from the wall's face: inside lethal
    assert path.reference.length > 3.0


_CRASH_GRID = """
import sys
import numpy as np, pyastar2d
from floorline.planning.costmap_planner import quantize_weights
rng = np.random.default_rng(2)
for trial in range(49):  # trial 48 of this stream made pyastar2d 1.1.4 segfault with raw float weights
    c = rng.random((400, 400)).astype(np.float32)
    w = (1.0 + 3.0 * c**3).astype(np.float32)
    w[rng.random((400, 400)) < 0.05] = np.inf
    s = tuple(int(v) for v in rng.integers(0, 400, 2)); g = tuple(int(v) for v in rng.integers(0, 400, 2))
    w[s] = 1; w[g] = 1
if sys.argv[1] == "quantized":
    w = quantize_weights(w)
p = pyastar2d.astar_path(w, s, g, allow_diagonal=True)
d = np.abs(np.diff(p, axis=0)).max(axis=1)
assert tuple(p[0]) == s and tuple(p[-1]) == g and d.max() == 1 and d.min() == 1
print("route", len(p))
"""


def test_quantized_weights_keep_pyastar2d_from_crashing() -> None:
    """pyastar2d stores path lengths at push time; float32 rounding can put them out of step with the
    predecessor chain and its walk then reads past the start. Quantized weights add exactly."""
    import subprocess
    import sys

    from floorline.planning.costmap_planner import WEIGHT_QUANTUM, quantize_weights

    w = quantize_weights(np.array([1.0, 1.0 + 1e-4, 2.71828, np.inf]))
    assert np.isinf(w[3]) and np.all(w[:3] * WEIGHT_QUANTUM == np.round(w[:3] * WEIGHT_QUANTUM))
    out = subprocess.run(
        [sys.executable, "-c", _CRASH_GRID, "quantized"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("route")


class GridField:
    """A clearance field given cell by cell (m), read between cell centres by bilinear interpolation
    (scipy's ``map_coordinates``, a second implementation of the costmap's own), with the master
    grid's cell conventions (origin at 0, rows along y)."""

    def __init__(self, clear: np.ndarray, res: float = 0.05) -> None:
        self.grid = np.asarray(clear, dtype=np.float32)
        self.resolution = res
        self.config = CostmapConfig()

    def clearance_grid(self) -> np.ndarray:
        return self.grid.copy()

    def clearance(self, xy) -> np.ndarray:
        from scipy.ndimage import map_coordinates

        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u, v = xy[:, 0] / self.resolution - 0.5, xy[:, 1] / self.resolution - 0.5
        return map_coordinates(self.grid.astype(float), [v, u], order=1, mode="nearest")

    def cell_of(self, xy):
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        c = np.floor(xy / self.resolution).astype(np.int64)
        return c[:, 1], c[:, 0]

    def cell_centers(self, rows, cols) -> np.ndarray:
        r, c = np.asarray(rows), np.asarray(cols)
        return np.column_stack([(c + 0.5) * self.resolution, (r + 0.5) * self.resolution])


def two_rooms(chain_value: float, diagonal: bool, straight: bool) -> GridField:
    """Two open rooms (clearance 1 m) in a field of lethal cells (0.1 m), joined by a one-cell
    passage whose cells hold ``chain_value``: a diagonal chain (each step to a corner neighbour) and/or
    a straight row (a longer way round, below)."""
    g = np.full((80, 80), 0.1)
    g[5:25, 5:25] = 1.0  # the start's room
    g[45:65, 45:65] = 1.0  # the goal's room
    if diagonal:
        for k in range(25, 45):
            g[k, k] = chain_value
    if straight:
        g[70, 15:56] = chain_value  # down from the start's room, along row 70, up to the goal's
        g[25:71, 15] = chain_value
        g[65:71, 55] = chain_value
    return GridField(g)


def test_a_diagonal_gap_whose_cells_keep_the_radius_but_whose_corners_do_not_is_no_route() -> None:
    """Every cell of the chain keeps the lethal radius, so A* alone takes it; between two diagonal
    cells the line crosses a corner that reads the mean of two chain cells and two lethal ones, and
    no sideways offset clears it: the local planner would refuse it, so the checking replanner does.
    Without the check (the default, round 22's behaviour) the chain is handed over."""
    cm = two_rooms(CostmapConfig().lethal_radius_m + 0.01, diagonal=True, straight=False)
    corner = cm.clearance(np.array([[30 * 0.05, 30 * 0.05]]))[0]  # the corner between (29,29), (30,30)
    assert corner < cm.config.lethal_radius_m  # the precondition
    with pytest.raises(NoRouteError, match="too narrow for that along any line"):
        plan_on_costmap(
            cm, (0.75, 0.75), (2.75, 2.75), CostmapPlannerConfig(route_margin_cells=0, check_route=True)
        )
    unchecked = plan_on_costmap(cm, (0.75, 0.75), (2.75, 2.75), CostmapPlannerConfig(route_margin_cells=0))
    assert cm.clearance(unchecked.reference.xy[1:-1]).min() < corner + 0.01


def test_the_replanner_takes_the_longer_way_a_robot_can_drive_over_a_diagonal_gap() -> None:
    lethal = CostmapConfig().lethal_radius_m
    cm = two_rooms(lethal + 0.01, diagonal=True, straight=True)
    path = plan_on_costmap(
        cm, (0.75, 0.75), (2.75, 2.75), CostmapPlannerConfig(route_margin_cells=0, check_route=True)
    )
    xy = path.reference.xy
    assert xy[:, 1].min() < 70 * 0.05  # went down to the straight row, not along the diagonal
    assert np.all(cm.clearance(xy[1:-1]) >= lethal - 1e-6)


def test_nudge_moves_points_sideways_until_they_clear_a_post() -> None:
    """A straight line 0.15 m from a post, target 0.25 m: the points near the post move along the
    normal (x unchanged) by just enough; the ends stay; the rest of the line is untouched."""
    from floorline.planning.costmap_planner import _nudge_clear

    res = 0.05
    rc = (np.arange(60) + 0.5) * res
    X, Y = np.meshgrid(rc, rc)
    post = np.array([1.5, 1.65])
    cm = GridField(np.hypot(X - post[0], Y - post[1]), res)
    pts = np.column_stack([np.arange(0.5, 2.5 + 1e-9, 0.025), np.full(81, 1.5)])
    out, short = _nudge_clear(cm, pts, 0.25, 0.255)
    assert not short.any()
    assert np.all(cm.clearance(out) >= 0.25 - 0.005)  # bilinear reads a cone's tip a little short
    np.testing.assert_allclose(out[:, 0], pts[:, 0], atol=1e-9)
    np.testing.assert_allclose(out[[0, -1]], pts[[0, -1]])
    moved = np.abs(out[:, 1] - 1.5) > 1e-9
    assert np.all(out[moved, 1] < 1.5)  # away from the post, never towards it
    assert np.abs(out[:, 1] - 1.5).max() <= 0.15 + 1e-9
    far = np.abs(pts[:, 0] - post[0]) > 0.5
    assert not moved[far].any()


@settings(max_examples=25, deadline=None)
@given(st.floats(-1.0, 1.0), st.lists(st.floats(0.35, 0.7), min_size=12, max_size=12),
       st.floats(0.5, 3.5), st.floats(0.5, 3.5))  # fmt: skip
def test_every_replanned_reference_keeps_the_lethal_radius_along_its_whole_length(
    slant, spacing, y0, y1
) -> None:
    """A slanted row of posts (0.1 m thick, in the prior) whose gaps lie around the lethal diameter,
    between start and goal: every reference the replanner hands over keeps the lethal radius at
    every 5 cm sample of its length (the DP's question), or there is no route; never a route the
    local planner must refuse."""
    ys = np.cumsum([0.0, *spacing])
    ys = ys[ys <= 4.0]
    segs = [*ROOM] + [[4.0 + slant * (y - 2.0) / 2.0, y, 4.0 + slant * (y - 2.0) / 2.0 + 1e-3, y] for y in ys]
    prior = PriorMap.from_walls(segs, 0.1, (-0.05, -0.05, 8.05, 4.05))
    cm = LayeredCostmap(prior, CostmapConfig(), start_xy=(1.0, y0))
    lethal = cm.config.lethal_radius_m
    start, goal = np.array([1.0, y0]), np.array([7.0, y1])
    try:
        path = plan_on_costmap(cm, start, goal, CostmapPlannerConfig(route_margin_cells=0, check_route=True))
    except NoRouteError:
        return
    assert np.all(cm.clearance(path.reference.xy) >= lethal - 1e-6)
