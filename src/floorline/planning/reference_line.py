"""Reference line: a cubic spline through the global waypoints, parameterised by arc length.

The waypoints (world/map frame, metres, REP 103) are joined by a ``scipy.interpolate.CubicSpline``
over their cumulative chord length ``t``. Chord length is not arc length, so the spline is sampled
finely (``ds / oversample``), the arc length ``s(t)`` is integrated on those samples with Gauss–Legendre
quadrature per interval, and ``t <-> s`` is piecewise linear on that table (the two directions are exact
inverses of each other, which keeps Frenet round trips exact). Position, heading and curvature are
always evaluated on the spline itself, so they are geometric (independent of the parameterisation):

    θ = atan2(y', x'),   κ = (x' y'' − y' x'') / (x'² + y'²)^{3/2},   dκ/ds = (dκ/dt) / |P'(t)|.

Beyond either end the line continues straight along the end tangent (κ = 0), so a horizon that
runs past the goal still has a well-defined frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from floorline.planning.errors import PlanningInputError

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


@dataclass(frozen=True, eq=False)
class ReferenceLine:
    """A smooth reference path with arrays sampled every ``ds`` metres of arc length.

    Attributes (all numpy arrays of the same length, world frame, SI units):
    ``s`` arc length [m], ``x``, ``y`` [m], ``theta`` heading [rad], ``kappa`` curvature [1/m],
    ``dkappa`` dκ/ds [1/m²]. ``length`` is the total arc length [m].
    """

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    dkappa: np.ndarray
    length: float
    spline_x: CubicSpline
    spline_y: CubicSpline
    table_t: np.ndarray  # fine spline parameter samples
    table_s: np.ndarray  # arc length at those samples
    tree: cKDTree  # KD-tree over the spline at ``table_t`` (coarse nearest-point lookup)
    knots: np.ndarray  # spline breakpoints (chord length of the waypoints)
    coef: np.ndarray  # (2, 4, m) piecewise cubic coefficients of x and y, highest power first
    #: ``frenet.project``'s last single-point result (the point's bytes → t): a navigation cycle
    #: projects the robot's position on its reference up to three times (the local plan, the
    #: heading check, the blocked check): 0.06 ms each with the compiled projection, most of it the
    #: KD-tree lookup (0.65 ms in numpy), on a 2-core AMD EPYC under load.
    projection_memo: dict[bytes, float] = field(default_factory=dict, repr=False)

    @classmethod
    def from_waypoints(cls, xy: np.ndarray, ds: float = 0.05, oversample: int = 5) -> ReferenceLine:
        """Fit the spline through ``xy`` (N, 2) world-frame waypoints [m] and sample every ``ds`` m."""
        pts = np.asarray(xy, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise PlanningInputError(f"waypoints must be (N, 2), got shape {pts.shape}", field="xy")
        if not np.all(np.isfinite(pts)):
            raise PlanningInputError("waypoints contain NaN or inf", field="xy")
        if not (np.isfinite(ds) and ds > 0):
            raise PlanningInputError(f"ds must be > 0, got {ds}", field="ds")
        # Repeated points give zero chord steps, which a spline cannot take: drop them.
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], step > 1e-9])
        pts = pts[keep]
        if len(pts) < 2:
            raise PlanningInputError("need at least two distinct waypoints", field="xy")
        t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        # Two points: a straight segment; "natural" end conditions otherwise keep the ends free of
        # curvature spikes (the robot starts and ends roughly straight).
        bc = "natural" if len(pts) > 2 else "not-a-knot"
        sx = CubicSpline(t, pts[:, 0], bc_type=bc)
        sy = CubicSpline(t, pts[:, 1], bc_type=bc)

        # Fine table t -> s with per-interval Gauss-Legendre arc length.
        n_fine = max(2, int(np.ceil(t[-1] / (ds / oversample))) + 1)
        tt = np.linspace(0.0, t[-1], n_fine)
        a, b = tt[:-1], tt[1:]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        tq = mid[:, None] + half[:, None] * _GAUSS_X[None, :]
        speed = np.hypot(sx(tq, 1), sy(tq, 1))
        seg = half * (speed @ _GAUSS_W)
        ss = np.concatenate([[0.0], np.cumsum(seg)])
        length = float(ss[-1])

        n = max(2, int(np.ceil(length / ds)) + 1)
        s = np.linspace(0.0, length, n)
        line = cls(
            s=s,
            x=np.empty(0),
            y=np.empty(0),
            theta=np.empty(0),
            kappa=np.empty(0),
            dkappa=np.empty(0),
            length=length,
            spline_x=sx,
            spline_y=sy,
            table_t=tt,
            table_s=ss,
            tree=cKDTree(np.column_stack([sx(tt), sy(tt)])),
            knots=np.asarray(sx.x, dtype=float),
            coef=np.stack([np.asarray(sx.c, dtype=float), np.asarray(sy.c, dtype=float)]),
        )
        x, y, th, k, dk = line.evaluate(s)
        object.__setattr__(line, "x", x)
        object.__setattr__(line, "y", y)
        object.__setattr__(line, "theta", th)
        object.__setattr__(line, "kappa", k)
        object.__setattr__(line, "dkappa", dk)
        return line

    # -- parameter conversion -------------------------------------------------------------------
    def t_of_s(self, s: np.ndarray) -> np.ndarray:
        """Spline parameter for arc length ``s`` (clipped to the line)."""
        return np.interp(s, self.table_s, self.table_t)

    def s_of_t(self, t: np.ndarray) -> np.ndarray:
        """Arc length for spline parameter ``t`` (clipped to the line)."""
        return np.interp(t, self.table_t, self.table_s)

    def derivatives_t(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """(x, y, x', y', x'', y'', x''', y''') of the spline at parameter ``t`` (clipped to the knots).

        Horner evaluation on the spline's piecewise coefficients: one interval lookup for all eight
        values, several times faster than eight ``CubicSpline.__call__`` on small arrays.
        """
        knots = self.knots
        tc = np.clip(np.asarray(t, dtype=float), knots[0], knots[-1])
        i = np.clip(np.searchsorted(knots, tc, side="right") - 1, 0, len(knots) - 2)
        h = tc - knots[i]
        a, b, c, d = self.coef[:, 0, i], self.coef[:, 1, i], self.coef[:, 2, i], self.coef[:, 3, i]
        out = (
            ((a * h + b) * h + c) * h + d,
            (3.0 * a * h + 2.0 * b) * h + c,
            6.0 * a * h + 2.0 * b,
            6.0 * a,
        )
        x, y = out[0]
        dx, dy = out[1]
        ddx, ddy = out[2]
        d3x, d3y = out[3]
        return x, y, dx, dy, ddx, ddy, d3x, d3y

    def _geometry_t(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y, dx, dy, ddx, ddy, d3x, d3y = self.derivatives_t(t)
        d = dx * dx + dy * dy
        num = dx * ddy - dy * ddx
        kappa = num / d**1.5
        dnum = dx * d3y - dy * d3x
        dd = 2.0 * (dx * ddx + dy * ddy)
        dkappa_dt = dnum / d**1.5 - 1.5 * num * dd / d**2.5
        return x, y, np.arctan2(dy, dx), kappa, dkappa_dt / np.sqrt(d)

    # -- evaluation -----------------------------------------------------------------------------
    def evaluate(self, s: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """(x, y, theta, kappa, dkappa) at arc length ``s``; straight extension beyond the ends."""
        s_arr = np.asarray(s, dtype=float)
        sc = np.clip(s_arr, 0.0, self.length)
        x, y, th, k, dk = self._geometry_t(self.t_of_s(sc))
        over = s_arr - sc
        if np.any(over != 0.0):
            x = x + over * np.cos(th)
            y = y + over * np.sin(th)
            outside = over != 0.0
            k = np.where(outside, 0.0, k)
            dk = np.where(outside, 0.0, dk)
        return x, y, th, k, dk

    def interpolate(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, theta, kappa) at arc length ``s`` [m]; accepts scalars or arrays."""
        x, y, th, k, _ = self.evaluate(s)
        return x, y, th, k

    @property
    def xy(self) -> np.ndarray:
        """The samples as an (N, 2) array [m]."""
        return np.column_stack([self.x, self.y])
