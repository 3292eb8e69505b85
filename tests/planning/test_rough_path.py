# ruff: noqa: E741  (``l`` is the Frenet lateral offset)
"""DP rough path: optimality against exhaustive search, obstacle avoidance, blocked corridors."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.planning.reference_line import ReferenceLine
from floorline.planning.rough_path import (
    LateralGrid,
    RoughPathConfig,
    lateral_grid,
    lateral_samples,
    obstacle_tree,
    rough_path,
)

STRAIGHT = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [30.0, 0.0]]))


def grid_for(points: np.ndarray, cfg: RoughPathConfig, n: int = 51, s0: float = 0.0) -> LateralGrid:
    st = s0 + np.arange(n) * cfg.ds
    return lateral_grid(STRAIGHT, st, lateral_samples(cfg), obstacle_tree(points), max_range=2.0)


def chain_cost(l: np.ndarray, d: np.ndarray, cfg: RoughPathConfig) -> float:
    """Eq. 8 summed over stations 1..n−1 for a chain ``l`` with clearances ``d`` (station 0 free)."""
    c = cfg.w1 * np.abs(l[1:]) + cfg.w2 * np.maximum(-d[1:], -cfg.d0) + cfg.w3 * np.abs(np.diff(l))
    return float(np.sum(c))


def test_dp_is_optimal_against_exhaustive_search():
    cfg = RoughPathConfig(dl=0.1, l_max=0.3, radius=0.2, max_step=0.2, w1=1.0, w2=3.0, w3=2.0)
    rng = np.random.default_rng(11)
    for trial in range(6):
        pts = np.column_stack([rng.uniform(0.0, 1.2, 4), rng.uniform(-0.6, 0.6, 4)])
        g = grid_for(pts, cfg, n=6)
        l0 = float(rng.uniform(-0.2, 0.2))
        res = rough_path(g, l0, cfg)
        lg = g.l
        best, best_chain = np.inf, None
        for chain in itertools.product(range(len(lg)), repeat=5):
            l = np.concatenate([[l0], lg[list(chain)]])
            d = np.concatenate([[np.inf], g.clearance[np.arange(1, 6), list(chain)]])
            if np.any(d[1:] < cfg.radius) or np.any(np.abs(np.diff(l)) > cfg.max_step + 1e-9):
                continue
            c = chain_cost(l, d, cfg)
            if c < best - 1e-12:
                best, best_chain = c, l
        if best_chain is None:
            assert res.status == "blocked", trial
        else:
            assert res.ok, trial
            assert res.cost == np.float64(best) or abs(res.cost - best) < 1e-9, trial


def test_free_corridor_returns_to_the_reference():
    cfg = RoughPathConfig()
    res = rough_path(grid_for(np.empty((0, 2)), cfg), 0.8, cfg)
    assert res.ok
    assert res.l[0] == 0.8
    assert np.all(np.abs(np.diff(res.l)) <= cfg.max_step + 1e-9)
    assert np.allclose(res.l[10:], 0.0)


def test_obstacle_on_the_line_is_avoided_on_the_roomier_side():
    cfg = RoughPathConfig()
    # A 0.6 m block centred 0.1 m right of the line at s = 4..4.6.
    xs, ys = np.meshgrid(np.arange(4.0, 4.61, 0.05), np.arange(-0.4, 0.21, 0.05))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    g = grid_for(pts, cfg)
    res = rough_path(g, 0.0, cfg)
    assert res.ok
    rows = np.arange(len(res.s))
    assert np.all(g.clearance[rows[1:], res.index[1:]] >= cfg.radius)
    beside = (res.s >= 4.0) & (res.s <= 4.6)
    assert np.all(res.l[beside] > 0.2 + cfg.radius - 1e-9)  # passes on the left


def test_wall_across_the_corridor_blocks():
    cfg = RoughPathConfig()
    ys = np.arange(-3.0, 3.01, 0.05)
    pts = np.column_stack([np.full_like(ys, 5.0), ys])
    res = rough_path(grid_for(pts, cfg), 0.0, cfg)
    assert res.status == "blocked" and not res.ok
    # Stations up to the wall minus the radius are reachable, none beyond.
    last_s = res.s[res.reached - 1]
    assert 5.0 - cfg.radius - cfg.ds - 1e-9 <= last_s < 5.0 - cfg.radius + 1e-9
    assert not np.isfinite(res.cost)


def test_free_beyond_the_goal():
    cfg = RoughPathConfig()
    ys = np.arange(-3.0, 3.01, 0.05)
    pts = np.column_stack([np.full_like(ys, 31.0), ys])  # a wall 1 m behind the line's end
    st = 25.0 + np.arange(51) * cfg.ds
    g = lateral_grid(STRAIGHT, st, lateral_samples(cfg), obstacle_tree(pts), 2.0, free_beyond_s=30.25)
    assert rough_path(g, 0.0, cfg).ok


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 40), st.integers(1, 60), st.integers(0, 7), st.floats(0.0, 0.9),
       st.booleans(), st.integers(0, 2**31 - 1))  # fmt: skip
def test_compiled_dp_equals_the_numpy_station_loop_bit_for_bit(n, J, K, blocked, nans, seed):
    """Costs and choices agree exactly, blocked (inf) samples, unreachable rows and NaN included."""
    from floorline.planning import rough_path as rp

    rng = np.random.default_rng(seed)
    node = rng.random((n, J)) * 5.0
    node[rng.random((n, J)) < blocked] = np.inf
    if nans:
        node[rng.random((n, J)) < 0.05] = np.nan
    edge = np.abs(np.arange(-K, K + 1)) * 0.1
    a = np.full((n, J), np.inf)
    a[1] = node[1] + rng.random(J)
    b, ch_a, ch_b = a.copy(), np.zeros((n, J), np.int64), np.zeros((n, J), np.int64)
    with np.errstate(invalid="ignore"):
        rp._dp_numpy(a, ch_a, node, edge)
    rp._dp_kernel()(b, ch_b, node, edge)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ch_a, ch_b)
