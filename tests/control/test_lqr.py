"""LQR tracking in a kinematic unicycle simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from control_sim import arc_path, run, straight_path
from scipy.linalg import solve_discrete_are

from floorline.control import LQRConfig, LQRController, SpeedLimits, TrackPath
from floorline.control.lqr import _lqr_gain
from floorline.errors import InputError


def _lateral(path: TrackPath, pose) -> float:
    return path.nearest(pose[:2]).lateral


@pytest.mark.parametrize("start", [(0.0, 0.5, 0.0), (0.0, -0.4, 0.6), (0.5, 0.3, -0.8)])
def test_converges_onto_straight_path(start):
    path = straight_path()
    ctl = LQRController()
    poses, cmds = run(ctl, path, start)
    assert abs(_lateral(path, poses[-1])) < 0.02
    assert abs(poses[-1][2]) < 0.05
    assert poses[-1][0] > 9.5  # reached the end and stopped there
    lim = ctl.config.limits
    assert np.all(cmds[:, 0] >= 0) and np.all(cmds[:, 0] <= lim.max_speed_mps + 1e-12)
    assert np.all(np.abs(cmds[:, 1]) <= lim.max_yaw_rate_rps + 1e-12)
    # settled long before the end
    half = poses[len(poses) // 2 :]
    assert max(abs(_lateral(path, p)) for p in half) < 0.02


@pytest.mark.parametrize(("radius", "offset"), [(1.5, 0.3), (3.0, -0.4), (0.8, 0.15)])
def test_converges_onto_circle(radius, offset):
    path = arc_path(radius)
    ctl = LQRController()
    poses, cmds = run(ctl, path, (0.0, offset, 0.0))
    assert abs(_lateral(path, poses[-1])) < 0.02
    last_half = poses[len(poses) // 2 :]
    assert max(abs(_lateral(path, p)) for p in last_half) < 0.02
    # the bend limits the speed: v²κ ≤ a_lat and v·κ ≤ yaw-rate limit
    lim = ctl.config.limits
    assert np.all(cmds[:, 0] ** 2 / radius <= lim.max_lat_accel_mps2 + 1e-9)
    assert np.all(np.abs(cmds[:, 1]) <= lim.max_yaw_rate_rps + 1e-12)


def test_gain_solves_the_riccati_equation():
    cfg = LQRConfig()
    k_l, k_h = LQRController(cfg).gains(0.4)
    v, dt = 0.4, cfg.dt
    A = np.array([[1, v * dt], [0, 1]])
    B = np.array([[v * dt * dt / 2], [dt]])
    Q, R = np.diag([cfg.q_lateral, cfg.q_heading]), np.array([[cfg.r_yaw_rate]])
    # independent solve: iterate the Riccati recursion to its fixed point
    P = Q.copy()
    for _ in range(20000):
        P = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    assert np.allclose([k_l, k_h], K.ravel(), rtol=1e-6)
    assert np.allclose(P, solve_discrete_are(A, B, Q, R), rtol=1e-6)
    # closed loop stable
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0
    assert k_l > 0 and k_h > 0  # left of the path -> turn right


def test_no_riccati_solve_runs_in_the_control_cycle():
    """Every speed up to the top one is solved when the controller is built (a config of its own, so
    the module's cache holds none of its keys before), and the cached gains are the solver's."""
    cfg = LQRConfig(q_lateral=7.31, limits=SpeedLimits(max_speed_mps=0.62))
    before = _lqr_gain.cache_info().misses
    ctl = LQRController(cfg)
    built = _lqr_gain.cache_info().misses
    assert built - before == 63 - 5  # 0.00-0.62 m/s in 1 cm/s steps; 0.00-0.05 share the 0.05 floor
    rng = np.random.default_rng(3)
    for v in rng.uniform(-0.62, 0.62, 500):
        k = ctl.gains(float(v))
        v_design = max(cfg.gain_speed_min_mps, round(abs(float(v)), 2))
        assert k == _lqr_gain.__wrapped__(v_design, cfg.dt, cfg.q_lateral, cfg.q_heading, cfg.r_yaw_rate)
    assert _lqr_gain.cache_info().misses == built


def test_speed_limits_clearance_and_goal():
    path = straight_path()
    ctl = LQRController()
    v, _ = ctl.command((1.0, 0.0, 0.0), path)
    assert v == pytest.approx(0.5)
    v_close, _ = ctl.command((1.0, 0.0, 0.0), path, clearance_m=0.3)
    v_stop, w_stop = ctl.command((1.0, 0.0, 0.0), path, clearance_m=0.2)
    assert 0 < v_close < 0.5 and v_stop == 0.0 and w_stop == 0.0
    v_goal, _ = ctl.command((1.0, 0.0, 0.0), path, dist_to_goal_m=0.1)
    assert v_goal <= math.sqrt(2 * 0.5 * 0.1) + 1e-12 and v_goal <= 0.1 + 1e-12
    # facing away from the path: turn on the spot
    v_back, w_back = LQRController().command((1.0, 0.0, 2.5), path)
    assert v_back == 0.0 and w_back < 0


def test_curvature_feed_forward_on_path():
    """On the circle with zero error the command is the pure feed-forward v·κ."""
    path = arc_path(2.0)
    ctl = LQRController(LQRConfig(limits=SpeedLimits(max_lat_accel_mps2=10.0)))
    v, w = ctl.command((path.x[100], path.y[100], path.theta[100]), path)
    assert w == pytest.approx(v / 2.0, abs=1e-3)


def test_bad_config_and_path():
    with pytest.raises(InputError):
        LQRConfig(dt=0.0)
    with pytest.raises(InputError):
        TrackPath(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(InputError, match="s must increase"):
        TrackPath(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.0, 1.0, 1.0]))


def test_track_path_from_xy_estimates_heading_and_curvature():
    phi = np.linspace(0, 2.0, 400)
    p = TrackPath.from_xy(np.column_stack([2 * np.sin(phi), 2 * (1 - np.cos(phi))]))
    assert np.allclose(p.kappa[5:-5], 0.5, atol=1e-3)
    assert np.allclose(p.theta, phi, atol=1e-3)
    assert p.length == pytest.approx(4.0, rel=1e-4)


@pytest.mark.parametrize("make", [LQRController, "pure_pursuit"])
def test_a_new_path_object_is_tracked_afresh_even_at_a_reused_address(make):
    """A tracker keeps its last arc length only for the same path object. The check used id(), and
    CPython hands a freed path's address to the next one, so a new path sometimes inherited the old
    arc length: here the windowed search would then look 4 m down the new path."""
    if make == "pure_pursuit":
        from floorline.control.pure_pursuit import PurePursuit as make
    n = 201
    s = np.linspace(0.0, 10.0, n)

    def path_from(x0: float) -> TrackPath:
        return TrackPath(x0 + s, np.zeros(n), np.zeros(n), np.zeros(n), s.copy())

    pose = (6.0, 0.1, 0.0)
    ctl = make()
    ctl.command(pose, path_from(0.0))  # arc length 6 on a path that is freed at once
    got = ctl.command(pose, path_from(6.0))  # the robot is at this path's start
    want = make().command(pose, path_from(6.0))
    assert got == pytest.approx(want, abs=1e-12)
    assert ctl._s_last == pytest.approx(0.0, abs=1e-9)
