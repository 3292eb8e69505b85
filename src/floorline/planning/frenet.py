"""Cartesian ↔ Frenet conversion against a :class:`ReferenceLine`.

Frenet coordinates: ``s`` arc length along the reference line [m], ``l`` lateral offset [m], positive
to the left of the direction of travel (REP 103: y left). Derivatives are taken with respect to ``s``:
``l′ = dl/ds``, ``l″ = d²l/ds²``.

Points are projected onto the nearest point of the line: a coarse lookup on the fine spline samples
(KD-tree, vectorised), then a safeguarded Newton iteration (Newton steps, bisection whenever a step
leaves the bracket or the Hessian is not positive) on the spline parameter for the root of
``f(t) = (P(t) − p)·P′(t)`` inside the two sample intervals around the coarse hit. The projection is
unique for points with ``|l| < 1/κ_max`` of the nearby line; beyond that "nearest" is still returned
but a round trip may land elsewhere. Points beyond the ends project onto the straight extension of
the line (``s < 0`` or ``s > length``), matching :meth:`ReferenceLine.evaluate`.

Robot state ↔ Frenet uses the standard formulas (Werling et al. 2010; the same as Apollo's
``CartesianFrenetConverter``), with ``Δθ = θ − θ_r`` and ``1 − κ_r l`` the lateral scale::

    l′ = (1 − κ_r l) tan Δθ
    l″ = −(κ_r′ l + κ_r l′) tan Δθ + (1 − κ_r l)/cos²Δθ · (κ (1 − κ_r l)/cos Δθ − κ_r)
"""

# ruff: noqa: E741  (``l`` is the Frenet lateral offset, the paper's and Apollo's name)
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from floorline.compiled import lazy_kernel
from floorline.geometry.transforms import wrap_angle
from floorline.planning.reference_line import ReferenceLine


@dataclass(frozen=True)
class FrenetState:
    """Robot state in the Frenet frame: ``s`` [m], ``l`` [m], ``dl`` = l′ [-], ``ddl`` = l″ [1/m]."""

    s: float
    l: float
    dl: float
    ddl: float


def project(ref: ReferenceLine, xy: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Spline parameter ``t`` of the nearest point on ``ref`` for each row of ``xy`` (N, 2)."""
    pts = np.atleast_2d(np.asarray(xy, dtype=float))
    key = pts.tobytes() + int(iterations).to_bytes(4, "little") if len(pts) == 1 else None
    if key is not None and key in ref.projection_memo:
        return np.array([ref.projection_memo[key]])
    t = _project(ref, pts, iterations)
    if key is not None:
        # one entry: the robot has moved by the next cycle
        ref.projection_memo.clear()
        ref.projection_memo[key] = float(t[0])
    return t


def _project(ref: ReferenceLine, pts: np.ndarray, iterations: int) -> np.ndarray:
    _, k = ref.tree.query(pts)
    k = np.asarray(k, dtype=np.int64).reshape(-1)
    kernel = _newton_kernel() if np.all(np.isfinite(pts)) else None
    if kernel is None:
        return _newton_numpy(ref, pts, k, iterations)
    tol = 1e-10 * max(1.0, float(ref.table_t[-1]))
    return kernel(ref.knots, ref.coef, ref.table_t, k, np.ascontiguousarray(pts[:, 0]),
                  np.ascontiguousarray(pts[:, 1]), int(iterations), tol)  # fmt: skip


def _newton_numpy(ref: ReferenceLine, pts: np.ndarray, k: np.ndarray, iterations: int) -> np.ndarray:
    """The safeguarded Newton iteration in numpy, from the coarse hits ``k`` (the compiled kernel's
    reference, and the path for points that are not finite)."""
    tt = ref.table_t
    lo = tt[np.maximum(k - 1, 0)]
    hi = tt[np.minimum(k + 1, len(tt) - 1)]
    px, py = pts[:, 0], pts[:, 1]

    def grad(t: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, dx, dy, ddx, ddy, _, _ = ref.derivatives_t(t)
        ex, ey = x - qx, y - qy
        return ex * dx + ey * dy, dx * dx + dy * dy + ex * ddx + ey * ddy

    f_lo, _ = grad(lo, px, py)
    f_hi, _ = grad(hi, px, py)
    # Without a sign change the minimum sits on a bracket end (only happens at the line's ends, or
    # for points far outside the unique band).
    at_lo = f_lo >= 0.0
    at_hi = (f_hi <= 0.0) & ~at_lo
    active = ~(at_lo | at_hi)
    t = np.where(at_lo, lo, np.where(at_hi, hi, tt[k]))
    if np.any(active):
        a, b, ta = lo[active], hi[active], t[active]
        pxa, pya = px[active], py[active]
        tol = 1e-10 * max(1.0, float(tt[-1]))  # 0.1 nm per metre of line: far below any use
        for _ in range(iterations):
            f, fp = grad(ta, pxa, pya)
            a = np.where(f < 0.0, ta, a)
            b = np.where(f >= 0.0, ta, b)
            with np.errstate(divide="ignore", invalid="ignore"):
                tn = ta - f / fp
            # Non-strict: a converged step lands on the bracket end it just moved.
            bad = ~(fp > 0.0) | ~(tn >= a) | ~(tn <= b)
            tn = np.where(bad, 0.5 * (a + b), tn)
            done = np.abs(tn - ta) <= tol
            ta = tn
            if np.all(done):
                break
        t[active] = ta
    return t


def _build_newton(numba):  # type: ignore[no-untyped-def]
    """:func:`_newton_numpy` point by point, with the same operations in the same order (its points
    also iterate in lockstep until all have converged), so the two agree bit for bit (tested). For
    the robot's one point a cycle, the projection with it takes 0.06 ms (0.05 ms of it the KD-tree
    lookup) where numpy's small-array overhead took 0.65 ms (2-core AMD EPYC, under load)."""

    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def newton(knots, coef, tt, k, px, py, iterations, tol):  # type: ignore[no-untyped-def]
        # An inner function, which numba inlines: a separate jitted ``grad`` is a free variable of
        # ``newton``, and numba's cache misses on it in every new process (it compiled again, ~2 s,
        # and wrote one more cache file each time).
        def grad(knots, coef, t, qx, qy):  # type: ignore[no-untyped-def]
            # ReferenceLine.derivatives_t, then (P − q)·P′ and its derivative
            tc = min(max(t, knots[0]), knots[-1])
            i = min(max(np.searchsorted(knots, tc, side="right") - 1, 0), len(knots) - 2)
            h = tc - knots[i]
            ax, bx, cx, dx0 = coef[0, 0, i], coef[0, 1, i], coef[0, 2, i], coef[0, 3, i]
            ay, by, cy, dy0 = coef[1, 0, i], coef[1, 1, i], coef[1, 2, i], coef[1, 3, i]
            x = ((ax * h + bx) * h + cx) * h + dx0
            y = ((ay * h + by) * h + cy) * h + dy0
            dx = (3.0 * ax * h + 2.0 * bx) * h + cx
            dy = (3.0 * ay * h + 2.0 * by) * h + cy
            ddx = 6.0 * ax * h + 2.0 * bx
            ddy = 6.0 * ay * h + 2.0 * by
            ex, ey = x - qx, y - qy
            return ex * dx + ey * dy, dx * dx + dy * dy + ex * ddx + ey * ddy

        n, m = len(k), len(tt)
        t = np.empty(n)
        a = np.empty(n)
        b = np.empty(n)
        active = np.zeros(n, dtype=np.bool_)
        for j in range(n):
            a[j] = tt[max(k[j] - 1, 0)]
            b[j] = tt[min(k[j] + 1, m - 1)]
            f_lo = grad(knots, coef, a[j], px[j], py[j])[0]
            f_hi = grad(knots, coef, b[j], px[j], py[j])[0]
            if f_lo >= 0.0:
                t[j] = a[j]
            elif f_hi <= 0.0:
                t[j] = b[j]
            else:
                t[j] = tt[k[j]]
                active[j] = True
        for _ in range(iterations):
            all_done = True
            for j in range(n):
                if not active[j]:
                    continue
                f, fp = grad(knots, coef, t[j], px[j], py[j])
                if f < 0.0:
                    a[j] = t[j]
                if f >= 0.0:
                    b[j] = t[j]
                tn = t[j] - f / fp
                if not (fp > 0.0) or not (tn >= a[j]) or not (tn <= b[j]):
                    tn = 0.5 * (a[j] + b[j])
                if not (abs(tn - t[j]) <= tol):
                    all_done = False
                t[j] = tn
            if all_done:
                break
        return t

    return newton


#: the compiled Newton iteration (``floorline.compiled``)
_newton_kernel = lazy_kernel(_build_newton)


def cartesian_to_frenet(ref: ReferenceLine, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s, l) [m] of world-frame points ``xy`` (N, 2)."""
    pts = np.atleast_2d(np.asarray(xy, dtype=float))
    if len(pts) == 0:
        return np.empty(0), np.empty(0)
    t = project(ref, pts)
    x, y, dx, dy, _, _, _, _ = ref.derivatives_t(t)
    norm = np.hypot(dx, dy)
    tx, ty = dx / norm, dy / norm
    ex, ey = pts[:, 0] - x, pts[:, 1] - y
    # ``along`` is ~0 at an interior foot point; at the ends it extends s along the straight extension.
    along = ex * tx + ey * ty
    s = ref.s_of_t(t) + along
    l = tx * ey - ty * ex
    return s, l


def frenet_to_cartesian(ref: ReferenceLine, s: np.ndarray, l: np.ndarray) -> np.ndarray:
    """World-frame points (N, 2) [m] for Frenet ``s``, ``l`` [m]."""
    x, y, th, _, _ = ref.evaluate(np.asarray(s, dtype=float))
    l = np.asarray(l, dtype=float)
    return np.stack([x - np.sin(th) * l, y + np.cos(th) * l], axis=-1)


def state_to_frenet(ref: ReferenceLine, x: float, y: float, yaw: float, kappa: float = 0.0) -> FrenetState:
    """Frenet state (s, l, l′, l″) of a robot at (x, y) [m] with heading ``yaw`` [rad], path curvature
    ``kappa`` [1/m]. ``|Δθ|`` must stay below π/2 (the robot faces along the line)."""
    s, l, dl, ddl = states_to_frenet(ref, np.array([[x, y]]), np.array([yaw]), np.array([kappa]))
    return FrenetState(float(s[0]), float(l[0]), float(dl[0]), float(ddl[0]))


def states_to_frenet(
    ref: ReferenceLine, xy: np.ndarray, yaw: np.ndarray, kappa: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`state_to_frenet`: arrays (s, l, l′, l″)."""
    s, l = cartesian_to_frenet(ref, xy)
    _, _, rth, rk, rdk = ref.evaluate(s)
    one_minus = 1.0 - rk * l
    dth = wrap_angle(np.asarray(yaw, dtype=float) - rth)
    tan_d, cos_d = np.tan(dth), np.cos(dth)
    dl = one_minus * tan_d
    ddl = -(rdk * l + rk * dl) * tan_d + one_minus / cos_d**2 * (
        np.asarray(kappa, dtype=float) * one_minus / cos_d - rk
    )
    return s, l, dl, ddl


def frenet_to_states(
    ref: ReferenceLine, s: np.ndarray, l: np.ndarray, dl: np.ndarray, ddl: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World-frame (x, y, yaw, kappa) for Frenet arrays (s, l, l′, l″) [m, m, -, 1/m]."""
    s = np.asarray(s, dtype=float)
    l, dl, ddl = (np.asarray(v, dtype=float) for v in (l, dl, ddl))
    rx, ry, rth, rk, rdk = ref.evaluate(s)
    x = rx - np.sin(rth) * l
    y = ry + np.cos(rth) * l
    one_minus = 1.0 - rk * l
    dth = np.arctan2(dl, one_minus)
    tan_d, cos_d = np.tan(dth), np.cos(dth)
    kappa = ((ddl + (rdk * l + rk * dl) * tan_d) * cos_d**2 / one_minus + rk) * cos_d / one_minus
    return x, y, wrap_angle(dth + rth), kappa


def frenet_to_state(
    ref: ReferenceLine, s: float, l: float, dl: float, ddl: float
) -> tuple[float, float, float, float]:
    """Scalar :func:`frenet_to_states`: (x, y, yaw, kappa)."""
    x, y, th, k = frenet_to_states(ref, np.array([s]), np.array([l]), np.array([dl]), np.array([ddl]))
    return float(x[0]), float(y[0]), float(th[0]), float(k[0])
