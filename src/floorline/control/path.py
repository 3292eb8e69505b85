"""The path a controller tracks, the robot's place on it, and the speed limit along it.

Frames: ``map`` (REP 103: x forward, y left, z up); angles in rad, lengths in m, curvature in 1/m
(positive turning left). Lateral error is positive when the robot is to the *left* of the path, the
same sign as the Frenet ``l`` of the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.control.errors import ControlError
from floorline.geometry.transforms import wrap_angle


@dataclass(frozen=True)
class TrackPath:
    """A sampled path: positions ``x, y`` (m), heading ``theta`` (rad), curvature ``kappa`` (1/m), arc length ``s`` (m).

    All arrays have the same length ≥ 2 and ``s`` increases strictly.
    """

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    theta: NDArray[np.float64]
    kappa: NDArray[np.float64]
    s: NDArray[np.float64]

    def __post_init__(self) -> None:
        arrs = {}
        for name in ("x", "y", "theta", "kappa", "s"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if not np.all(np.isfinite(a)):
                raise ControlError("path values must be finite", field=f"path.{name}")
            arrs[name] = a
            object.__setattr__(self, name, a)
        n = len(arrs["x"])
        if n < 2 or any(len(a) != n for a in arrs.values()):
            raise ControlError(
                f"x, y, theta, kappa, s need the same length >= 2, got {[len(a) for a in arrs.values()]}",
                field="path",
            )
        if np.any(np.diff(arrs["s"]) <= 0):
            raise ControlError("arc length s must increase strictly", field="path.s")

    @classmethod
    def from_xy(cls, xy: ArrayLike) -> TrackPath:
        """Build from (N, 2) points: heading and curvature by finite differences along the arc length."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        seg = np.hypot(*np.diff(p, axis=0).T)
        keep = np.concatenate([[True], seg > 1e-9])
        p = p[keep]
        if len(p) < 2:
            raise ControlError("a path needs at least two distinct points", field="path")
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        order = 2 if len(p) > 2 else 1  # second-order ends: the end headings are not the chord's
        dx, dy = np.gradient(p[:, 0], s, edge_order=order), np.gradient(p[:, 1], s, edge_order=order)
        theta = np.unwrap(np.arctan2(dy, dx))
        kappa = np.gradient(theta, s, edge_order=order) if len(p) > 2 else np.zeros(len(p))
        return cls(p[:, 0], p[:, 1], theta, kappa, s)

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    def nearest(self, xy: ArrayLike, s_hint: float | None = None, window_m: float = 2.0) -> PathPoint:
        """Closest point of the polyline to ``xy``; with ``s_hint`` only segments within ``window_m`` of it.

        The window keeps a tracker on its own stretch of a path that comes back near itself (a loop).
        """
        q = np.asarray(xy, dtype=np.float64).reshape(2)
        p0x, p0y = self.x[:-1], self.y[:-1]
        ex, ey = np.diff(self.x), np.diff(self.y)
        L2 = ex * ex + ey * ey
        t = np.clip(((q[0] - p0x) * ex + (q[1] - p0y) * ey) / L2, 0.0, 1.0)
        cx, cy = p0x + t * ex, p0y + t * ey
        d2 = (q[0] - cx) ** 2 + (q[1] - cy) ** 2
        if s_hint is not None:
            s_seg = self.s[:-1] + t * np.diff(self.s)
            outside = np.abs(s_seg - s_hint) > window_m
            if not outside.all():
                d2 = np.where(outside, np.inf, d2)
        i = int(np.argmin(d2))
        ti = float(t[i])
        s = float(self.s[i] + ti * (self.s[i + 1] - self.s[i]))
        th = float(self.theta[i] + ti * wrap_angle(self.theta[i + 1] - self.theta[i]))
        kappa = float(self.kappa[i] + ti * (self.kappa[i + 1] - self.kappa[i]))
        px, py = float(cx[i]), float(cy[i])
        # Past either end the closest point is the end itself; measure the lateral error against the
        # end's tangent line so it keeps meaning "offset from the path's direction".
        lateral = -math.sin(th) * (q[0] - px) + math.cos(th) * (q[1] - py)
        along = math.cos(th) * (q[0] - px) + math.sin(th) * (q[1] - py)
        return PathPoint(
            s=s + (along if (i == 0 and ti == 0.0) or (i == len(t) - 1 and ti == 1.0) else 0.0),
            x=px,
            y=py,
            theta=th,
            kappa=kappa,
            lateral=lateral,
        )

    def point_at(self, s: float) -> tuple[float, float, float]:
        """``(x, y, theta)`` at arc length ``s``, extrapolated along the end tangents outside the path."""
        if s <= self.s[0]:
            d = s - self.s[0]
            th = float(self.theta[0])
            return float(self.x[0] + d * math.cos(th)), float(self.y[0] + d * math.sin(th)), th
        if s >= self.s[-1]:
            d = s - self.s[-1]
            th = float(self.theta[-1])
            return float(self.x[-1] + d * math.cos(th)), float(self.y[-1] + d * math.sin(th)), th
        return (
            float(np.interp(s, self.s, self.x)),
            float(np.interp(s, self.s, self.y)),
            float(np.interp(s, self.s, self.theta)),
        )

    def kappa_max_ahead(self, s: float, distance_m: float) -> float:
        """Largest |curvature| on ``[s, s + distance_m]`` (for slowing down before a bend, not in it)."""
        sel = (self.s >= s) & (self.s <= s + distance_m)
        k = np.abs(self.kappa[sel])
        k_here = abs(float(np.interp(s, self.s, self.kappa)))
        return max(k_here, float(k.max())) if k.size else k_here


@dataclass(frozen=True)
class PathPoint:
    """The robot's place on a path: the closest point, its heading and curvature, and the lateral error (m)."""

    s: float
    x: float
    y: float
    theta: float
    kappa: float
    lateral: float


@dataclass(frozen=True)
class SpeedLimits:
    """Speed policy shared by the trackers.

    ``v = min(max_speed, sqrt(max_lat_accel / |κ|), max_yaw_rate / |κ|, clearance ramp, goal ramp) · cos⁺(heading error)``

    Attributes:
        max_speed_mps: top speed.
        max_yaw_rate_rps: the robot's yaw-rate limit; also bounds v on a bend (v·|κ| ≤ it).
        max_lat_accel_mps2: lateral acceleration on a bend, v²|κ| ≤ this.
        preview_m: look this far ahead for the sharpest bend.
        stop_clearance_m: clearance (robot centre to nearest obstacle) at or below which v = 0.
        slow_clearance_m: clearance at which the ramp reaches full speed.
        max_decel_mps2: braking to the goal, v ≤ sqrt(2·a·d).
        goal_gain: also v ≤ goal_gain·d, so the approach ends smoothly rather than at sqrt's steep foot.
        min_speed_mps: creep speed kept while far from goal and obstacles (a slow robot still arrives).
        regulated_min_speed_mps: the least speed the clearance and curvature regulation may leave
            (Nav2 Regulated Pure Pursuit's ``regulated_linear_scaling_min_speed``): near an obstacle,
            in a gap the plan has cleared, the robot still moves at this speed instead of creeping
            towards zero, which the progress checker (0.5 m in 10 s) reads as a stall. It never
            overrides the stop clearance, the goal ramp or the heading stop. 0 here (no floor); each
            sensor chooses its own (``Perception.regulated_min_speed_mps``).
        heading_stop_rad: with a heading error beyond this the robot turns on the spot (v = 0).
    """

    max_speed_mps: float = 0.5
    max_yaw_rate_rps: float = 1.5
    max_lat_accel_mps2: float = 0.5
    preview_m: float = 0.5
    stop_clearance_m: float = 0.22
    slow_clearance_m: float = 0.6
    max_decel_mps2: float = 0.5
    goal_gain: float = 1.0
    min_speed_mps: float = 0.03
    regulated_min_speed_mps: float = 0.0
    heading_stop_rad: float = math.radians(75)

    def __post_init__(self) -> None:
        for name in (
            "max_speed_mps",
            "max_yaw_rate_rps",
            "max_lat_accel_mps2",
            "max_decel_mps2",
            "goal_gain",
        ):
            if not getattr(self, name) > 0:
                raise ControlError(f"must be positive, got {getattr(self, name)}", field=name)
        if not 0 <= self.stop_clearance_m < self.slow_clearance_m:
            raise ControlError("needs 0 <= stop_clearance_m < slow_clearance_m", field="slow_clearance_m")
        if not (0 <= self.regulated_min_speed_mps <= self.max_speed_mps):
            raise ControlError(f"must lie in [0, max_speed_mps], got {self.regulated_min_speed_mps}",
                               field="regulated_min_speed_mps")  # fmt: skip

    def speed(
        self, kappa_abs: float, heading_error: float, clearance_m: float, dist_to_goal_m: float
    ) -> float:
        """Forward speed (m/s, ≥ 0) allowed by curvature, clearance, the goal and the heading error."""
        v = self.max_speed_mps
        if kappa_abs > 1e-9:
            v = min(
                v, math.sqrt(self.max_lat_accel_mps2 / kappa_abs), 0.9 * self.max_yaw_rate_rps / kappa_abs
            )
        if clearance_m <= self.stop_clearance_m:
            return 0.0
        ramp = (clearance_m - self.stop_clearance_m) / (self.slow_clearance_m - self.stop_clearance_m)
        v = min(v, self.max_speed_mps * min(1.0, ramp))
        # the regulation's floor; the yaw-rate bound on a bend stays (v·|κ| ≤ the robot's limit)
        floor = self.regulated_min_speed_mps  # ≤ max_speed_mps (checked at construction)
        if kappa_abs > 1e-9:
            floor = min(floor, 0.9 * self.max_yaw_rate_rps / kappa_abs)
        v = max(v, floor)
        d = max(0.0, dist_to_goal_m)
        v = min(v, math.sqrt(2.0 * self.max_decel_mps2 * d), self.goal_gain * d)
        if abs(heading_error) >= self.heading_stop_rad:
            return 0.0
        v *= max(0.0, math.cos(heading_error))
        if d > 0.05 and ramp >= 1.0:
            v = max(v, min(self.min_speed_mps, self.max_speed_mps))
        return float(v)
