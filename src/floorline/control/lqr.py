"""LQR path tracking for a unicycle (differential drive), with curvature feed-forward (DESIGN §5.6).

Error state relative to the closest path point: ``e = [e_l, e_θ]``, the lateral error (m, left
positive) and the heading error ``wrap(yaw − θ_path)`` (rad). Linearised about the path at speed v,
with the input ``u = ω − v·κ`` (the yaw rate beyond what the path's curvature needs)::

    ė_l = v·e_θ,   ė_θ = u

Discretised exactly for a zero-order hold over ``dt``::

    A = [[1, v·dt], [0, 1]],   B = [[v·dt²/2], [dt]]

The gain ``K = (R + BᵀPB)⁻¹ BᵀPA`` comes from the discrete algebraic Riccati equation
(``scipy.linalg.solve_discrete_are``), solved for every speed of the cache (1 cm/s steps up to the
top speed) when the controller is built, so no solve runs in the control cycle; the command is
``ω = v·κ − K·e`` (feed-forward plus feedback), clipped to the robot's yaw-rate limit. The forward speed
comes from :class:`~floorline.control.path.SpeedLimits` (curvature, clearance, distance to goal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import solve_discrete_are

from floorline.control.errors import ControlError
from floorline.control.path import SpeedLimits, TrackPath
from floorline.geometry.transforms import wrap_angle


@dataclass(frozen=True)
class LQRConfig:
    """LQR tracker settings.

    Attributes:
        dt: control period (s) the gains are designed for.
        q_lateral: weight on the lateral error² (1/m²).
        q_heading: weight on the heading error² (1/rad²).
        r_yaw_rate: weight on the feedback yaw rate² (s²/rad²).
        gain_speed_min_mps: gains are designed at no less than this speed (at v = 0 the lateral error is
            uncontrollable; the robot then only turns to the path's heading).
        window_m: the closest point is searched within this arc length of the last one.
        stop_at_path_end: treat the path's end as a goal (brake to it).
        limits: the speed policy.
    """

    dt: float = 0.05
    q_lateral: float = 10.0
    q_heading: float = 2.0
    r_yaw_rate: float = 1.0
    gain_speed_min_mps: float = 0.05
    window_m: float = 2.0
    stop_at_path_end: bool = True
    limits: SpeedLimits = field(default_factory=SpeedLimits)

    def __post_init__(self) -> None:
        for name in ("dt", "q_lateral", "q_heading", "r_yaw_rate", "gain_speed_min_mps", "window_m"):
            if not getattr(self, name) > 0:
                raise ControlError(f"must be positive, got {getattr(self, name)}", field=name)


@lru_cache(maxsize=4096)  # 1 cm/s keys: a config with a 0.5 m/s top speed takes 46, so many fit
def _lqr_gain(v: float, dt: float, q_l: float, q_h: float, r: float) -> tuple[float, float]:
    A = np.array([[1.0, v * dt], [0.0, 1.0]])
    B = np.array([[0.5 * v * dt * dt], [dt]])
    Q = np.diag([q_l, q_h])
    R = np.array([[r]])
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return float(K[0, 0]), float(K[0, 1])


class LQRController:
    """Tracks a :class:`TrackPath`: ``command(pose, path) -> (v, ω)``.

    Keeps the arc length of the last closest point so a path that loops back near itself is followed
    in order; call :meth:`reset` for a new, unrelated path.
    """

    def __init__(self, config: LQRConfig | None = None) -> None:
        self.config = config or LQRConfig()
        self._s_last: float | None = None
        # The path itself, not its id(): CPython reuses a freed path's address for the next one,
        # so an id() check kept the old path's arc length for a new path whenever the allocator
        # happened to reuse it. That made episodes differ from run to run (BENCHMARKS, round 15).
        self._path: TrackPath | None = None
        self.last_error: tuple[float, float] = (0.0, 0.0)
        # Solve the Riccati equation now for every speed the cycle can ask for (``gains`` rounds to
        # 1 cm/s), not inside the control cycle: scipy's solver calls threaded LAPACK, and with the
        # other core busy one solve took 12-28 ms on the 2-core benchmark machine (0.2 ms with one
        # BLAS thread; BENCHMARKS.md round 27). These are the gains the cycle would have computed.
        for k in range(round(self.config.limits.max_speed_mps * 100) + 1):
            self.gains(k / 100)

    def reset(self) -> None:
        self._s_last = None
        self._path = None

    def gains(self, v: float) -> tuple[float, float]:
        """Feedback gains ``(k_l, k_θ)`` for speed ``v`` (rounded to 1 cm/s for the cache)."""
        c = self.config
        v_design = max(c.gain_speed_min_mps, round(abs(v), 2))
        return _lqr_gain(v_design, c.dt, c.q_lateral, c.q_heading, c.r_yaw_rate)

    def command(
        self,
        pose: ArrayLike,
        path: TrackPath,
        clearance_m: float = math.inf,
        dist_to_goal_m: float = math.inf,
    ) -> tuple[float, float]:
        """Forward speed (m/s) and yaw rate (rad/s, CCW positive) for the robot at ``pose = (x, y, yaw)``.

        ``clearance_m`` is the distance from the robot's centre to the nearest obstacle, and
        ``dist_to_goal_m`` the distance to the goal; both slow the robot (see :class:`SpeedLimits`).
        """
        c, lim = self.config, self.config.limits
        x, y, yaw = (float(t) for t in np.asarray(pose, dtype=float).reshape(3))
        if self._path is not path:
            self._s_last, self._path = None, path
        pp = path.nearest((x, y), self._s_last, c.window_m)
        self._s_last = pp.s
        e_l, e_h = pp.lateral, float(wrap_angle(yaw - pp.theta))
        self.last_error = (e_l, e_h)
        d_goal = dist_to_goal_m
        if c.stop_at_path_end:
            d_goal = min(d_goal, max(0.0, path.s[-1] - pp.s))
        kappa_prev = path.kappa_max_ahead(pp.s, lim.preview_m)
        v = lim.speed(kappa_prev, e_h, clearance_m, d_goal)
        k_l, k_h = self.gains(v)
        if v > 0.0:
            omega = v * pp.kappa - (k_l * e_l + k_h * e_h)
        else:
            omega = -k_h * e_h  # standing: turn towards the path's heading only
        omega = float(np.clip(omega, -lim.max_yaw_rate_rps, lim.max_yaw_rate_rps))
        return float(v), omega
