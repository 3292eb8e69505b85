"""The layered costmap against independent truth: brute-force distances, a full recompute, closed forms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from floorline.errors import InputError
from floorline.mapping.costmap import LETHAL, CostmapConfig, LayeredCostmap, inflation_cost
from floorline.mapping.prior_map import PriorMap
from floorline.perception.obstacle_points import FrameObstacles

ROOM = [[0, 0, 8, 0], [8, 0, 8, 6], [8, 6, 0, 6], [0, 6, 0, 0]]


def room_costmap(**kw) -> LayeredCostmap:
    prior = PriorMap.from_walls(ROOM, 0.1, (-0.05, -0.05, 8.05, 6.05))
    return LayeredCostmap(prior, CostmapConfig(**kw), start_xy=(4.0, 3.0))


def hits(cam, pts) -> FrameObstacles:
    """Rays from ``cam`` that end on obstacle points ``pts`` (N, 2)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    d = np.hypot(*(pts - cam).T)
    return FrameObstacles(np.asarray(cam, float), pts, np.ones(len(pts), bool), d, np.zeros(len(pts)),
                          np.arange(len(pts)), 5.0)  # fmt: skip


def free_rays(cam, ends) -> FrameObstacles:
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    d = np.hypot(*(ends - cam).T)
    return FrameObstacles(np.asarray(cam, float), ends, np.zeros(len(ends), bool), d, np.zeros(len(ends)),
                          np.arange(len(ends)), 5.0)  # fmt: skip


@settings(max_examples=40, deadline=None)
@given(st.floats(0.3, 7.7), st.floats(0.3, 5.7))
def test_static_clearance_matches_brute_force_distance_to_wall_cells(x, y) -> None:
    cm = room_costmap()
    fine = PriorMap.from_walls(ROOM, 0.1, (-0.05, -0.05, 8.05, 6.05)).fine_grid()
    r, c = np.nonzero(fine.blocked)
    centres = fine.cell_centers(r, c)
    truth = min(float(np.min(np.hypot(*(centres - [x, y]).T))), cm.config.max_distance_m)
    # bilinear interpolation of a distance field between cell centres errs by at most ~half a cell
    assert abs(cm.static_clearance([[x, y]])[0] - truth) <= 0.5 * fine.resolution + 1e-6


def test_obstacle_becomes_credible_and_clearance_is_the_distance_to_its_cell() -> None:
    cm = room_costmap()
    cam = np.array([2.0, 3.0])
    p = np.array([[4.0, 3.0]])
    for _ in range(6):
        cm.update(hits(cam, p + np.array([[0.0, 0.0], [0.0, 0.03], [0.0, 0.06]])), cam)
    pts = cm.credible_points()
    assert len(pts) >= 2
    q = np.array([[4.0, 2.3]])
    truth = float(np.min(np.hypot(*(pts - q[0]).T)))
    assert cm.obstacle_clearance(q)[0] == pytest.approx(truth, abs=0.03)
    assert cm.clearance(q)[0] <= cm.static_clearance(q)[0]


@pytest.mark.parametrize("keep", [math.inf, 1.0])
def test_incremental_distance_field_equals_a_full_recompute(keep: float) -> None:
    # each frame's denoise runs only around the cells its rays touched; with a keep level too
    cm = room_costmap(denoise_keep_logodds=keep)
    rng = np.random.default_rng(3)
    cam = np.array([4.0, 3.0])
    for k in range(25):
        pts = rng.uniform([1, 1], [7, 5], (rng.integers(1, 6), 2))
        pts = np.vstack([pts, pts + np.array([0.0, 0.04])])  # pairs survive the denoise, singles do not
        frame = hits(cam, pts) if k % 3 else free_rays(cam, rng.uniform([1, 1], [7, 5], (40, 2)))
        cm.update(frame, cam)
        # the denoised credible set, updated inside the frame's box only, equals a whole-window pass
        np.testing.assert_array_equal(
            cm._credible, cm._denoise(cm.obstacles.credible_mask(), cm.obstacles.logodds)
        )
        full = ndimage.distance_transform_edt(~cm._credible) * cm.resolution if cm._credible.any() else None
        expect = np.full(cm._credible.shape, cm.config.max_distance_m) if full is None else np.minimum(
            full, cm.config.max_distance_m)  # fmt: skip
        np.testing.assert_allclose(cm._dyn_dist, expect, atol=1e-5)


def _brute_padded(
    cred: np.ndarray, res: float, cfg: CostmapConfig, static: np.ndarray | None = None
) -> np.ndarray:
    """Independent truth for the padded field: every credible cell's distance, thin ones (counted by
    brute force over the square neighbourhood, and ``static[r, c] >= thin_wall_m`` where given) less
    the pad, floored at 0, capped. With ``thin_isolation_m`` only isolated cells (few credible cells
    in their own small square, counted by brute force too) are candidates and count. With
    ``compact_pad_m`` the other cells of a group (grown by a breadth-first search that links cells
    within ``compact_link_m`` of a gap) whose bounding box has no side over ``compact_max_m`` are
    padded by that, under the same wall test."""
    k = max(1, round(0.5 * cfg.thin_window_m / res))
    rows, cols = np.nonzero(cred)
    ny, nx = cred.shape
    rr, cc = np.mgrid[0:ny, 0:nx]

    def count(mask: np.ndarray, r: int, c: int, h: int) -> int:
        return int(mask[max(r - h, 0) : r + h + 1, max(c - h, 0) : c + h + 1].sum())

    counted = cred.copy()
    if cfg.thin_isolation_m > 0:
        h = max(1, round(cfg.thin_isolation_m / res))
        for r, c in zip(rows, cols, strict=True):
            counted[r, c] = count(cred, r, c, h) <= cfg.thin_max_cells
    compact = np.zeros_like(cred)
    if cfg.compact_pad_m > 0:
        reach = 2 * int(0.5 * cfg.compact_link_m / res + 1e-9) + 1  # cells this far apart are linked
        seen = np.zeros_like(cred)
        for r, c in zip(rows, cols, strict=True):
            if seen[r, c]:
                continue
            group, todo = [], [(r, c)]
            seen[r, c] = True
            while todo:
                a, b = todo.pop()
                group.append((a, b))
                for da in range(-reach, reach + 1):
                    for db in range(-reach, reach + 1):
                        u, v = a + da, b + db
                        if 0 <= u < ny and 0 <= v < nx and cred[u, v] and not seen[u, v]:
                            seen[u, v] = True
                            todo.append((u, v))
            g = np.array(group)
            if (np.ptp(g, axis=0) + 1).max() * res <= cfg.compact_max_m + 1e-9:
                compact[g[:, 0], g[:, 1]] = True
    out = np.full(cred.shape, cfg.max_distance_m)
    for r, c in zip(rows, cols, strict=True):
        n = count(counted, r, c, k)
        d = np.hypot(rr - r, cc - c) * res
        thin = counted[r, c] and n <= cfg.thin_max_cells
        off_wall = static is None or static[r, c] >= cfg.thin_wall_m
        if thin and off_wall:
            d = np.maximum(d - cfg.thin_pad_m, 0.0)
        elif compact[r, c] and off_wall and not thin:
            d = np.maximum(d - cfg.compact_pad_m, 0.0)
        out = np.minimum(out, d)
    return out


def test_thin_returns_are_padded_and_walls_are_not() -> None:
    cm = room_costmap(denoise_min_group=1, thin_pad_m=0.12)
    cam = np.array([2.0, 3.0])
    pole = np.array([[4.0, 3.0]])
    wall = np.column_stack([np.full(20, 3.0), np.linspace(4.0, 5.0, 20)])  # 1 m of wall: not thin
    for _ in range(6):
        cm.update(hits(cam, np.vstack([pole, wall])), cam)
    # the pole's cell centre, and the closed form beyond it: clearance = distance − pad
    (pr, pc) = (int(v[0]) for v in cm.obstacles.cell_of(pole))
    centre = cm.obstacles.cell_centers(np.array([pr]), np.array([pc]))[0]
    for dx in (0.3, 0.5, 0.8):
        q = centre + np.array([0.0, -dx])
        assert cm.obstacle_clearance(q[None])[0] == pytest.approx(dx - 0.12, abs=1e-4)
    # next to the wall, the plain distance
    q = np.array([[3.0 - 0.5, 4.5]])
    wall_pts = cm.credible_points()
    wall_pts = wall_pts[wall_pts[:, 1] > 3.5]
    truth = float(np.min(np.hypot(*(wall_pts - q[0]).T)))
    assert cm.obstacle_clearance(q)[0] == pytest.approx(truth, abs=0.03)
    # off by default: the same pole is an unpadded cell for the camera modes
    plain = room_costmap(denoise_min_group=1)
    for _ in range(6):
        plain.update(hits(cam, pole), cam)
    assert plain.obstacle_clearance((centre + np.array([0.0, -0.5]))[None])[0] == pytest.approx(0.5, abs=1e-4)


def test_sparse_hits_on_a_known_wall_are_not_padded_but_a_pole_beside_it_is() -> None:
    # A wall met at a grazing angle returns lone hits 0.3 m apart: each alone in its square, so
    # "thin". With thin_wall_m they are the static wall the scan sees; a pole 0.48 m off it stays thin.
    cam = np.array([5.0, 3.5])
    wall_hits = np.column_stack([np.linspace(3.51, 6.51, 11), np.full(11, 5.99)])  # the room's top wall
    pole = np.array([[5.36, 5.51]])  # between two wall hits' columns, 0.48 m below them
    costmaps = {w: room_costmap(denoise_min_group=1, thin_pad_m=0.2, thin_wall_m=w) for w in (0.0, 0.1)}
    for cm in costmaps.values():
        for _ in range(10):  # the farthest hits (2.9 m) need 7 frames to become credible
            cm.update(hits(cam, np.vstack([wall_hits, pole])), cam)
    for w, cm in costmaps.items():
        pts = cm.credible_points()
        lone = pts[pts[:, 1] > 5.9]
        assert len(lone) == 11
        assert np.all(cm.static_clearance(lone) < 0.1)
        # half-way between two wall hits and 0.3 m below them: plain distance, or less the pad
        q = np.array([[lone[0, 0] + 0.15, lone[0, 1] - 0.3]])
        plain = float(np.min(np.hypot(*(lone - q[0]).T)))
        expect = plain if w > 0 else plain - 0.2
        assert cm.obstacle_clearance(q)[0] == pytest.approx(expect, abs=1e-4), w
        # the pole is padded in both
        c = cm.cell_centers(*cm.cell_of(pole))
        below = c + np.array([[0.0, -0.5]])
        assert cm.obstacle_clearance(below)[0] == pytest.approx(0.5 - 0.2, abs=1e-4), w


def test_isolation_lets_a_pole_beside_a_larger_object_be_padded_and_keeps_chair_legs_unpadded() -> None:
    # A lamp's pole 0.3 m from a capsule's outline: in the window test alone the outline's cells
    # count, and the pole's base goes unpadded; counting isolated cells only, the pole is padded.
    # A chair's four legs are isolated cells too, and count against each other in both.
    cam = np.array([2.0, 3.0])
    pole = np.array([[4.02, 3.02]])  # inside one cell, not on a corner
    t = np.linspace(-0.9, 0.9, 15)
    arc = np.array([4.30, 3.46]) + 0.16 * np.column_stack([-np.sin(t), -np.cos(t)])  # its lower side
    legs = np.array([[4.02, 1.52], [4.27, 1.52], [4.02, 1.77], [4.27, 1.77]])  # 0.25 m apart
    kw = dict(denoise_min_group=1, thin_pad_m=0.22, thin_window_m=0.65, thin_max_cells=2)
    plain, iso = room_costmap(**kw), room_costmap(**kw, thin_isolation_m=0.10)
    for cm in (plain, iso):
        for _ in range(6):
            cm.update(hits(cam, np.vstack([pole, arc, legs])), cam)
    pts = iso.credible_points()
    near = pts[np.hypot(*(pts - pole[0]).T) < 0.45]
    assert len(near) >= 4  # the outline lies within the pole's window
    below = iso.cell_centers(*iso.cell_of(pole)) + np.array([[0.0, -0.4]])  # away from the arc
    assert plain.obstacle_clearance(below)[0] == pytest.approx(0.4, abs=1e-4)
    assert iso.obstacle_clearance(below)[0] == pytest.approx(0.4 - 0.22, abs=1e-4)
    # the chair's legs: plain distance in both (half-way between two legs, 0.2 m outside the chair)
    q = np.array([[4.125, 1.325]])  # a cell centre: no interpolation between centres
    leg_cells = pts[pts[:, 1] < 2.2]
    truth = float(np.min(np.hypot(*(leg_cells - q[0]).T)))
    for cm in (plain, iso):
        assert cm.obstacle_clearance(q)[0] == pytest.approx(truth, abs=1e-4)
    # the outline itself is never padded: above it, the plain distance (a padded outline would
    # read 0.22 m less; the pole is farther than the outline from here, even padded)
    q = np.array([[4.325, 3.925]])  # a cell centre about 0.55 m above the outline's highest cell
    arc_cells = pts[pts[:, 1] > 3.2]
    truth = float(np.min(np.hypot(*(arc_cells - q[0]).T)))
    assert iso.obstacle_clearance(q)[0] == pytest.approx(truth, abs=1e-4)


@pytest.mark.parametrize(
    ("thin_wall_m", "thin_isolation_m", "compact_pad_m"),
    [(0.0, 0.0, 0.0), (0.4, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.08), (0.4, 0.1, 0.08)],
)
def test_incremental_padded_field_equals_a_brute_force_recompute(
    thin_wall_m: float, thin_isolation_m: float, compact_pad_m: float
) -> None:
    cm = room_costmap(denoise_min_group=1, thin_pad_m=0.12, max_distance_m=0.6, thin_wall_m=thin_wall_m,
                      thin_isolation_m=thin_isolation_m, compact_pad_m=compact_pad_m,
                      compact_max_m=0.3)  # fmt: skip
    rng = np.random.default_rng(5)
    cam = np.array([4.0, 3.0])
    # with the wall test on, points come near the room's walls too (within 0.4 m of them: never thin)
    lo, hi = ([2, 1.5], [6, 4.5]) if thin_wall_m == 0 else ([0.1, 0.1], [7.9, 5.9])
    for k in range(12):
        pts = rng.uniform(lo, hi, (rng.integers(1, 5), 2))
        if k % 2:  # a short wall now and then, so that cells change between thin and not thin
            x0 = rng.uniform(2, 5)
            pts = np.vstack([pts, np.column_stack([np.linspace(x0, x0 + 0.4, 9), np.full(9, pts[0, 1])])])
        if compact_pad_m and k % 3 == 0:  # a 0.2 m object now and then: compact, and not thin
            x0, y0 = rng.uniform([2, 1.5], [5.5, 4.5])
            pts = np.vstack([pts, np.column_stack([np.full(5, x0), np.linspace(y0, y0 + 0.2, 5)])])
        frame = hits(cam, pts) if k % 4 != 3 else free_rays(cam, rng.uniform([2, 1.5], [6, 4.5], (60, 2)))
        for _ in range(3 if thin_wall_m == 0 else 10):  # a cell needs a few hits to become credible
            cm.update(frame, cam)
    # the window here is 14 m over an 8 × 6 m room; compare where the room's cells are
    r, c = np.nonzero(cm._credible)
    r0, r1, c0, c1 = r.min() - 15, r.max() + 16, c.min() - 15, c.max() + 16
    r0, c0 = max(r0, 0), max(c0, 0)
    sub = cm._credible[r0:r1, c0:c1]
    # the static field at each window cell's centre, straight from the static layer (independent of
    # the window's cached copy)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    centres = cm.obstacles.cell_centers(rr.ravel(), cc.ravel())
    static = cm.static_clearance(centres).reshape(rr.shape)
    if thin_wall_m > 0:
        near_wall = sub & (static < thin_wall_m)
        assert near_wall.any()  # the case is exercised
    if compact_pad_m > 0:  # so is a compact group that is not thin
        assert (cm._compact_cells(sub) & ~cm._thin_cells(sub)).any()
    np.testing.assert_allclose(
        cm._dyn_dist[r0:r1, c0:c1], _brute_padded(sub, cm.resolution, cm.config, static), atol=1e-5
    )


def test_each_sensor_configures_its_obstacle_layer() -> None:
    from floorline.perception.modes import LidarPerception, make_perception
    from floorline.rig import RigConfig

    base = CostmapConfig()
    lidar = LidarPerception(RigConfig())
    # the chosen defaults (train split): Nav2's denoise keeping a lone cell from log-odds 1.5, and
    # thin cells (alone in a 0.65 m square among isolated cells, not by a wall) padded to 0.25 m
    # discs for a pole's base (round 18: isolation within 0.10 m; round 29: 0.25 m, not 0.22 m;
    # round 30: 0.10 m while a recovery has suspended the padding, and compact groups padded 0.12 m)
    assert lidar.costmap_config(base) == replace(
        base,
        denoise_min_group=2,
        thin_pad_m=0.25,
        suspended_pad_m=0.10,
        compact_pad_m=0.12,
        compact_max_m=0.45,
        denoise_keep_logodds=1.5,
        thin_wall_m=0.10,
        thin_window_m=0.65,
        thin_isolation_m=0.10,
    )
    lidar.denoise_min_group, lidar.thin_pad_m = 1, 0.12
    cfg = lidar.costmap_config(base)
    assert cfg.denoise_min_group == 1 and cfg.thin_pad_m == 0.12
    # perfect masks: the base obstacle layer, with a lethal radius 5 cm beyond the robot's (round 14)
    assert make_perception("oracle", RigConfig()).costmap_config(base) == replace(base, lethal_margin_m=0.05)
    # the camera (chosen on train-split worlds, rounds 9 and 13): base denoise, a lone cell kept from
    # log-odds 3.0 (a camera's speckle is more frequent than a lidar's), round 8's lidar padding, and a
    # cell thin with up to 4 credible cells in its square (a pole's jittering junctions), and twice
    # Eq. 6's K1 (round 21: a pole seen for a few frames becomes credible)
    camera = make_perception("classic", RigConfig())
    assert camera.costmap_config(base) == replace(
        base,
        denoise_keep_logodds=3.0,
        thin_pad_m=0.22,
        thin_wall_m=0.10,
        thin_window_m=0.65,
        thin_max_cells=4,
        occupancy=replace(base.occupancy, k_hit=0.8),
    )
    camera.thin_pad_m = None  # None keeps the base costmap's value
    assert camera.costmap_config(base).thin_pad_m == base.thin_pad_m
    camera.thin_max_cells = 6
    assert camera.costmap_config(base).thin_max_cells == 6


def test_a_sensor_may_set_its_lethal_margin_and_stop_clearance() -> None:
    from floorline.control.lqr import LQRConfig
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig

    base, ctrl = CostmapConfig(robot_radius_m=0.2), LQRConfig()
    camera = make_perception("classic", RigConfig())
    # None (the default) keeps the base values and the speed floor is the sensor's
    assert camera.costmap_config(base).lethal_margin_m == base.lethal_margin_m
    assert camera.controller_config(ctrl).limits.stop_clearance_m == ctrl.limits.stop_clearance_m
    camera.lethal_margin_m, camera.stop_clearance_m = 0.05, 0.24
    assert camera.costmap_config(base).lethal_radius_m == pytest.approx(0.25)
    limits = camera.controller_config(ctrl).limits
    assert limits.stop_clearance_m == 0.24
    assert limits.regulated_min_speed_mps == camera.regulated_min_speed_mps
    # the regulation stops the robot inside the new clearance, where the base one let it creep
    assert limits.speed(0.0, 0.0, 0.235, 5.0) == 0.0
    assert ctrl.limits.speed(0.0, 0.0, 0.235, 5.0) > 0.0
    # the oracle's chosen setting (train split, round 14)
    oracle = make_perception("oracle", RigConfig())
    assert oracle.costmap_config(base).lethal_radius_m == pytest.approx(0.25)
    assert oracle.controller_config(ctrl).limits.stop_clearance_m == 0.24


def test_a_sensor_may_set_its_top_speed() -> None:
    from floorline.control.lqr import LQRConfig
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig

    ctrl = LQRConfig()
    camera = make_perception("classic", RigConfig())
    assert camera.controller_config(ctrl).limits.max_speed_mps == ctrl.limits.max_speed_mps  # None keeps it
    camera.max_speed_mps = 0.35
    limits = camera.controller_config(ctrl).limits
    assert limits.max_speed_mps == 0.35
    # on a straight path far from obstacles and goal the policy drives at the top speed, no faster
    assert limits.speed(0.0, 0.0, 5.0, 20.0) == pytest.approx(0.35)
    assert ctrl.limits.speed(0.0, 0.0, 5.0, 20.0) == pytest.approx(ctrl.limits.max_speed_mps)


def test_denoise_drops_isolated_cells_and_keeps_groups() -> None:
    cm = room_costmap(denoise_min_group=2)
    raw = np.zeros((10, 10), bool)
    raw[2, 2] = True  # isolated
    raw[6, 6] = raw[6, 7] = True  # a pair
    raw[0, 9] = raw[1, 8] = True  # a diagonal pair is 8-connected
    out = cm._denoise(raw)
    assert not out[2, 2] and out[6, 6] and out[6, 7] and out[0, 9] and out[1, 8]
    cm3 = room_costmap(denoise_min_group=3)
    assert not cm3._denoise(raw).any()
    # a cell seen again and again (log-odds at the keep level) stays even alone: a thin post
    lo = np.where(raw, 1.0, 0.0)
    lo[2, 2] = cm.config.denoise_keep_logodds
    kept = cm._denoise(raw, lo)
    assert kept[2, 2] and kept[6, 6]


def test_a_lone_cell_seen_again_and_again_survives_denoise_through_update() -> None:
    # The keep level must act in the running costmap, not only when _denoise is called by hand:
    # one pole hit (one 5 cm cell) per frame from 1.01 m. Each frame adds k_hit / 1.01 m ≈ 0.4 log-odds.
    cam = np.array([3.0, 3.0])
    pole = np.array([[4.01, 3.01]])  # inside one cell, off its edges
    kept = room_costmap(denoise_min_group=2, denoise_keep_logodds=2.0)
    dropped = room_costmap(denoise_min_group=2)
    k_hit = kept.config.occupancy.k_hit
    centre = kept.cell_centers(*kept.cell_of(pole))  # the hit cell's centre, where clearance is 0
    for frame in range(1, 9):
        for cm in (kept, dropped):
            cm.update(hits(cam, pole), cam)
        level = frame * k_hit / float(np.hypot(*(pole[0] - cam)))
        # below the keep level denoise drops the lone cell in both; at or above it, only the default does
        assert (kept.obstacle_clearance(centre)[0] < 1e-6) == (level >= 2.0), frame
        assert dropped.obstacle_clearance(centre)[0] == pytest.approx(dropped.config.max_distance_m)
    assert len(kept.credible_points()) == 1 and len(dropped.credible_points()) == 0


def test_inflation_cost_closed_form() -> None:
    cfg = CostmapConfig(robot_radius_m=0.2, lethal_margin_m=0.03, inflation_radius_m=1.0, cost_scaling=3.0)
    d = np.array([0.0, 0.229, 0.23, 0.5, 1.0, 1.01])
    c = inflation_cost(d, cfg)
    assert c[0] == LETHAL and c[1] == LETHAL
    assert c[2] == 252
    assert c[3] == round(252 * math.exp(-3.0 * (0.5 - 0.23)))
    assert c[4] == round(252 * math.exp(-3.0 * (1.0 - 0.23))) and c[5] == 0


def test_rolling_window_keeps_obstacles_in_place_and_memory_fixed() -> None:
    prior = PriorMap.from_walls([[0, 0, 40, 0], [40, 0, 40, 6], [40, 6, 0, 6], [0, 6, 0, 0]], 0.1,
                                (-0.05, -0.05, 40.05, 6.05))  # fmt: skip
    cm = LayeredCostmap(prior, CostmapConfig(window_m=8.0), start_xy=(2.0, 3.0))
    before = cm.obstacles.logodds.nbytes
    cam = np.array([2.0, 3.0])
    for _ in range(6):
        cm.update(hits(cam, [[4.0, 3.0], [4.0, 3.03], [4.0, 3.06]]), cam)
    assert cm.obstacle_clearance([[4.0, 3.0]])[0] < 0.05
    cm.update(None, (4.5, 3.0))  # a small move: the window shifts, the obstacle stays where it is
    assert cm.obstacle_clearance([[4.0, 3.0]])[0] < 0.05
    cm.update(None, (30.0, 3.0))  # far away: it falls out of the window and is forgotten
    assert cm.obstacle_clearance([[4.0, 3.0]])[0] == pytest.approx(cm.config.max_distance_m)
    assert cm.obstacles.logodds.nbytes == before
    x0, y0, x1, y1 = cm.window_bounds
    assert x0 < 30.0 < x1 and y0 < 3.0 < y1


def test_clear_beyond_forgets_far_cells_and_keeps_near_ones() -> None:
    cm = room_costmap()
    cam = np.array([2.0, 3.0])
    for _ in range(12):  # the far pair, 4 m away, needs ~9 sightings (K1 / 4 m each)
        cm.update(
            hits(cam, [[2.6, 3.0], [2.6, 3.03], [2.6, 3.06], [6.0, 3.0], [6.0, 3.03], [6.0, 3.06]]), cam
        )
    forgotten = cm.clear_beyond(cam, 1.0)
    assert forgotten >= 2
    assert cm.obstacle_clearance([[2.6, 3.0]])[0] < 0.05
    assert cm.obstacle_clearance([[6.0, 3.0]])[0] > 1.0


def test_confidence_weights_scale_the_increment() -> None:
    a, b = room_costmap(), room_costmap()
    cam = np.array([2.0, 3.0])
    f = hits(cam, [[4.0, 3.0]])
    a.update(f, cam)
    b.update(f, cam, weights=[0.25])
    r, c = a.obstacles.cell_of([[4.0, 3.0]])
    la, lb = a.obstacles.logodds[r[0], c[0]], b.obstacles.logodds[r[0], c[0]]
    assert la > 0 and lb == pytest.approx(0.25 * la)


def test_bad_config_is_an_input_error() -> None:
    with pytest.raises(InputError, match="window_m"):
        CostmapConfig(window_m=0.01)
    with pytest.raises(InputError, match="max_distance_m"):
        CostmapConfig(max_distance_m=0.1)


def test_warehouse_map_costmap_is_bounded(nav2_maps) -> None:
    from floorline.io.map_server import load_map

    prior = PriorMap.from_map(load_map(nav2_maps / "warehouse.yaml"))
    cm = LayeredCostmap(prior, CostmapConfig(), start_xy=(0.0, 0.0))
    assert cm.static_resolution == pytest.approx(0.03)  # the static layer keeps the map's own cells
    assert cm.nbytes() < 200 * 2**20


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.sampled_from([1, 3, 5, 13]), st.integers(0, 2**31 - 1))
def test_box_count_matches_a_brute_force_count(ny, nx, side, seed) -> None:
    from floorline.mapping.costmap import _box_count

    mask = np.random.default_rng(seed).random((ny, nx)) < 0.3
    h = side // 2
    padded = np.pad(mask, h)
    truth = np.array([[padded[r : r + side, c : c + side].sum() for c in range(nx)] for r in range(ny)])
    np.testing.assert_array_equal(_box_count(mask, side), truth)
    # a strided view (a block of the window) counts the same as its copy
    big = np.pad(mask, ((0, 0), (0, 3)))
    np.testing.assert_array_equal(_box_count(big[:, :nx], side), truth)


def _mapped_pole(**kw):
    """A costmap (``kw``) that has seen one pole at (4, 3) from (2, 3), the camera, and a query point
    0.5 m south of the pole's cell centre."""
    cm = room_costmap(denoise_min_group=1, **kw)
    cam = np.array([2.0, 3.0])
    pole = np.array([[4.0, 3.0]])
    for _ in range(6):
        cm.update(hits(cam, pole), cam)
    (pr, pc) = (int(v[0]) for v in cm.obstacles.cell_of(pole))
    q = (cm.obstacles.cell_centers(np.array([pr]), np.array([pc]))[0] + np.array([0.0, -0.5]))[None]
    return cm, cam, pole, q


def test_suspended_padding_gives_the_plain_distance_and_restoring_gives_the_padded_one_back() -> None:
    cm, cam, pole, q = _mapped_pole(thin_pad_m=0.12)
    assert cm.padding_active
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.12, abs=1e-4)
    cm.suspend_padding(True)
    assert not cm.padding_active
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5, abs=1e-4)
    # frames while suspended keep the plain field, incrementally as over the whole window
    for _ in range(3):
        cm.update(hits(cam, pole), cam)
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5, abs=1e-4)
    cm.suspend_padding(False)
    assert cm.padding_active
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.12, abs=1e-4)
    # without padding configured there is nothing to suspend
    assert not room_costmap(denoise_min_group=1).padding_active


def test_a_suspended_pad_keeps_a_smaller_disc_while_the_padding_is_off() -> None:
    cm, cam, pole, q = _mapped_pole(thin_pad_m=0.25, suspended_pad_m=0.10)
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.25, abs=1e-4)
    cm.suspend_padding(True)
    assert not cm.padding_active  # the full guess is off ...
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.10, abs=1e-4)  # ... a 0.10 m disc stays
    for _ in range(3):  # incremental updates while suspended keep the smaller disc
        cm.update(hits(cam, pole), cam)
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.10, abs=1e-4)
    cm.suspend_padding(False)
    assert cm.obstacle_clearance(q)[0] == pytest.approx(0.5 - 0.25, abs=1e-4)


def test_a_compact_group_is_padded_and_a_long_one_is_not() -> None:
    # a pot's ring as the scan cuts it (radius 0.15 m: compact) and 1 m of a partition (not compact)
    cm = room_costmap(denoise_min_group=1, compact_pad_m=0.12, compact_max_m=0.45)
    cam = np.array([2.0, 3.0])
    a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 25) + math.pi  # the half the camera sees
    ring = np.column_stack([4.0 + 0.15 * np.cos(a), 3.0 + 0.15 * np.sin(a)])
    wall = np.column_stack([np.full(21, 3.5), np.linspace(4.2, 5.2, 21)])
    for _ in range(6):
        cm.update(hits(cam, np.vstack([ring, wall])), cam)
    cred = cm.credible_points()
    ring_cells = cred[np.hypot(*(cred - [4.0, 3.0]).T) < 0.3]
    wall_cells = cred[cred[:, 1] > 4.0]
    assert len(ring_cells) > 2 and len(wall_cells) > 10

    def centre(x: float, y: float) -> np.ndarray:  # the cell centre there (no interpolation)
        r, c = cm.obstacles.cell_of(np.array([[x, y]]))
        return cm.obstacles.cell_centers(r, c)

    # a point 0.6 m left of the pot: the nearest ring cell's distance less the pad
    q = centre(3.25, 3.0)
    truth = float(np.min(np.hypot(*(ring_cells - q[0]).T)))
    assert cm.obstacle_clearance(q)[0] == pytest.approx(truth - 0.12, abs=1e-4)
    # beside the partition: the plain distance
    q = centre(3.0, 4.7)
    truth = float(np.min(np.hypot(*(wall_cells - q[0]).T)))
    assert cm.obstacle_clearance(q)[0] == pytest.approx(truth, abs=1e-4)
    # a recovery's suspension takes the compact pad off, down to ``suspended_compact_pad_m``
    cm.suspend_padding(True)
    q = centre(3.25, 3.0)
    truth = float(np.min(np.hypot(*(ring_cells - q[0]).T)))
    assert cm.obstacle_clearance(q)[0] == pytest.approx(truth, abs=1e-4)
    kept = room_costmap(denoise_min_group=1, compact_pad_m=0.12, suspended_compact_pad_m=0.05)
    for _ in range(6):
        kept.update(hits(cam, np.vstack([ring, wall])), cam)
    kept.suspend_padding(True)
    assert kept.obstacle_clearance(q)[0] == pytest.approx(truth - 0.05, abs=1e-4)
    with pytest.raises(InputError, match="suspended_compact_pad_m"):
        CostmapConfig(compact_pad_m=0.12, suspended_compact_pad_m=0.2)


@pytest.mark.parametrize("bad", [-0.01, 0.3, math.nan])
def test_costmap_config_refuses_a_suspended_pad_outside_zero_to_the_pad(bad: float) -> None:
    with pytest.raises(InputError, match="suspended_pad_m"):
        CostmapConfig(thin_pad_m=0.25, suspended_pad_m=bad)


@settings(max_examples=15, deadline=None)
@given(st.integers(20, 160), st.integers(20, 160), st.integers(0, 2**31 - 1))
def test_capped_distance_is_bit_reproducible_and_equals_scipy(ny, nx, seed) -> None:
    """The distance field is the same float32 bits on every call and for every buffer alignment, and
    equals scipy's exact transform bit for bit. OpenCV's own result was not: on a 97 x 133 grid the
    same input gave values one ulp apart on 168 of 300 calls, and that ulp changed episode outcomes."""
    from floorline.mapping.costmap import _capped_edt

    rng = np.random.default_rng(seed)
    src = rng.random((ny, nx)) < 0.02
    src[rng.integers(ny), rng.integers(nx)] = True
    truth = np.minimum(
        ndimage.distance_transform_edt(~src).astype(np.float32) * np.float32(0.05), np.float32(1.5)
    )
    keep = []  # allocations between calls move the buffers OpenCV is handed
    for k in range(40):
        keep.append(np.empty(int(rng.integers(1, 4000)), np.uint8))
        buf = np.zeros(ny * nx + 16, dtype=bool)
        view = buf[k % 16 : k % 16 + ny * nx].reshape(ny, nx)
        view[:] = src
        np.testing.assert_array_equal(_capped_edt(view, 0.05, 1.5), truth)
    # a cap of more than 2^10 cells takes the float64 path, with the same result
    far = np.minimum(
        ndimage.distance_transform_edt(~src).astype(np.float32) * np.float32(0.05), np.float32(60.0)
    )
    np.testing.assert_array_equal(_capped_edt(src, 0.05, 60.0), far)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 120),
    st.integers(1, 120),
    st.sampled_from([0.03, 0.05, 0.1]),
    st.floats(0.3, 1.5),
    st.floats(0.0, 0.3),
    st.integers(0, 2**31 - 1),
)
def test_compiled_thin_padding_equals_the_distance_transform_bit_for_bit(ny, nx, res, cap, pad, seed) -> None:
    """Stamping each thin cell's disc gives the bits of the second distance transform it replaces
    (which reads the same float32 field), at the block's rim too, and a disc of ``pad`` around each
    thin cell measured against brute force."""
    from floorline.mapping.costmap import _capped_edt, _pad_thin, _pad_thin_numpy

    rng = np.random.default_rng(seed)
    cred = rng.random((ny, nx)) < 0.05
    thin = cred & (rng.random((ny, nx)) < 0.3)
    thin[rng.integers(ny), rng.integers(nx)] = True
    thin[0, nx - 1] = True  # a corner: discs clipped by the block's edge
    base = _capped_edt(cred | thin, res, cap)
    ref, got = base.copy(), base.copy()
    _pad_thin_numpy(ref, thin, res, cap, pad)
    _pad_thin(got, thin, res, cap, pad)
    np.testing.assert_array_equal(got, ref)
    # stamped only where the caller keeps the block (a recompute keeps its inner region): same bits there
    r0, c0 = int(rng.integers(ny)), int(rng.integers(nx))
    keep = (slice(r0, int(rng.integers(r0, ny)) + 1), slice(c0, int(rng.integers(c0, nx)) + 1))
    part = base.copy()
    _pad_thin(part, thin, res, cap, pad, keep)
    np.testing.assert_array_equal(part[keep], ref[keep])
    # independent truth: the distance to the nearest thin cell centre less pad, floored at 0
    r, c = np.nonzero(thin)
    yy, xx = np.mgrid[0:ny, 0:nx]
    brute = np.sqrt(np.min((yy[..., None] - r) ** 2 + (xx[..., None] - c) ** 2, axis=-1)) * res
    want = np.minimum(base, np.clip(np.minimum(brute, cap + pad) - pad, 0.0, None))
    np.testing.assert_allclose(got, want, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.floats(0.01, 0.2), st.integers(0, 2**31 - 1))
def test_compiled_bilinear_equals_numpy_bit_for_bit_and_is_exact_on_a_plane(ny, nx, res, seed) -> None:
    """The compiled interpolation gives numpy's bits (inside, outside, at the rim, for NaN points and
    for strided fields), and both reproduce a plane exactly, which bilinear interpolation must."""
    from floorline.mapping.costmap import _bilinear, _bilinear_numpy

    rng = np.random.default_rng(seed)
    origin = rng.uniform(-5, 5, 2)
    # a strided view, as the static layer's
    field_ = rng.random((ny + 2, nx + 2)).astype(np.float32)[1:-1, 1:-1]
    span = np.array([nx, ny]) * res
    xy = origin + rng.uniform(-0.3, 1.3, (300, 2)) * span
    xy[:3] = [[np.nan, 0.0], [0.0, np.inf], [np.nan, np.nan]]
    xy[3] = origin  # the lower-left rim
    xy[4] = origin + span  # the upper-right rim
    np.testing.assert_array_equal(
        _bilinear(field_, origin, res, xy, 7.5), _bilinear_numpy(field_, origin, res, xy, 7.5)
    )
    one = xy[5:6]
    np.testing.assert_array_equal(
        _bilinear(field_, origin, res, one, 7.5), _bilinear_numpy(field_, origin, res, one, 7.5)
    )
    if nx >= 2 and ny >= 2:
        # a plane sampled at the cell centres, queried between the outermost centres
        cx = origin[0] + (np.arange(nx) + 0.5) * res
        cy = origin[1] + (np.arange(ny) + 0.5) * res
        plane = (0.3 * cx[None, :] - 1.7 * cy[:, None] + 2.0).astype(np.float64)
        q = np.column_stack([rng.uniform(cx[0], cx[-1], 50), rng.uniform(cy[0], cy[-1], 50)])
        np.testing.assert_allclose(_bilinear(plane, origin, res, q, 0.0), 0.3 * q[:, 0] - 1.7 * q[:, 1] + 2.0,
                                   atol=1e-9)  # fmt: skip


def test_a_sensor_may_set_its_hit_increment() -> None:
    from floorline.mapping.errors import MappingInputError
    from floorline.mapping.occupancy import OccupancyGrid
    from floorline.perception.modes import make_perception
    from floorline.perception.obstacle_points import FrameObstacles
    from floorline.rig import RigConfig

    base = CostmapConfig(robot_radius_m=0.2)
    for mode in ("lidar", "oracle", "blind"):  # None keeps the grid's
        assert make_perception(mode, RigConfig()).costmap_config(base).occupancy == base.occupancy
    camera = make_perception("classic", RigConfig())
    assert camera.k_hit == 0.8  # the camera segmenters' (round 21, train split)
    occ = camera.costmap_config(base).occupancy
    assert occ.k_hit == 0.8 and occ.k_miss == base.occupancy.k_miss
    # the increment of Eq. 6 doubles: one frame at 1.6 m moves a cell by 0.8 / 1.6 = 0.5
    grid = OccupancyGrid.from_bounds((0.0, 0.0, 4.0, 4.0), occ)
    frame = FrameObstacles(np.array([0.5, 2.0]), np.array([[2.1, 2.0]]), np.array([True]), np.array([1.6]),
                           np.array([0.0]), np.array([0]), 5.0)  # fmt: skip
    grid.update(frame)
    r, c = grid.cell_of(np.array([[2.1, 2.0]]))
    assert grid.logodds[r[0], c[0]] == pytest.approx(0.5)
    camera.k_hit = -1.0
    with pytest.raises(MappingInputError, match="k_hit"):
        camera.costmap_config(base)


def test_clear_beyond_may_keep_confirmed_cells() -> None:
    cm = room_costmap()
    cam = np.array([2.0, 3.0])
    strong = [[4.0, 3.0], [4.0, 3.03], [4.0, 3.06]]
    weak = [[4.0, 4.5], [4.0, 4.53], [4.0, 4.56]]
    for _ in range(20):  # 20 sightings at ~2 m: K1/2 m each, well past log-odds 2.5 (clamped at 3.5)
        cm.update(hits(cam, strong), cam)
    for _ in range(6):  # 6 sightings at ~2.5 m: credible (> 0.85), below 2.5
        cm.update(hits(cam, weak), cam)
    lo = cm.obstacles.logodds
    rs, cs = cm.obstacles.cell_of(strong)
    rw, cw = cm.obstacles.cell_of(weak)
    assert np.all(lo[rs, cs] >= 2.5) and np.all((lo[rw, cw] > 0.85) & (lo[rw, cw] < 2.5))
    pts = cm.credible_points()
    n_weak = int(
        np.sum(np.hypot(*(pts[:, None, :] - np.asarray(weak)[None]).transpose(2, 0, 1)).min(1) < 0.08)
    )
    forgotten = cm.clear_beyond(cam, 1.0, keep_logodds=2.5)
    assert forgotten == n_weak > 0
    assert cm.obstacle_clearance([[4.0, 3.0]])[0] < 0.05  # confirmed: kept
    assert cm.obstacle_clearance([[4.0, 4.53]])[0] > 0.5  # weak: forgotten
    assert cm.clear_beyond(cam, 1.0) > 0  # without the keep level the confirmed cells go too
    assert cm.obstacle_clearance([[4.0, 3.0]])[0] > 1.0
