"""Bounds by expansion: closed-form clearances on a straight line, and the vectorised run search
against a plain loop."""

from __future__ import annotations

import numpy as np

from floorline.planning.bounds import _expand, lateral_bounds
from floorline.planning.reference_line import ReferenceLine
from floorline.planning.rough_path import (
    RoughPathConfig,
    lateral_grid,
    lateral_samples,
    obstacle_tree,
    rough_path,
)

STRAIGHT = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [30.0, 0.0]]))


def test_expand_matches_a_loop():
    rng = np.random.default_rng(2)
    free = rng.random((200, 30)) < 0.7
    idx = rng.integers(0, 30, 200)
    free[np.arange(200), idx] = True
    lo, hi = _expand(free, idx)
    for i in range(200):
        a = b = idx[i]
        while a > 0 and free[i, a - 1]:
            a -= 1
        while b < 29 and free[i, b + 1]:
            b += 1
        assert (lo[i], hi[i]) == (a, b)


def test_single_point_obstacle_gives_the_closed_form_bound():
    cfg = RoughPathConfig(radius=0.25)
    buffer = 0.1
    pts = np.array([[5.0, -0.5]])  # 0.5 m right of the line at s = 5
    st = np.arange(51) * cfg.ds
    g = lateral_grid(STRAIGHT, st, lateral_samples(cfg), obstacle_tree(pts), max_range=2.0)
    rough = rough_path(g, 0.0, cfg)
    b = lateral_bounds(g, rough, cfg.radius, buffer, half_width=1.5)
    i = int(np.argmin(np.abs(st - 5.0)))
    # At s = 5 the clearance of l is |l + 0.5|: free for l ≥ −0.5 + 0.35 → first sample −0.15.
    assert np.isclose(b.l_min[i], -0.15) and np.isclose(b.l_max[i], 1.5)
    # Every station against a walk on the closed-form clearance sqrt((s − 5)² + (l + 0.5)²).
    for k in range(len(st)):
        clear = np.hypot(st[k] - 5.0, g.l + 0.5)
        j = int(rough.index[k])
        thr = 0.35 if clear[j] >= 0.35 else 0.25
        a = b_ = j
        while a > 0 and clear[a - 1] >= thr:
            a -= 1
        while b_ < len(g.l) - 1 and clear[b_ + 1] >= thr:
            b_ += 1
        assert np.isclose(b.l_min[k], max(g.l[a], -1.5)), k
        assert np.isclose(b.l_max[k], min(g.l[b_], 1.5)), k
    far = np.abs(st - 5.0) > 0.36
    assert np.allclose(b.l_min[far], -1.5) and np.allclose(b.l_max[far], 1.5)
    clear = np.hypot(st[:, None] - 5.0, np.stack([b.l_min, b.l_max], 1) + 0.5)
    assert np.all(clear >= 0.35 - 1e-9)


def test_bounds_hold_past_a_blockage():
    cfg = RoughPathConfig()
    ys = np.arange(-3.0, 3.01, 0.05)
    pts = np.column_stack([np.full_like(ys, 5.0), ys])
    st = np.arange(51) * cfg.ds
    g = lateral_grid(STRAIGHT, st, lateral_samples(cfg), obstacle_tree(pts), max_range=2.0)
    rough = rough_path(g, 0.0, cfg)
    b = lateral_bounds(g, rough, cfg.radius, 0.1, half_width=2.0)
    k = rough.reached - 1
    assert np.allclose(b.l_min[k:], b.l_min[k]) and np.allclose(b.l_max[k:], b.l_max[k])
