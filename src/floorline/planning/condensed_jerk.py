"""The piecewise-jerk path QP condensed onto l″ and solved exactly by a dual active-set method (DAQP).

Same problem as :mod:`floorline.planning.piecewise_jerk` (Apollo's formulation, DESIGN §5.5): the
same objective, boxes, jerk rows and continuity between stations ``s_i = s_0 + iΔs``. Only the
algebra and the solver differ.

**Condensing.** Between stations the third derivative is constant, so the state at station i+1 is
an affine function of the state at i and the two curvatures ``l″_i, l″_{i+1}``::

    l′_{i+1} = l′_i + ½Δs (l″_i + l″_{i+1})
    l_{i+1}  = l_i + Δs l′_i + Δs²/3 l″_i + Δs²/6 l″_{i+1}

From the fixed initial state ``(l_0, l′_0, l″_0)`` every ``l′`` and ``l`` is affine in the curvature
vector ``u = l″`` (length n)::

    l′ = l′_0 · 1 + M1 u          l = l_0 · 1 + l′_0 · Δs·i + M0 u

(``M1``, ``M0`` lower triangular, built once by running the recurrences on unit vectors). The
continuity equalities disappear; the decision vector is u alone with ``u_0 = l″_0`` fixed, and

    ½ uᵀHu + fᵀu,  H = 2Δs (w_l M0ᵀM0 + w_dl M1ᵀM1 + w_ddl I + w_dddl/Δs² DᵀD) + end terms,

``D`` the first difference (the jerk rows). Constraint rows: ``u`` boxes (simple bounds), the l
boxes ``M0 u ∈ [l_min − c0, l_max − c0]`` and the l′ limits ``M1 u ∈ [−dl − c1, dl − c1]`` at
stations 1..n−1 (station 0 is the initial state), and the jerk rows ``D u ∈ ±dddl Δs``.

**Why an exact solver.** On 1943 QPs recorded in four train-split lidar episodes (BENCHMARKS, round
20), OSQP (ADMM) stopped at its 250-iteration budget in most solves. 425 feasible problems failed,
and the paths it accepted at the budget were up to 0.59 m from the optimum. The dense condensed
problem has 51 variables and about 200 rows. DAQP (Arnström, Bemporad and Axehill, 2022) solves it
to the exact optimum (within 1e-6 m of an interior-point solver at p95) in 0.22 ms median and
0.26 ms p95 per call, Python included (8 iterations median). It found all 340 infeasible problems
infeasible, in as few. It is the planner's option ``qp_solver="daqp"``, not its default: on 96
paired train-split episodes the camera drove worse with it (BENCHMARKS, round 20).

Each solve is cold (no state between cycles), so a cycle's result depends on its inputs alone: this
keeps episodes bit-reproducible whatever came before.

**Consistency with the previous plan** (optional, ``consistency`` > 0): the term
``w_c Σ (l_i − l_prev,i)²`` (an integral weight per metre, like the others) over the stations the
previous plan covers is meant to keep a plan from jumping with every flicker of the obstacles, as
OSQP's warm start at its iteration budget may do implicitly (its iterate moves only part of the way
from the previous solution each cycle). With w_c = 1 it did not help the camera on train-split
worlds (BENCHMARKS, round 20).
"""

# ruff: noqa: E741  (``l`` is the Frenet lateral offset, the paper's and Apollo's name)
from __future__ import annotations

import time

import daqp
import numpy as np
from numpy.typing import NDArray

from floorline.planning.errors import PlanningInputError
from floorline.planning.piecewise_jerk import (
    MAX_ITER_REACHED,
    PRIMAL_INFEASIBLE,
    SOLVED,
    PathLimits,
    PathWeights,
    QPResult,
    checked_problem,
)

#: DAQP exit flags (https://darnstrom.github.io/daqp/parameters): 1 optimal, 2 optimal with soft
#: constraints violated (none here), -1 primal infeasible, -4 iteration limit.
_DAQP_OPTIMAL = (1, 2)
_DAQP_INFEASIBLE = -1
_DAQP_ITER_LIMIT = -4
#: DAQP's ``sense`` flag for an equality row (u_0 = l″_0).
_SENSE_EQUALITY = 5


def propagation_maps(n: int, ds: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(M0, M1)``, each n × n: ``l = c0 + M0 u`` and ``l′ = c1 + M1 u`` for curvatures ``u``.

    Built by running the module docstring's recurrences row by row, so they are the piecewise-jerk
    integrator exactly (not a finite-difference approximation).
    """
    M1 = np.zeros((n, n))
    M0 = np.zeros((n, n))
    for i in range(n - 1):
        M1[i + 1] = M1[i]
        M1[i + 1, i] += 0.5 * ds
        M1[i + 1, i + 1] += 0.5 * ds
        M0[i + 1] = M0[i] + ds * M1[i]
        M0[i + 1, i] += ds * ds / 3.0
        M0[i + 1, i + 1] += ds * ds / 6.0
    return M0, M1


class CondensedJerkPathQP:
    """The piecewise-jerk QP of ``n`` stations spaced ``ds`` m, condensed onto l″, solved by DAQP.

    Same interface as :class:`~floorline.planning.piecewise_jerk.PiecewiseJerkPathQP`:
    ``solve(l_bounds, init_state, l_end=0.0, w_l=None)`` returns a :class:`QPResult` with the
    optimum, or ``ok = False`` and status ``primal infeasible`` when no path meets the bounds and
    limits. ``max_iter`` bounds DAQP's active-set changes (it needs tens).
    """

    def __init__(
        self,
        n: int,
        ds: float,
        weights: PathWeights | None = None,
        limits: PathLimits | None = None,
        *,
        max_iter: int = 1000,
        consistency: float = 0.0,
    ) -> None:
        self.n, self.ds = n, float(ds)
        self.weights, self.limits = checked_problem(n, ds, weights, limits)
        w = self.weights
        if not (consistency >= 0 and np.isfinite(consistency)):
            raise PlanningInputError(f"consistency must be >= 0, got {consistency}", field="consistency")
        self.max_iter = int(max_iter)
        self.consistency = float(consistency)
        self._w_l = w.l
        M0, M1 = propagation_maps(n, self.ds)
        self._M0, self._M1 = M0, M1
        D = (np.eye(n, k=1) - np.eye(n))[:-1]  # (n−1) × n: l″_{i+1} − l″_i
        last = np.zeros(n)
        last[-1] = 1.0
        # H without the w_l part (the dynamic weight), and the l-part per unit w_l.
        self._H_rest = (
            2.0 * self.ds * (w.dl * M1.T @ M1 + w.ddl * np.eye(n) + (w.dddl / self.ds**2) * D.T @ D)
            + 2.0 * self.ds * (w.end_l * np.outer(M0[-1], M0[-1]) + w.end_dl * np.outer(M1[-1], M1[-1]))
            + 2.0 * self.ds * w.end_ddl * np.outer(last, last)
        )
        self._H_l = 2.0 * self.ds * (M0.T @ M0)
        # General rows: l boxes and l′ limits at stations 1..n−1 (station 0 is the initial state),
        # then the jerk rows. Simple bounds (the u boxes) come first in DAQP's bound vectors.
        self._A = np.ascontiguousarray(np.vstack([M0[1:], M1[1:], D]))
        self._sense = np.zeros(n + self._A.shape[0], dtype=np.int32)
        self._sense[0] = _SENSE_EQUALITY
        self.last_x: np.ndarray | None = None

    def _affine(self, init_state: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """``(c0, c1)``: l and l′ of the path with zero curvature from ``init_state``."""
        l0, dl0, _ = init_state
        c1 = np.full(self.n, dl0)
        c0 = l0 + self.ds * np.arange(self.n) * dl0
        return c0, c1

    def objective_terms(
        self, init_state: tuple[float, float, float], l_end: float = 0.0, l_prev: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(H, f)`` of the condensed objective ``½ uᵀHu + fᵀu`` (up to a constant) for this
        initial state, end target and, with ``consistency`` > 0, previous plan (module docstring)."""
        n, ds, w = self.n, self.ds, self.weights
        c0, c1 = self._affine(init_state)
        H = self._H_rest + self._w_l * self._H_l
        f = 2.0 * ds * (self._w_l * self._M0.T @ c0 + w.dl * self._M1.T @ c1)
        f += 2.0 * ds * (w.end_l * (c0[-1] - l_end) * self._M0[-1] + w.end_dl * c1[-1] * self._M1[-1])
        if l_prev is not None and self.consistency > 0:
            lp = np.asarray(l_prev, dtype=float)
            if lp.shape != (n,):
                raise PlanningInputError(f"l_prev must have length {n}", field="l_prev")
            m = np.isfinite(lp)
            Mm = self._M0[m]
            H = H + 2.0 * ds * self.consistency * (Mm.T @ Mm)
            f = f + 2.0 * ds * self.consistency * (Mm.T @ (c0[m] - lp[m]))
        return H, f

    def solve(
        self,
        l_bounds: tuple[np.ndarray, np.ndarray],
        init_state: tuple[float, float, float],
        *,
        l_end: float = 0.0,
        w_l: float | None = None,
        warm_x: np.ndarray | None = None,
        l_prev: np.ndarray | None = None,
    ) -> QPResult:
        """Solve for bounds ``(l_min, l_max)`` (length n each, m) from ``init_state = (l, l′, l″)``.

        ``w_l`` overrides the l weight for this and later cycles (dynamic weights). ``warm_x`` is
        accepted for interface parity and ignored: each solve is cold (module docstring).
        ``l_prev`` (length n, m; NaN where the previous plan does not reach) is the previous plan at
        these stations, for the consistency term.
        """
        del warm_x
        t0 = time.perf_counter()
        n, ds, lim = self.n, self.ds, self.limits
        lo = np.asarray(l_bounds[0], dtype=float)
        hi = np.asarray(l_bounds[1], dtype=float)
        if lo.shape != (n,) or hi.shape != (n,):
            raise PlanningInputError(f"l_bounds must be two arrays of length {n}", field="l_bounds")
        l0, dl0, ddl0 = (float(v) for v in init_state)

        def failed(status: str, val: int, iters: int = 0) -> QPResult:
            nan = np.full(n, np.nan)
            return QPResult(nan, nan.copy(), nan.copy(), status, val, iters, 1e3 * (time.perf_counter() - t0))

        finite = np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.isfinite([l0, dl0, ddl0]).all()
        if not finite or np.any(lo[1:] > hi[1:]):
            return failed("bad bounds", -1)
        if w_l is not None and w_l > 0:
            self._w_l = float(w_l)
        c0, c1 = self._affine((l0, dl0, ddl0))
        H, f = self.objective_terms((l0, dl0, ddl0), l_end, l_prev)
        jerk = lim.dddl * ds
        u_lo = np.full(n, -lim.ddl)
        u_hi = np.full(n, lim.ddl)
        u_lo[0] = u_hi[0] = ddl0
        b_lo = np.concatenate([u_lo, lo[1:] - c0[1:], -lim.dl - c1[1:], np.full(n - 1, -jerk)])
        b_hi = np.concatenate([u_hi, hi[1:] - c0[1:], lim.dl - c1[1:], np.full(n - 1, jerk)])
        u, _, flag, info = daqp.solve(H, f, self._A, b_hi, b_lo, self._sense.copy(), iter_limit=self.max_iter)
        iters = int(info["iterations"])
        if flag == _DAQP_INFEASIBLE:
            return failed("primal infeasible", PRIMAL_INFEASIBLE, iters)
        if flag not in _DAQP_OPTIMAL:
            val = MAX_ITER_REACHED if flag == _DAQP_ITER_LIMIT else -1
            return failed(f"DAQP exit flag {flag}", val, iters)
        u = np.asarray(u, dtype=float)
        l = c0 + self._M0 @ u
        dl = c1 + self._M1 @ u
        self.last_x = np.concatenate([l, dl, u])
        return QPResult(
            l=l,
            dl=dl,
            ddl=u.copy(),
            status="solved",
            status_val=SOLVED,
            iterations=iters,
            solve_ms=1e3 * (time.perf_counter() - t0),
        )
