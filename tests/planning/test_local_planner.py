# ruff: noqa: E741  (``l`` is the Frenet lateral offset)
"""Local planner: clearance in random feasible scenes, blocked scenes, stitching under flicker,
fallbacks, bad perception and the dynamic weight."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.planning.frenet import frenet_to_cartesian
from floorline.planning.local_planner import LocalPlanner, LocalPlannerConfig
from floorline.planning.piecewise_jerk import QPResult
from floorline.planning.reference_line import ReferenceLine
from floorline.planning.rough_path import PointClearance


def curved_line(seed: int) -> ReferenceLine:
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 30.0, 31)
    amp, wl = rng.uniform(0.0, 2.0), rng.uniform(8.0, 16.0)
    return ReferenceLine.from_waypoints(np.column_stack([x, amp * np.sin(2 * np.pi * x / wl)]))


def ring(center: np.ndarray, r: float, step: float = 0.04) -> np.ndarray:
    a = np.arange(0.0, 2 * np.pi, step / r)
    return center + r * np.column_stack([np.cos(a), np.sin(a)])


def lane_scene(seed: int, ref: ReferenceLine) -> tuple[np.ndarray, callable]:
    """Obstacle rings placed outside a 0.5 m half-width lane l_free(s) (a slow sine), so a corridor
    with clearance ≥ 0.5 m always exists."""
    rng = np.random.default_rng(seed + 100)
    a, b, ph = rng.uniform(0.0, 0.8), rng.uniform(0.3, 0.6), rng.uniform(0, 2 * np.pi)

    def l_free(s):
        return a * np.sin(b * s + ph)

    pts = []
    for _ in range(10):
        s = rng.uniform(2.0, 24.0)
        r = rng.uniform(0.1, 0.35)
        side = rng.choice([-1.0, 1.0])
        l = l_free(s) + side * (0.5 + r + rng.uniform(0.0, 0.8))
        pts.append(ring(frenet_to_cartesian(ref, s, l), r))
    return np.concatenate(pts), l_free


def densify(xy: np.ndarray, step: float = 0.02) -> np.ndarray:
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.arange(0.0, s[-1] + 1e-12, step)
    return np.column_stack([np.interp(u, s, xy[:, 0]), np.interp(u, s, xy[:, 1])])


def start_pose(ref: ReferenceLine, s: float = 0.0, l: float = 0.0) -> np.ndarray:
    x, y = frenet_to_cartesian(ref, s, l)
    return np.array([x, y, float(ref.interpolate(s)[2])])


def advance(plan, k: int = 1) -> np.ndarray:
    return np.array([plan.xy[k, 0], plan.xy[k, 1], plan.theta[k]])


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
@pytest.mark.parametrize("seed", range(8))
def test_random_feasible_scenes_keep_the_radius(seed, solver):
    ref = curved_line(seed)
    pts, _ = lane_scene(seed, ref)
    cfg = LocalPlannerConfig(qp_solver=solver)
    planner = LocalPlanner(ref, cfg)
    pose = start_pose(ref)
    statuses = []
    for _ in range(60):
        plan = planner.plan(pose, pts)
        statuses.append(plan.status)
        if plan.drivable:
            dense = densify(plan.xy)
            d = np.min(np.linalg.norm(dense[:, None, :] - pts[None, :, :], axis=2))
            assert d >= cfg.radius, (plan.status, d)
            pose = advance(plan, 2)  # 0.4 m per cycle
        if plan.s.size and plan.s[0] > ref.length - 1.0:
            break
    # A corridor exists, so the planner must actually drive, not stop.
    assert all(s in ("ok", "stitched") for s in statuses), statuses


def test_blocked_scene_reports_blocked_and_counts():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [20.0, 0.0]]))
    ys = np.arange(-3.0, 3.01, 0.04)
    wall = np.column_stack([np.full_like(ys, 6.0), ys])
    planner = LocalPlanner(ref)
    pose = start_pose(ref)
    for k in range(1, 4):
        plan = planner.plan(pose, wall)
        assert plan.status == "blocked"
        assert plan.blocked_cycles == k == planner.blocked_cycles
        assert not plan.drivable
        # The path, if any, ends before the wall by at least the radius.
        assert np.all(plan.xy[:, 0] <= 6.0 - planner.config.radius + 1e-9)
    free = planner.plan(pose, np.empty((0, 2)))
    assert free.status in ("ok", "stitched") and planner.blocked_cycles == 0


def test_stitching_keeps_plans_continuous_under_flicker():
    ref = curved_line(3)
    obstacle = ring(frenet_to_cartesian(ref, 4.0, -0.1), 0.3)
    planner = LocalPlanner(ref)
    pose = start_pose(ref)
    prev = planner.plan(pose, obstacle)
    assert prev.status == "ok"
    for k in range(12):
        pose = advance(prev, 1)
        pts = obstacle if k % 2 else np.empty((0, 2))  # the obstacle flickers
        plan = planner.plan(pose, pts)
        assert plan.status == "stitched"
        # The new plan starts exactly on the previous one: same l and l′ at the robot's station.
        s0 = plan.s[0]
        assert abs(plan.l[0] - np.interp(s0, prev.s, prev.l)) < 1e-6
        assert abs(plan.dl[0] - np.interp(s0, prev.s, prev.dl)) < 1e-6
        assert np.linalg.norm(plan.xy[0] - pose[:2]) < 1e-6
        prev = plan


def test_robot_far_from_the_previous_plan_restarts_from_its_own_state():
    ref = curved_line(1)
    planner = LocalPlanner(ref)
    first = planner.plan(start_pose(ref), np.empty((0, 2)))
    assert first.status == "ok"
    moved = start_pose(ref, 1.0, 0.6)
    plan = planner.plan(moved, np.empty((0, 2)))
    assert plan.status == "ok"
    assert plan.l[0] == pytest.approx(0.6, abs=1e-6)


def test_fallback_keeps_a_free_previous_plan_else_stops(monkeypatch):
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [20.0, 0.0]]))
    planner = LocalPlanner(ref)
    pose = start_pose(ref)
    good = planner.plan(pose, np.empty((0, 2)))
    assert good.status == "ok"

    def failing(*args, **kwargs):
        nan = np.full(planner.n, np.nan)
        return QPResult(nan, nan, nan, "primal infeasible", 3, 40, 0.1)

    monkeypatch.setattr(planner.qp, "solve", failing)
    if getattr(planner, "qp_relaxed", None) is not None:  # the retry with relaxed limits fails too
        monkeypatch.setattr(planner.qp_relaxed, "solve", failing)
    far = ring(np.array([5.0, 1.5]), 0.2)  # beside, not on, the previous path
    kept = planner.plan(pose, far)
    assert kept.status == "fallback_previous"
    assert np.array_equal(kept.xy, good.xy)
    on_path = ring(np.array([3.0, 0.0]), 0.2)
    # With the QP failing, the DP's own rough path round the ring is driven (checked densely) ...
    rough = planner.plan(pose, on_path)
    assert rough.status == "fallback_rough" and rough.drivable
    d = np.min(np.linalg.norm(densify(rough.xy)[:, None, :] - on_path[None, :, :], axis=2))
    assert d >= planner.config.radius
    # ... and without that fallback the planner stops.
    strict = LocalPlanner(ref, LocalPlannerConfig(rough_fallback=False))
    strict.plan(pose, np.empty((0, 2)))
    monkeypatch.setattr(strict.qp, "solve", failing)
    monkeypatch.setattr(strict.qp_relaxed, "solve", failing)
    stopped = strict.plan(pose, on_path)
    assert stopped.status == "stop" and stopped.xy.shape == (1, 2) and not stopped.drivable


@pytest.mark.parametrize(
    "points",
    [
        None,
        np.empty((0, 2)),
        np.array([[np.nan, 1.0], [np.inf, 0.0]]),
        np.full((5, 2), np.nan),
        [],
    ],
)
def test_bad_perception_never_raises(points):
    ref = curved_line(2)
    plan = LocalPlanner(ref).plan(start_pose(ref), points)
    assert plan.status == "ok"


def test_nan_rows_are_dropped_and_bad_shapes_stop():
    ref = curved_line(4)
    pts = ring(frenet_to_cartesian(ref, 3.0, 0.0), 0.3)
    clean = LocalPlanner(ref).plan(start_pose(ref), pts)
    noisy = LocalPlanner(ref).plan(start_pose(ref), np.concatenate([pts, np.full((7, 2), np.nan)]))
    assert np.allclose(clean.xy, noisy.xy)
    assert LocalPlanner(ref).plan(start_pose(ref), np.zeros((4, 3))).status == "stop"
    assert LocalPlanner(ref).plan(np.array([np.nan, 0.0, 0.0]), pts).status == "stop"


def test_dynamic_weight_grows_only_far_from_reference_and_obstacles():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [20.0, 0.0]]))
    cfg = LocalPlannerConfig()
    far_pose = start_pose(ref, 0.0, 0.8)
    free = LocalPlanner(ref, cfg).plan(far_pose, np.empty((0, 2)))
    assert free.w_l == pytest.approx(cfg.weights.l * cfg.dynamic_gain)
    near_pose = LocalPlanner(ref, cfg).plan(start_pose(ref, 0.0, 0.0), np.empty((0, 2)))
    assert near_pose.w_l == pytest.approx(cfg.weights.l)
    on_ref = ring(np.array([5.0, 0.0]), 0.2)  # an obstacle on the reference line
    blocked_ref = LocalPlanner(ref, cfg).plan(far_pose, on_ref)
    assert blocked_ref.w_l == pytest.approx(cfg.weights.l)
    # With the higher weight the path gets back to the reference sooner.
    plain = LocalPlanner(ref, LocalPlannerConfig(dynamic_gain=1.0)).plan(far_pose, np.empty((0, 2)))
    assert np.sum(free.l**2) < np.sum(plain.l**2)


def test_path_is_cut_at_the_goal():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [4.0, 0.0]]))
    ys = np.arange(-3.0, 3.01, 0.04)
    wall = np.column_stack([np.full_like(ys, 4.6), ys])  # a wall 0.6 m behind the goal
    plan = LocalPlanner(ref).plan(start_pose(ref), wall)
    assert plan.status == "ok"
    assert plan.s[-1] <= ref.length + 1e-9


@pytest.mark.parametrize("start_clear", [0.15, 0.05])
def test_a_robot_closer_than_its_radius_gets_a_plan_out_not_a_stop(start_clear: float) -> None:
    # Cells seen beside the robot after it came there: a short wall of points start_clear to its
    # right, ending 0.3 m ahead; the lane beyond is free. The robot's own position is closer than
    # the radius, so a test of "radius everywhere" rejects every plan, however it leaves.
    ref = ReferenceLine.from_waypoints(np.column_stack([np.linspace(0.0, 12.0, 13), np.zeros(13)]))
    cfg = LocalPlannerConfig(radius=0.2, buffer=0.1)
    wall = np.column_stack([np.arange(-1.0, 0.3, 0.02), np.full(65, -start_clear)])
    planner = LocalPlanner(ref, cfg)
    plan = planner.plan(start_pose(ref), wall)
    # a plan to drive (the QP's, or the rough path when the QP's comfort limits admit none), not a stop
    assert plan.status in ("ok", "stitched", "fallback_rough"), plan.message
    assert len(plan.xy) > 2
    xy = densify(plan.xy)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    d = np.min(np.linalg.norm(xy[:, None, :] - wall[None, :, :], axis=2), axis=1)
    # never closer than it started, and the radius beyond the escape stretch
    assert np.all(d >= start_clear - 2e-3)
    assert np.all(d[s > cfg.escape_m] >= cfg.radius)
    # a path that gets closer than it starts is still refused
    c_start = float(np.min(np.hypot(*(wall - [0.0, 0.0]).T)))
    closer = np.full(len(plan.s), -0.5 * start_clear)
    assert not planner._path_clear(plan.s, closer, PointClearance(wall), c_start)[0]


def test_the_rough_path_lets_a_robot_inside_its_radius_leave_as_the_path_check_does() -> None:
    # office-train-10520: a thin obstacle's padding (a filled disc) grew round the robot, with a wall
    # on its other side. 0.2 m ahead (station 1) it is still closer than its radius whichever way it
    # goes, so a rough path that wants the radius from station 1 on is blocked: no plan, for good.
    ref = ReferenceLine.from_waypoints(np.column_stack([np.linspace(0.0, 12.0, 13), np.zeros(13)]))
    cfg = LocalPlannerConfig(radius=0.2, buffer=0.1)
    g = np.mgrid[-0.2:0.201:0.02, -0.2:0.201:0.02].reshape(2, -1).T
    disc = g[np.hypot(*g.T) <= 0.2] + [0.0, -0.33]  # its edge 0.13 m from the robot's centre
    wall = np.column_stack([np.arange(-1.0, 3.0, 0.02), np.full(200, 0.24)])
    pts = np.vstack([disc, wall])
    field = PointClearance(pts)
    c_start = float(field.clearance(np.zeros((1, 2)))[0])
    assert c_start < cfg.radius
    ahead = field.clearance(np.column_stack([np.full(5, 0.2), np.linspace(-0.1, 0.04, 5)]))
    assert np.all(ahead < cfg.radius)  # station 1 is inside the radius across the free lane
    plan = LocalPlanner(ref, cfg).plan(start_pose(ref), pts)
    assert plan.status in ("ok", "stitched", "fallback_rough"), plan.message
    xy = densify(plan.xy)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    d = np.min(np.linalg.norm(xy[:, None, :] - pts[None, :, :], axis=2), axis=1)
    assert np.all(d >= c_start - 2e-3)  # never closer than it started
    assert np.all(d[s > cfg.escape_m] >= cfg.radius)


def test_a_robot_inside_its_radius_is_let_out_but_never_lingers_at_its_own_clearance() -> None:
    # A long wall 0.15 m to the robot's right, the reference along it. A threshold held flat at the
    # robot's own clearance lets each plan run parallel to the wall, and the robot, tracking a little
    # inwards each cycle, slides closer and closer. The threshold ramps instead: out to the radius
    # within escape_m. (No buffer: with one, the bounds keep radius + buffer where there is room
    # and hide the threshold.)
    ref = ReferenceLine.from_waypoints(np.column_stack([np.linspace(0.0, 12.0, 13), np.zeros(13)]))
    cfg = LocalPlannerConfig(radius=0.2, buffer=0.0)
    wall = np.column_stack([np.arange(-1.0, 12.0, 0.02), np.full(650, -0.15)])
    plan = LocalPlanner(ref, cfg).plan(start_pose(ref), wall)
    assert plan.status in ("ok", "stitched", "fallback_rough"), plan.message
    c0 = 0.15
    d_st = np.min(np.abs(plan.xy[:, 1][:, None] - wall[None, :1, 1]), axis=1)  # distance to the wall line
    s = plan.s - plan.s[0]
    ramp = np.minimum(cfg.radius, c0 + (cfg.radius - c0) * np.clip(s / cfg.escape_m, 0.0, 1.0))
    assert np.all(d_st >= ramp - 2e-3)
    assert np.all(d_st[s >= cfg.escape_m] >= cfg.radius - 1e-6)
    # and the QP was never offered the wall's own distance past the start: each station's lower
    # bound keeps the ramp (a flat threshold offers l = 0, 0.15 m from the wall, over 0.5 m)
    l_min, _ = plan.bounds
    st = plan.s[0] + np.arange(len(l_min)) * cfg.ds
    need = np.minimum(cfg.radius, c0 + (cfg.radius - c0) * np.clip((st - st[0]) / cfg.escape_m, 0.0, 1.0))
    assert np.all((c0 + l_min)[1:] >= need[1:] - 1e-3)
