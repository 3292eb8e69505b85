"""Kinematic differential drive (unicycle) with exact arc integration.

Poses are ``(x, y, yaw)`` in the world (``map``) frame, m and rad; ``v`` is the forward speed of
``base_link`` (m/s), ``omega`` the yaw rate (rad/s, counter-clockwise positive, REP 103).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.geometry.transforms import wrap_angle

# Below this half-turn |ω·dt/2| (rad) the series 1 − h²/6 stands in for sin(h)/h (whose quotient is
# undefined at h = 0); its error, h⁴/120, is far below double precision there.
_STRAIGHT_EPS = 1e-9


def arc_step(pose: ArrayLike, v: float, omega: float, dt: float) -> NDArray[np.float64]:
    """The pose after driving at constant ``(v, omega)`` for ``dt`` seconds (exact, on a circular arc).

    With ω ≠ 0 the robot moves on a circle of radius v/ω:
    ``x' = x + v/ω (sin(θ + ω dt) − sin θ)``, ``y' = y − v/ω (cos(θ + ω dt) − cos θ)``, ``θ' = θ + ω dt``.
    """
    x, y, th = (float(p) for p in np.asarray(pose, dtype=float).reshape(3))
    dth = omega * dt
    # The same arc as its chord: length 2 r sin(dth/2) = v dt · sinc(dth/2), heading θ + dth/2. This
    # form has no cancellation as ω → 0 (the one above loses y entirely once cos(dth) rounds to 1).
    half = 0.5 * dth
    sinc = 1.0 - half * half / 6.0 if abs(half) < _STRAIGHT_EPS else math.sin(half) / half
    chord = v * dt * sinc
    mid = th + half
    return np.array([x + chord * math.cos(mid), y + chord * math.sin(mid), wrap_angle(th + dth)])


def clip_command(v: float, omega: float, max_speed: float, max_yaw_rate: float) -> tuple[float, float]:
    """Clip ``(v, omega)`` to ``|v| <= max_speed``, ``|omega| <= max_yaw_rate`` (each on its own)."""
    return (
        float(np.clip(v, -max_speed, max_speed)),
        float(np.clip(omega, -max_yaw_rate, max_yaw_rate)),
    )
