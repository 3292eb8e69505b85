"""Occupancy grid: Bresenham exactness, convergence, spurious sightings, clearing time."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.mapping.errors import MappingInputError
from floorline.mapping.occupancy import (
    OccupancyConfig,
    OccupancyGrid,
    bresenham_rays,
    bresenham_reference,
)
from floorline.perception.obstacle_points import FrameObstacles


def fan_frame(
    radius: float | np.ndarray,
    obstacle: bool,
    cam=(0.0, 0.0),
    n: int = 640,
    half_fov: float = math.radians(40),
    near: float = 0.0,
) -> FrameObstacles:
    """Rays from ``cam`` over ±half_fov around +x, each ending at distance ``radius``."""
    ang = np.linspace(-half_fov, half_fov, n)
    r = np.broadcast_to(np.asarray(radius, dtype=float), ang.shape)
    cam = np.asarray(cam, dtype=float)
    end = cam + r[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return FrameObstacles(
        camera_xy=cam,
        end_xy=end,
        is_obstacle=np.full(n, obstacle),
        dist=r.copy(),
        near_dist=np.full(n, near),
        columns=np.arange(n),
        max_range_m=5.0,
    )


def grid(config: OccupancyConfig | None = None) -> OccupancyGrid:
    return OccupancyGrid.from_bounds((-1.0, -5.0, 6.0, 5.0), config)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(-40, 40),
    st.integers(-40, 40),
    st.lists(st.tuples(st.integers(-60, 60), st.integers(-60, 60)), min_size=1, max_size=12),
)
def test_vectorised_bresenham_equals_scalar_reference(x0, y0, ends):
    ends_a = np.array(ends)
    ray, i, x, y = bresenham_rays(x0, y0, ends_a[:, 0], ends_a[:, 1])
    for k, (x1, y1) in enumerate(ends):
        got = list(zip(x[ray == k].tolist(), y[ray == k].tolist()))
        assert got == bresenham_reference(x0, y0, x1, y1)
        assert i[ray == k].tolist() == list(range(len(got)))


def test_reference_bresenham_is_a_connected_line_through_the_exact_line():
    # Independent truth: each cell is 8-connected to the next and within half a cell of the true line.
    rng = np.random.default_rng(3)
    for _ in range(200):
        x0, y0, x1, y1 = rng.integers(-30, 30, 4).tolist()
        cells = np.array(bresenham_reference(x0, y0, x1, y1))
        assert tuple(cells[0]) == (x0, y0) and tuple(cells[-1]) == (x1, y1)
        assert np.all(np.abs(np.diff(cells, axis=0)).max(axis=1) == 1) or len(cells) == 1
        d = np.array([x1 - x0, y1 - y0], dtype=float)
        if np.any(d):
            rel = cells - [x0, y0]
            perp = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / np.abs(d).max()
            assert perp.max() <= 0.5 + 1e-9


def test_consistent_observations_converge_to_occupied():
    cfg = OccupancyConfig()
    g = grid(cfg)
    rng = np.random.default_rng(0)
    # A wall along x = 2 seen through a fan: ray length 2 / cos(angle) (at most 2.61 m).
    ang = np.linspace(-math.radians(40), math.radians(40), 640)
    for _ in range(30):
        cam = rng.normal(0.0, 0.01, 2)
        r = (2.0 - cam[0]) / np.cos(ang)
        g.update(fan_frame(r, True, cam=cam))
    pts = g.credible_points()
    assert len(pts) > 0
    # Every credible cell lies on the wall (within a cell and a bit of jitter).
    assert np.all(np.abs(pts[:, 0] - 2.0) <= 0.08)
    # The wall is covered over the fan: credible cells span |y| up to 2·tan 40°.
    ys = pts[:, 1]
    span = 2.0 * math.tan(math.radians(40))
    bins = np.arange(-span + 0.1, span - 0.1, 0.05)
    covered = np.isin(np.floor(bins / 0.05), np.floor(ys / 0.05))
    assert covered.mean() > 0.95
    # The floor in front of the wall is free.
    rows, cols = g.cell_of(np.array([[1.0, 0.0], [1.5, 0.3], [0.5, -0.2]]))
    assert np.all(g.probability()[rows, cols] < 0.2)


def test_deterministic_convergence_takes_the_predicted_number_of_frames():
    cfg = OccupancyConfig()
    g = grid(cfg)
    d = 2.5
    n = math.ceil(cfg.l_threshold / (cfg.k_hit / d) + 1e-12)
    frame = fan_frame(d, True, n=64)
    hit_rows, hit_cols = g.cell_of(frame.end_xy)
    for _ in range(n - 1):
        g.update(frame)
    assert not g.credible_mask()[hit_rows, hit_cols].any()
    g.update(frame)
    assert g.credible_mask()[hit_rows, hit_cols].all()


@settings(max_examples=40, deadline=None)
@given(st.floats(0.05, 5.0))
def test_a_spurious_obstacle_seen_once_stays_below_threshold(d):
    cfg = OccupancyConfig()
    g = grid(cfg)
    g.update(fan_frame(d, True, n=32))
    assert not g.credible_mask().any()
    assert g.logodds.max() <= cfg.k_hit / cfg.min_dist_m + 1e-12


def test_a_removed_obstacle_clears_within_the_stated_number_of_frames():
    cfg = OccupancyConfig()
    g = grid(cfg)
    seen = fan_frame(2.0, True)
    for _ in range(40):  # +0.2 per frame: saturated at l_max
        g.update(seen)
    old = g.credible_mask().copy()
    assert old.sum() > 50
    assert np.isclose(g.logodds[old].max(), cfg.l_max)
    # The obstacle is gone: the same fan now sees floor out to 4 m (rays of length 4 m, no hit).
    gone = fan_frame(4.0, False)
    n = cfg.frames_to_clear(4.0)
    assert n == math.ceil((cfg.l_max - cfg.l_threshold) / (cfg.k_miss / 4.0))
    for _ in range(n - 1):
        g.update(gone)
    assert (g.credible_mask() & old).any()  # not before the stated count...
    g.update(gone)
    assert not g.credible_mask().any()  # ...and all gone at it


def test_each_cell_is_updated_once_per_frame():
    cfg = OccupancyConfig()
    g = grid(cfg)
    frame = fan_frame(np.linspace(1.0, 3.0, 640), False)
    g.update(frame)
    r, c = g.cell_of(frame.camera_xy)
    # 640 rays cross the camera's cell; it is decremented once, by the strongest ray (the shortest).
    assert math.isclose(g.logodds[r[0], c[0]], -cfg.k_miss / 1.0)


def test_a_hit_wins_over_misses_in_the_same_frame():
    cfg = OccupancyConfig()
    g = grid(cfg)
    # Ray 0 ends as an obstacle at (1, 0); ray 1 passes through that cell to (2, 0).
    frame = FrameObstacles(
        camera_xy=np.zeros(2),
        end_xy=np.array([[1.025, 0.025], [2.025, 0.025]]),
        is_obstacle=np.array([True, False]),
        dist=np.array([1.025, 2.025]),
        near_dist=np.zeros(2),
        columns=np.arange(2),
        max_range_m=5.0,
    )
    g.update(frame)
    r, c = g.cell_of([1.025, 0.025])
    assert math.isclose(g.logodds[r[0], c[0]], cfg.k_hit / 1.025)


def test_blind_zone_is_not_cleared():
    g = grid()
    g.logodds[:] = 1.0
    g.update(fan_frame(3.0, False, near=1.0))
    r, c = g.cell_of([[0.5, 0.0], [2.0, 0.0]])
    assert g.logodds[r[0], c[0]] == 1.0
    assert g.logodds[r[1], c[1]] < 1.0


def test_rays_beyond_the_grid_range_are_cut_and_are_not_obstacles():
    cfg = OccupancyConfig(max_range_m=3.0)
    g = grid(cfg)
    for _ in range(20):
        g.update(fan_frame(4.5, True, n=64))
    assert not g.credible_mask().any()
    r, c = g.cell_of([[4.4, 0.0], [2.9, 0.0]])
    assert not g.observed[r[0], c[0]]
    assert g.observed[r[1], c[1]]


def test_to_ros_marks_unknown_free_and_occupied():
    g = grid()
    frame = fan_frame(2.0, True, n=64)
    for _ in range(40):
        g.update(frame)
    m = g.to_ros()
    assert m.data.dtype == np.int8 and m.data.shape == g.shape
    assert (m.data == -1).sum() > 0
    r, c = g.cell_of([frame.end_xy[32], [1.0, 0.0]])
    assert m.data[r[0], c[0]] >= 97  # saturated: p = 1/(1+e^-3.5) = 0.97
    assert m.data[r[1], c[1]] <= 20
    x, y = m.cell_to_world(r[0], c[0])
    assert np.hypot(x - frame.end_xy[32, 0], y - frame.end_xy[32, 1]) < 0.05


def test_bad_config_is_an_input_error():
    with pytest.raises(MappingInputError, match="k_hit"):
        OccupancyConfig(k_hit=0)
    with pytest.raises(MappingInputError, match="threshold_prob"):
        OccupancyConfig(threshold_prob=0.3)


def _rays(cam, ends, obstacle, band=None) -> FrameObstacles:
    cam = np.asarray(cam, dtype=float)
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    return FrameObstacles(
        camera_xy=cam,
        end_xy=ends,
        is_obstacle=np.asarray(obstacle, dtype=bool),
        dist=np.hypot(*(ends - cam).T),
        near_dist=np.zeros(len(ends)),
        columns=np.arange(len(ends)),
        max_range_m=5.0,
        end_band_m=None if band is None else np.asarray(band, dtype=float),
    )


def test_the_band_before_a_camera_junction_is_not_cleared():
    """A camera ray with ``end_band_m`` leaves the cells within the band before its end untouched;
    the same ray without a band (a lidar's) clears every cell up to its end."""
    cfg = OccupancyConfig(hit_guard_cells=0)
    end = [2.025, 0.025]  # a cell centre, 40 cells along +x from the camera's cell
    with_band, without = grid(cfg), grid(cfg)
    for g in (with_band, without):
        g.logodds[:] = 1.0
    with_band.update(_rays([0.025, 0.025], [end], [True], band=[0.2]))
    without.update(_rays([0.025, 0.025], [end], [True]))
    xs = 2.025 - 0.05 * np.arange(1, 8)  # the cells 1..7 before the end
    r, c = with_band.cell_of(np.column_stack([xs, np.full(7, 0.025)]))
    dec = cfg.k_miss / 2.0
    # 0.2 m = 4 cells: offsets 1–3 lie strictly within the band, 4 and beyond are cleared
    np.testing.assert_allclose(with_band.logodds[r, c], [1, 1, 1, 1 - dec, 1 - dec, 1 - dec, 1 - dec])
    np.testing.assert_allclose(without.logodds[r, c], 1 - dec)
    re, ce = with_band.cell_of([end])
    assert math.isclose(with_band.logodds[re[0], ce[0]], 1.0 + cfg.k_hit / 2.0)


def test_a_thin_obstacle_whose_hit_jitters_between_two_cells_becomes_credible():
    """A pole on the boundary of cells A and B: its junction falls in A, then B, then A...; a ray that
    grazes it passes through the other cell to the floor behind. With the hit guard (camera frames) each
    cell keeps what its hits added, in closed form; clearing up to the end cell (lidar frames), the
    grazing ray takes more than the hit adds, and the pole never becomes credible."""
    cfg = OccupancyConfig()
    cam = [0.025, 0.025]
    a, b = [2.025, 0.025], [2.025, 0.075]  # adjacent cells across the rays
    # free rays through A and through B, ending 5 cells behind the pole (stronger than the hit)
    graze_a, graze_b = [2.275, 0.025], [2.275, 0.025 + 0.05 * 2.25 / 2.0]

    def frames(band):
        on_a = _rays(cam, [a, graze_b], [True, False], None if band is None else [0.0, 0.0])
        on_b = _rays(cam, [b, graze_a], [True, False], None if band is None else [0.0, 0.0])
        return on_a, on_b

    guarded, plain = grid(cfg), grid(cfg)
    for g, band in ((guarded, 0.0), (plain, None)):
        on_a, on_b = frames(band)
        for _ in range(10):
            g.update(on_a)
            g.update(on_b)
    ra, ca = guarded.cell_of([a])
    rb, cb = guarded.cell_of([b])
    assert math.isclose(guarded.logodds[ra[0], ca[0]], 10 * cfg.k_hit / 2.0)
    assert math.isclose(guarded.logodds[rb[0], cb[0]], 10 * cfg.k_hit / math.hypot(2.0, 0.05))
    assert guarded.credible_mask()[ra[0], ca[0]] and guarded.credible_mask()[rb[0], cb[0]]
    assert not plain.credible_mask()[ra[0], ca[0]] and not plain.credible_mask()[rb[0], cb[0]]
    assert plain.logodds[ra[0], ca[0]] < 0


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 10_000),
    st.integers(1, 60),
    st.sampled_from([None, 0.0, 0.3]),
    st.integers(0, 2),
)
def test_numpy_and_numba_kernels_give_the_same_map(seed, n, band_scale, guard):
    pytest.importorskip("numba")
    rng = np.random.default_rng(seed)
    cfg = OccupancyConfig(hit_guard_cells=guard)
    cam = rng.uniform([0.0, -1.0], [1.0, 1.0])
    ends = cam + rng.uniform(0.2, 5.5, n)[:, None] * np.column_stack(
        [np.cos(a := rng.uniform(-1.2, 1.2, n)), np.sin(a)]
    )
    obstacle = rng.random(n) < 0.6
    band = None if band_scale is None else band_scale * rng.random(n) * obstacle
    frame = _rays(cam, ends, obstacle, band)
    frame = FrameObstacles(frame.camera_xy, frame.end_xy, frame.is_obstacle, frame.dist,
                           rng.uniform(0.0, 0.8, n), frame.columns, 5.0, frame.end_band_m)  # fmt: skip
    w = rng.uniform(0.0, 1.0, n)
    maps = []
    for kernel in ("numpy", "numba"):
        g = grid(cfg)
        g.logodds[:] = rng.uniform(-2.0, 3.5, g.shape) if not maps else maps[0][2]
        start = g.logodds.copy()
        g.update(frame, w, kernel=kernel)
        g.update(frame, w, kernel=kernel)
        maps.append((g.logodds.copy(), g.observed.copy(), start))
    np.testing.assert_allclose(maps[0][0], maps[1][0], atol=1e-12)
    assert np.array_equal(maps[0][1], maps[1][1])


def test_a_bad_hit_guard_is_an_input_error():
    for bad in (-1, 1.5, True):
        with pytest.raises(MappingInputError, match="hit_guard_cells"):
            OccupancyConfig(hit_guard_cells=bad)
