"""Piecewise-jerk lateral path QP (Apollo's formulation, DESIGN §5.5), solved with OSQP.

This is the local planner's default. The same problem condensed onto its curvatures and solved
exactly by DAQP is :mod:`floorline.planning.condensed_jerk` (``LocalPlannerConfig.qp_solver="daqp"``).
On QPs recorded in train-split lidar episodes this ADMM solve stops at its iteration budget in most
cycles (BENCHMARKS, round 20), yet the exact solver drove the camera worse on train-split worlds, so
it is an option and not the default.

Decision vector ``x = [l_0..l_{n−1}, l′_0..l′_{n−1}, l″_0..l″_{n−1}]`` on stations ``s_i = s_0 + iΔs``
(``l`` lateral offset [m] in the Frenet frame, primes are d/ds). Between stations the third derivative
is constant, which gives the two continuity equalities below. Objective (paper Eq. 9 plus a soft
end-state term)::

    J = Σ w_l l_i² + w_dl l′_i² + w_ddl l″_i² + w_dddl Σ ((l″_{i+1} − l″_i)/Δs)²
        + w_end_l (l_{n−1} − l_end)² + w_end_dl l′_{n−1}² + w_end_ddl l″_{n−1}²

OSQP minimises ``½ xᵀPx + qᵀx`` and reads **only the upper triangle** of ``P``: the jerk cross terms
``−2 w_dddl/Δs²`` sit at (l″_i, l″_{i+1}) with row < column. A ``P`` holding them in the lower
triangle would be silently truncated to its diagonal (Apollo's older file stored them below the
diagonal and doubled them).

Constraint rows, in this order (``m = 6n``)::

    n      l_min,i  ≤ l_i  ≤ l_max,i
    n      −dl_max  ≤ l′_i ≤ dl_max
    n      −ddl_max ≤ l″_i ≤ ddl_max
    n−1    −j_max Δs ≤ l″_{i+1} − l″_i ≤ j_max Δs
    n−1    l′_{i+1} − l′_i − ½Δs (l″_i + l″_{i+1}) = 0
    n−1    l_{i+1} − l_i − Δs l′_i − Δs²/3 l″_i − Δs²/6 l″_{i+1} = 0
    3      l_0 = l_init, l′_0 = l′_init, l″_0 = l″_init

Scaling (why this converges in tens of iterations). Apollo's weights 1/20/1000/50000 are sum weights
tuned at Δs = 0.5 m; at Δs = 0.2 m the jerk coefficient ``w_dddl/Δs²`` is 1.25e6 against ``w_l = 1``.
Three things, each measured on 100 random single-obstacle bound sets (n = 51, eps 3e-4, polishing):

1. *Weights per metre of path, sized for an indoor robot.* :class:`PathWeights` are integral weights:
   the discrete objective is ``Δs · J``, a Riemann sum of ``∫ w_l l² + w_dl l′² + w_ddl l″² + w_dddl l‴² ds``,
   so the trade-off does not change with the step. The defaults (1, 4, 10, 40 per metre) put the
   characteristic length ``(w_dddl/w_l)^{1/6} ≈ 1.85 m`` at an indoor robot's scale instead of a car's
   ~6 m (Apollo's), and the Hessian spans ~3 decades instead of ~6.
2. *No Ruiz equilibration* (``scaling=0``): on this chain-structured problem OSQP's equilibration made
   the tail worse (default weights: median/p95/max 45/656/1695 iterations with it, 30/180/335
   without; Apollo's weights: 1688/4000+/4000+ with it, 103/265/2495 without).
3. *Variables in metres*: the solver works on ``z = [l, L l′, L² l″]`` with ``L = (w_dddl/w_l)^{1/6}``
   (``x = D z``, ``P_z = D P D``, ``A_z = A D``), which stands in for the equilibration dropped in 2 (it
   matters for stiff weights: Apollo's with L = 1 reached 0.13 m error within 3e-4 stopping).
   Termination is checked every 5 iterations instead of OSQP's default 25, so a warm start stops early;
   polishing then returns the exact active-set solution (0 m error on all 100 above).

The sparse matrices are built once (fixed sparsity); a cycle changes only ``l``, ``u`` (bounds, initial
state) and ``q`` (end target), warm-started from the previous solution. A changed ``w_l`` (the
paper's dynamic weight) touches only the ``l`` diagonal of ``P``: it is pushed with ``update(Px=...,
Px_idx=...)``, which costs one refactorisation, and only when the value actually changes.
"""

# ruff: noqa: E741  (``l`` is the Frenet lateral offset, the paper's and Apollo's name)
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from floorline.planning.errors import PlanningInputError

SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
SOLVED_INACCURATE = int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
MAX_ITER_REACHED = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
PRIMAL_INFEASIBLE = int(osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE)
#: A solve stopped by its iteration budget is kept when its iterate violates no row by more than this
#: (m, and the matching units of l′, l″ rows): a real-time planner takes the nearly converged path
#: rather than none; the planner's dense collision check still guards it.
ACCEPT_VIOLATION = 2e-3


@dataclass(frozen=True)
class PathWeights:
    """Integral weights [per metre of path] on l², l′², l″², l‴² and the end state."""

    l: float = 1.0
    dl: float = 4.0
    ddl: float = 10.0
    dddl: float = 40.0
    end_l: float = 0.0
    end_dl: float = 0.0
    end_ddl: float = 0.0


#: Apollo's defaults, sum weights at Δs = 0.5 m (``solve_cold_apollo``).
APOLLO_WEIGHTS = (1.0, 20.0, 1000.0, 50000.0)


@dataclass(frozen=True)
class PathLimits:
    """Box limits: |l′| ≤ dl [-], |l″| ≤ ddl [1/m], |l‴| ≤ dddl [1/m²]."""

    dl: float = 2.0
    ddl: float = 2.0
    dddl: float = 8.0


@dataclass(frozen=True)
class QPResult:
    """Solution arrays (length n) and solver facts; ``ok`` when OSQP reports solved."""

    l: np.ndarray
    dl: np.ndarray
    ddl: np.ndarray
    status: str
    status_val: int
    iterations: int
    solve_ms: float

    @property
    def ok(self) -> bool:
        return self.status_val == SOLVED


def _structure(n: int, ds: float) -> tuple[sp.csc_matrix, np.ndarray]:
    """Constraint matrix A (6n × 3n) in the row order of the module docstring, and equality mask."""
    il, idl, iddl = np.arange(n), n + np.arange(n), 2 * n + np.arange(n)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []

    def add(r: np.ndarray, c: np.ndarray, v: float | np.ndarray) -> None:
        rows.append(np.asarray(r))
        cols.append(np.asarray(c))
        vals.append(np.broadcast_to(np.asarray(v, dtype=float), np.shape(r)))

    k = np.arange(n - 1)
    add(np.arange(3 * n), np.arange(3 * n), 1.0)  # boxes on l, l', l''
    r = 3 * n + k  # jerk rows
    add(r, iddl[k + 1], 1.0)
    add(r, iddl[k], -1.0)
    r = 3 * n + (n - 1) + k  # l' continuity
    add(r, idl[k + 1], 1.0)
    add(r, idl[k], -1.0)
    add(r, iddl[k], -0.5 * ds)
    add(r, iddl[k + 1], -0.5 * ds)
    r = 3 * n + 2 * (n - 1) + k  # l continuity
    add(r, il[k + 1], 1.0)
    add(r, il[k], -1.0)
    add(r, idl[k], -ds)
    add(r, iddl[k], -ds * ds / 3.0)
    add(r, iddl[k + 1], -ds * ds / 6.0)
    r0 = 3 * n + 3 * (n - 1)  # initial state
    add(np.arange(r0, r0 + 3), np.array([il[0], idl[0], iddl[0]]), 1.0)
    m = r0 + 3
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m, 3 * n))
    eq = np.zeros(m, dtype=bool)
    eq[3 * n + (n - 1) :] = True
    return A, eq


def hessian(
    n: int, ds: float, w_l: float, w_dl: float, w_ddl: float, w_dddl: float,
    end: tuple[float, float, float] = (0.0, 0.0, 0.0), scale: float = 1.0,
) -> sp.csc_matrix:  # fmt: skip
    """Upper-triangular P (3n × 3n, CSC) of ``scale · J`` in OSQP's ½xᵀPx convention.

    Sum weights; ``scale`` multiplies everything (Δs for integral weights). The sparsity does not
    depend on the weights (zeros are stored explicitly) so values can be updated in place.
    """
    wj = w_dddl / (ds * ds)
    dl_diag = np.full(n, w_l)
    d1 = np.full(n, w_dl)
    d2 = np.full(n, w_ddl + 2.0 * wj)
    d2[0] -= wj
    d2[-1] -= wj
    dl_diag[-1] += end[0]
    d1[-1] += end[1]
    d2[-1] += end[2]
    diag = 2.0 * scale * np.concatenate([dl_diag, d1, d2])
    cross = np.full(n - 1, -2.0 * scale * wj)
    idx = np.arange(3 * n)
    rows = np.concatenate([idx, 2 * n + np.arange(n - 1)])
    cols = np.concatenate([idx, 2 * n + np.arange(1, n)])
    P = sp.coo_matrix((np.concatenate([diag, cross]), (rows, cols)), shape=(3 * n, 3 * n)).tocsc()
    P.sort_indices()
    return P


def _check_bounds(l_bounds: tuple[np.ndarray, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(l_bounds[0], dtype=float)
    hi = np.asarray(l_bounds[1], dtype=float)
    if lo.shape != (n,) or hi.shape != (n,):
        raise PlanningInputError(f"l_bounds must be two arrays of length {n}", field="l_bounds")
    return lo, hi


def static_row_bounds(n: int, ds: float, limits: PathLimits) -> tuple[np.ndarray, np.ndarray]:
    """Row bounds that do not change between cycles (limits on l′, l″, jerk; continuity = 0)."""
    m = 6 * n
    lvec, uvec = np.zeros(m), np.zeros(m)
    lvec[n : 2 * n], uvec[n : 2 * n] = -limits.dl, limits.dl
    lvec[2 * n : 3 * n], uvec[2 * n : 3 * n] = -limits.ddl, limits.ddl
    j = 3 * n + np.arange(n - 1)
    lvec[j], uvec[j] = -limits.dddl * ds, limits.dddl * ds
    return lvec, uvec


def row_bounds(
    lvec_static: np.ndarray,
    uvec_static: np.ndarray,
    n: int,
    l_bounds: tuple[np.ndarray, np.ndarray],
    init_state: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """All row bounds for one cycle: the l boxes from ``l_bounds`` and the initial-state rows."""
    lo, hi = _check_bounds(l_bounds, n)
    l0, dl0, ddl0 = (float(v) for v in init_state)
    lvec, uvec = lvec_static.copy(), uvec_static.copy()
    lvec[:n], uvec[:n] = lo, hi
    # The robot is where it is: station 0's boxes always admit the initial state, so a robot that
    # drifted slightly outside its bounds or limits gets a path back instead of "infeasible".
    for off, v in ((0, l0), (n, dl0), (2 * n, ddl0)):
        lvec[off] = min(lvec[off], v)
        uvec[off] = max(uvec[off], v)
    r0 = 3 * n + 3 * (n - 1)
    lvec[r0 : r0 + 3] = uvec[r0 : r0 + 3] = (l0, dl0, ddl0)
    return lvec, uvec


def checked_problem(
    n: int, ds: float, weights: PathWeights | None, limits: PathLimits | None
) -> tuple[PathWeights, PathLimits]:
    """The weights and limits of a path QP of ``n`` stations ``ds`` m apart (defaults for None);
    :class:`PlanningInputError` for fewer than 3 stations, ``ds`` ≤ 0, a negative weight or w_l ≤ 0."""
    if n < 3:
        raise PlanningInputError(f"need at least 3 stations, got {n}", field="n")
    if not (ds > 0):
        raise PlanningInputError(f"ds must be > 0, got {ds}", field="ds")
    w = weights or PathWeights()
    if min(w.l, w.dl, w.ddl, w.dddl) < 0 or w.l <= 0:
        raise PlanningInputError(f"weights must be >= 0 and w_l > 0, got {w}", field="weights")
    return w, limits or PathLimits()


class PiecewiseJerkPathQP:
    """One OSQP workspace for paths of ``n`` stations spaced ``ds`` m, reused across cycles.

    ``solve(l_bounds, init_state, l_end=0.0, w_l=None)`` updates bounds, the end target (q) and, if
    given and changed, the ``l`` weight (P diagonal), then solves warm-started.
    """

    def __init__(
        self,
        n: int,
        ds: float,
        weights: PathWeights | None = None,
        limits: PathLimits | None = None,
        *,
        eps: float = 3e-4,
        max_iter: int = 4000,
        polishing: bool = True,
        length_scale: float | None = None,
        **osqp_settings: float,
    ) -> None:
        self.n, self.ds = n, float(ds)
        self.weights, self.limits = checked_problem(n, ds, weights, limits)
        w = self.weights
        self.length_scale = length_scale or (float((w.dddl / w.l) ** (1.0 / 6.0)) if w.dddl > 0 else 1.0)
        L = self.length_scale
        self._d = np.concatenate([np.ones(n), np.full(n, 1.0 / L), np.full(n, 1.0 / L**2)])
        self._w_l = w.l
        self.P = hessian(n, ds, w.l, w.dl, w.ddl, w.dddl, (w.end_l, w.end_dl, w.end_ddl), scale=ds)
        self.A, self._eq = _structure(n, ds)
        Dm = sp.diags(self._d)
        self._Pz = (Dm @ self.P @ Dm).tocsc()
        self._Pz.sort_indices()
        self._Az = (self.A @ Dm).tocsc()
        # Position of the l-block diagonal inside Pz.data (for dynamic w_l updates).
        coo = self._Pz.tocoo()
        pos = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(coo.row, coo.col))}
        self._pl_idx = np.array([pos[(i, i)] for i in range(n)], dtype=np.int64)
        self._pl_base = self._Pz.data[self._pl_idx].copy()
        self._lvec, self._uvec = static_row_bounds(n, self.ds, self.limits)
        lvec0, uvec0 = self.bounds_vectors((np.full(n, -1.0), np.full(n, 1.0)), (0.0, 0.0, 0.0))
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._Pz,
            np.zeros(3 * n),
            self._Az,
            lvec0,
            uvec0,
            **{
                "verbose": False,
                "polishing": polishing,
                "warm_starting": True,
                "eps_abs": eps,
                "eps_rel": eps,
                "max_iter": max_iter,
                "check_termination": 5,
                "adaptive_rho_interval": 25,
                "polish_refine_iter": 5,
                "scaling": 0,
                **osqp_settings,
            },
        )
        self.last_x: np.ndarray | None = None
        self.last_y: np.ndarray | None = None

    def bounds_vectors(
        self, l_bounds: tuple[np.ndarray, np.ndarray], init_state: tuple[float, float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Row bounds (l, u) of the constraint rows for one cycle."""
        return row_bounds(self._lvec, self._uvec, self.n, l_bounds, init_state)

    def linear_term(self, l_end: float = 0.0) -> np.ndarray:
        """q (unscaled) of the end-state target ``w_end_l (l_{n−1} − l_end)²``."""
        q = np.zeros(3 * self.n)
        q[self.n - 1] = -2.0 * self.ds * self.weights.end_l * l_end
        return q

    def solve(
        self,
        l_bounds: tuple[np.ndarray, np.ndarray],
        init_state: tuple[float, float, float],
        *,
        l_end: float = 0.0,
        w_l: float | None = None,
        warm_x: np.ndarray | None = None,
    ) -> QPResult:
        """Solve for bounds ``(l_min, l_max)`` (length n each, m) from ``init_state = (l, l′, l″)``.

        ``w_l`` overrides the l weight for this and later cycles (dynamic weights); ``warm_x`` is an
        optional primal guess ``[l, l′, l″]`` (e.g. the previous plan shifted to the new stations).
        """
        t0 = time.perf_counter()
        lvec, uvec = self.bounds_vectors(l_bounds, init_state)
        if np.any(lvec > uvec) or not (np.all(np.isfinite(lvec)) and np.all(np.isfinite(uvec))):
            return QPResult(*(np.full(self.n, np.nan),) * 3, "bad bounds", -1, 0,
                            1e3 * (time.perf_counter() - t0))  # fmt: skip
        if w_l is not None and w_l > 0 and abs(w_l - self._w_l) > 1e-12 * max(1.0, w_l):
            new = self._pl_base.copy()
            # l diagonal is 2·Δs·(w_l [+ end_l at the last station]); only the w_l part changes.
            new += 2.0 * self.ds * (w_l - self.weights.l)
            self._solver.update(Px=new, Px_idx=self._pl_idx)
            self._w_l = float(w_l)
        if init_state[0] == 0.0 and init_state[1] == 0.0 and init_state[2] == 0.0 and l_end == 0.0:
            if np.all(lvec[: self.n] <= 0.0) and np.all(uvec[: self.n] >= 0.0):
                # x = 0 is feasible and the unconstrained optimum: exact, and OSQP's polish step would
                # print "no active set" on stdout (it ignores verbose=False) for exactly this case.
                z = np.zeros(self.n)
                self.last_x = np.zeros(3 * self.n)
                return QPResult(z, z.copy(), z.copy(), "solved", SOLVED, 0,
                                1e3 * (time.perf_counter() - t0))  # fmt: skip
        self._solver.update(q=self._d * self.linear_term(l_end), l=lvec, u=uvec)
        if warm_x is not None:
            self._solver.warm_start(x=np.asarray(warm_x, dtype=float) / self._d)
        res = self._solver.solve(raise_error=False)
        info = res.info
        x = np.asarray(res.x, dtype=float) * self._d
        n = self.n
        status, status_val = str(info.status), int(info.status_val)
        if status_val == MAX_ITER_REACHED and np.all(np.isfinite(x)):
            r = self.A @ x
            viol = float(max(np.max(lvec - r), np.max(r - uvec), 0.0))
            if viol <= ACCEPT_VIOLATION:
                status, status_val = (
                    f"iteration budget reached, feasible within {viol:.1e}",
                    SOLVED_INACCURATE,
                )
        ok = status_val in (SOLVED, SOLVED_INACCURATE)
        if ok:
            self.last_x = x
            # Rows are not rescaled (only variables are), so OSQP's y is the dual of these rows.
            self.last_y = np.asarray(res.y, dtype=float).copy()
        return QPResult(
            l=x[:n].copy(),
            dl=x[n : 2 * n].copy(),
            ddl=x[2 * n :].copy(),
            status=status,
            status_val=status_val,
            iterations=int(info.iter),
            solve_ms=1e3 * (time.perf_counter() - t0),
        )


def solve_cold_apollo(
    n: int,
    ds: float,
    l_bounds: tuple[np.ndarray, np.ndarray],
    init_state: tuple[float, float, float],
    limits: PathLimits | None = None,
    weights: tuple[float, float, float, float] = APOLLO_WEIGHTS,
) -> QPResult:
    """Apollo-style baseline: a fresh OSQP setup every call, default settings, sum weights
    1/20/1000/50000, unscaled variables. Same constraints as :class:`PiecewiseJerkPathQP`."""
    t0 = time.perf_counter()
    limits = limits or PathLimits()
    P = hessian(n, ds, *weights)
    A, _ = _structure(n, ds)
    lvec, uvec = row_bounds(*static_row_bounds(n, ds, limits), n, l_bounds, init_state)
    solver = osqp.OSQP()
    solver.setup(P, np.zeros(3 * n), A, lvec, uvec, verbose=False)
    res = solver.solve(raise_error=False)
    x = np.asarray(res.x, dtype=float)
    return QPResult(
        l=x[:n].copy(),
        dl=x[n : 2 * n].copy(),
        ddl=x[2 * n :].copy(),
        status=str(res.info.status),
        status_val=int(res.info.status_val),
        iterations=int(res.info.iter),
        solve_ms=1e3 * (time.perf_counter() - t0),
    )
