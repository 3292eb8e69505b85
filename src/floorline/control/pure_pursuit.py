"""Pure pursuit: steer along the arc through a look-ahead point on the path (the alternative tracker).

The look-ahead point lies ``L = clip(lookahead_gain·v, lookahead_min_m, lookahead_max_m)`` ahead of the
closest path point (along the arc; past the end, on the end's tangent). In the robot frame at
``(dx, dy)`` it defines the arc of curvature ``γ = 2·dy / (dx² + dy²)`` through the robot, tangent to
its heading; ``ω = v·γ``. On a circle the arc *is* the path, so there is no steady-state offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from floorline.control.errors import ControlError
from floorline.control.path import SpeedLimits, TrackPath


@dataclass(frozen=True)
class PurePursuitConfig:
    """Pure-pursuit settings (look-ahead in m, gains in 1/s)."""

    lookahead_min_m: float = 0.25
    lookahead_max_m: float = 1.0
    lookahead_gain: float = 0.8
    turn_gain: float = 1.5
    window_m: float = 2.0
    stop_at_path_end: bool = True
    limits: SpeedLimits = field(default_factory=SpeedLimits)

    def __post_init__(self) -> None:
        if not 0 < self.lookahead_min_m <= self.lookahead_max_m:
            raise ControlError("needs 0 < lookahead_min_m <= lookahead_max_m", field="lookahead_min_m")
        if not (self.lookahead_gain >= 0 and self.turn_gain > 0):
            raise ControlError("lookahead_gain must be >= 0 and turn_gain > 0", field="lookahead_gain")


class PurePursuit:
    """``command(pose, path, clearance_m, dist_to_goal_m) -> (v, ω)``, like :class:`~floorline.control.lqr.LQRController`."""

    def __init__(self, config: PurePursuitConfig | None = None) -> None:
        self.config = config or PurePursuitConfig()
        self._s_last: float | None = None
        # The path itself, not its id(): CPython reuses a freed path's address for the next one,
        # so an id() check kept the old path's arc length for a new path whenever the allocator
        # happened to reuse it. That made episodes differ from run to run (BENCHMARKS, round 15).
        self._path: TrackPath | None = None
        self.last_error: tuple[float, float] = (0.0, 0.0)

    def reset(self) -> None:
        self._s_last = None
        self._path = None

    def command(
        self,
        pose: ArrayLike,
        path: TrackPath,
        clearance_m: float = math.inf,
        dist_to_goal_m: float = math.inf,
    ) -> tuple[float, float]:
        c, lim = self.config, self.config.limits
        x, y, yaw = (float(t) for t in np.asarray(pose, dtype=float).reshape(3))
        if self._path is not path:
            self._s_last, self._path = None, path
        pp = path.nearest((x, y), self._s_last, c.window_m)
        self._s_last = pp.s
        d_goal = dist_to_goal_m
        if c.stop_at_path_end:
            d_goal = min(d_goal, max(0.0, path.s[-1] - pp.s))
        # Speed from the look-ahead at full speed first, then the look-ahead for that speed.
        L = float(np.clip(c.lookahead_gain * lim.max_speed_mps, c.lookahead_min_m, c.lookahead_max_m))
        for _ in range(2):
            gx, gy, _ = path.point_at(pp.s + L)
            dx = math.cos(yaw) * (gx - x) + math.sin(yaw) * (gy - y)
            dy = -math.sin(yaw) * (gx - x) + math.cos(yaw) * (gy - y)
            alpha = math.atan2(dy, dx)
            v = lim.speed(path.kappa_max_ahead(pp.s, lim.preview_m), alpha, clearance_m, d_goal)
            L = float(np.clip(c.lookahead_gain * v, c.lookahead_min_m, c.lookahead_max_m))
        self.last_error = (pp.lateral, alpha)
        d2 = dx * dx + dy * dy
        if v > 0.0 and d2 > 1e-12:
            omega = v * 2.0 * dy / d2
        else:
            omega = c.turn_gain * alpha  # standing: turn towards the look-ahead point
        omega = float(np.clip(omega, -lim.max_yaw_rate_rps, lim.max_yaw_rate_rps))
        return float(v), omega
