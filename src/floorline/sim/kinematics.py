"""Kinematic differential drive (unicycle) with exact arc integration.

Poses are ``(x, y, yaw)`` in the world (``map``) frame, m and rad; ``v`` is the forward speed of
``base_link`` (m/s), ``omega`` the yaw rate (rad/s, counter-clockwise positive, REP 103).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.geometry.transforms import wrap_angle

# Below this |omega·dt| (rad) the straight-line limit is used: the arc formula's v/ω·(sin(θ+ωdt) − sin θ)
# loses digits to cancellation while the straight-line error is O(v·dt·(ω·dt)²) < 1e-12 m.
_STRAIGHT_EPS = 1e-9


def arc_step(pose: ArrayLike, v: float, omega: float, dt: float) -> NDArray[np.float64]:
    """The pose after driving at constant ``(v, omega)`` for ``dt`` seconds (exact, on a circular arc).

    With ω ≠ 0 the robot moves on a circle of radius v/ω:
    ``x' = x + v/ω (sin(θ + ω dt) − sin θ)``, ``y' = y − v/ω (cos(θ + ω dt) − cos θ)``, ``θ' = θ + ω dt``.
    """
    x, y, th = (float(p) for p in np.asarray(pose, dtype=float).reshape(3))
    dth = omega * dt
    if abs(dth) < _STRAIGHT_EPS:
        # Second-order midpoint form: exact up to O(dth²) terms that are below double precision here.
        mid = th + 0.5 * dth
        return np.array([x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), wrap_angle(th + dth)])
    r = v / omega
    return np.array(
        [
            x + r * (math.sin(th + dth) - math.sin(th)),
            y - r * (math.cos(th + dth) - math.cos(th)),
            wrap_angle(th + dth),
        ]
    )


def clip_command(v: float, omega: float, max_speed: float, max_yaw_rate: float) -> tuple[float, float]:
    """Clip ``(v, omega)`` to ``|v| <= max_speed``, ``|omega| <= max_yaw_rate`` (each on its own)."""
    return (
        float(np.clip(v, -max_speed, max_speed)),
        float(np.clip(omega, -max_yaw_rate, max_yaw_rate)),
    )
