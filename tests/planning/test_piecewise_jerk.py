# ruff: noqa: E741  (``l`` is the Frenet lateral offset)
"""Piecewise-jerk QP: P encodes the objective (upper triangle only), the optimum against a dense KKT
solve on the active set and against trust-constr, bounds and continuity rows, updates and dynamic w_l."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import qr
from scipy.optimize import LinearConstraint, minimize

from floorline.planning.condensed_jerk import CondensedJerkPathQP
from floorline.planning.piecewise_jerk import (
    SOLVED,
    PathLimits,
    PathWeights,
    PiecewiseJerkPathQP,
    hessian,
    solve_cold_apollo,
)

N, DS = 14, 0.2


def objective(x: np.ndarray, n: int, ds: float, w: PathWeights, l_end: float = 0.0) -> float:
    """Δs · J written out term by term (module docstring), independent of the matrix assembly."""
    l, dl, ddl = x[:n], x[n : 2 * n], x[2 * n :]
    j = w.l * np.sum(l**2) + w.dl * np.sum(dl**2) + w.ddl * np.sum(ddl**2)
    j += w.dddl * np.sum((np.diff(ddl) / ds) ** 2)
    j += w.end_l * (l[-1] - l_end) ** 2 + w.end_dl * dl[-1] ** 2 + w.end_ddl * ddl[-1] ** 2
    return ds * j


def obstacle_bounds(n: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    lo[5:9] = 0.3  # an obstacle on the right pushes the path left
    return lo, hi


def test_p_is_upper_triangular_and_encodes_the_objective():
    w = PathWeights(1.0, 4.0, 10.0, 40.0, end_l=2.0, end_dl=1.0, end_ddl=0.5)
    qp = PiecewiseJerkPathQP(N, DS, w)
    P = qp.P
    assert sp.tril(P, k=-1).nnz == 0
    assert sp.triu(P, k=1).nnz == N - 1  # the jerk cross terms
    full = (P + P.T - sp.diags(P.diagonal())).toarray()
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=3 * N)
        assert 0.5 * x @ full @ x == pytest.approx(objective(x, N, DS, w), rel=1e-12)
    # What OSQP would see from a lower-only P: the diagonal alone, the cross terms lost.
    lower_only = sp.tril(P.T).tocsc()
    x = rng.normal(size=3 * N)
    seen = sp.triu(lower_only).toarray()
    seen = seen + seen.T - np.diag(seen.diagonal())
    assert 0.5 * x @ seen @ x != pytest.approx(objective(x, N, DS, w), rel=1e-3)


def kkt_solution(qp: PiecewiseJerkPathQP, lvec, uvec, y, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense KKT solve with the active set read from OSQP's duals (y<0: lower, y>0: upper)."""
    A = qp.A.toarray()
    P = qp.P
    H = (P + P.T - sp.diags(P.diagonal())).toarray()
    tol = 1e-7
    eq = lvec == uvec
    act_lo = (y < -tol) | eq
    act_hi = (y > tol) & ~eq
    act = act_lo | act_hi
    b = np.where(act_lo, lvec, uvec)[act]
    Aa = A[act]
    # Drop linearly dependent active rows (a box row at station 0 duplicates an initial-state row).
    _, r, piv = qr(Aa.T, pivoting=True, mode="economic")
    rank = int(np.sum(np.abs(np.diag(r)) > 1e-10))
    keep = np.sort(piv[:rank])
    Aa, b = Aa[keep], b[keep]
    k = len(b)
    M = np.block([[H, Aa.T], [Aa, np.zeros((k, k))]])
    sol = np.linalg.solve(M, np.concatenate([-q, b]))
    x, lam = sol[: H.shape[0]], sol[H.shape[0] :]
    return x, A, lam


@pytest.mark.parametrize("init", [(0.0, 0.0, 0.0), (-0.4, 0.3, 0.1), (0.5, -0.5, -0.2)])
def test_optimum_matches_dense_kkt_and_trust_constr(init):
    w = PathWeights(end_l=1.0)
    qp = PiecewiseJerkPathQP(N, DS, w)
    bounds = obstacle_bounds(N)
    res = qp.solve(bounds, init, l_end=0.1)
    assert res.status_val == SOLVED
    x = np.concatenate([res.l, res.dl, res.ddl])
    lvec, uvec = qp.bounds_vectors(bounds, init)
    q = qp.linear_term(0.1)
    y = np.asarray(qp.last_y, dtype=float)
    x_kkt, A, _ = kkt_solution(qp, lvec, uvec, y, q)
    # The KKT point is the optimum only if it is feasible (then, with a convex objective and the
    # duals' signs from OSQP, it is optimal): check feasibility independently.
    z = A @ x_kkt
    assert np.all(z >= lvec - 1e-8) and np.all(z <= uvec + 1e-8)
    assert np.max(np.abs(x - x_kkt)) < 1e-4
    # A second solver from a different family (interior point / trust region), cold from zero.
    H = (qp.P + qp.P.T - sp.diags(qp.P.diagonal())).toarray()
    tc = minimize(
        lambda v: 0.5 * v @ H @ v + q @ v,
        np.zeros(3 * N),
        jac=lambda v: H @ v + q,
        hess=lambda v: H,
        constraints=[LinearConstraint(A, lvec, uvec)],
        method="trust-constr",
        options={"gtol": 1e-9, "xtol": 1e-12, "maxiter": 3000},
    )
    assert np.max(np.abs(tc.x - x)) < 1e-4


@pytest.mark.parametrize("init", [(0.0, 0.0, 0.0), (0.1, 0.2, 0.3)])
@pytest.mark.parametrize(("solver", "tol"), [(PiecewiseJerkPathQP, 1e-6), (CondensedJerkPathQP, 1e-7)])
def test_bounds_limits_and_continuity_are_met(solver, tol, init):
    """Both solvers of the same problem: OSQP on the sparse form, DAQP on the condensed one."""
    lim = PathLimits(dl=1.0, ddl=1.5, dddl=6.0)
    qp = solver(51, DS, PathWeights(), lim)
    lo, hi = np.full(51, -0.8), np.full(51, 0.8)
    lo[10:20] = 0.2
    hi[30:36] = -0.3
    res = qp.solve((lo, hi), init)
    assert res.status_val == SOLVED
    l, dl, ddl = res.l, res.dl, res.ddl
    assert np.all(l >= lo - tol) and np.all(l <= hi + tol)
    assert np.all(np.abs(dl) <= lim.dl + tol) and np.all(np.abs(ddl) <= lim.ddl + tol)
    assert np.all(np.abs(np.diff(ddl)) <= lim.dddl * DS + tol)
    assert np.allclose(dl[1:] - dl[:-1] - 0.5 * DS * (ddl[:-1] + ddl[1:]), 0.0, atol=tol)
    r = l[1:] - l[:-1] - DS * dl[:-1] - DS**2 / 3 * ddl[:-1] - DS**2 / 6 * ddl[1:]
    assert np.allclose(r, 0.0, atol=tol)
    assert (l[0], dl[0], ddl[0]) == pytest.approx(init, abs=tol)


def test_reused_workspace_matches_fresh_setup_and_dynamic_w_l():
    rng = np.random.default_rng(5)
    qp = PiecewiseJerkPathQP(51, DS)
    for w_l in (1.0, 3.0, 1.75):
        lo, hi = np.full(51, -1.0), np.full(51, 1.0)
        a = rng.integers(5, 40)
        lo[a : a + 6] = rng.uniform(0.0, 0.5)
        init = (rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), 0.0)
        warm = qp.solve((lo, hi), init, w_l=w_l)
        fresh = PiecewiseJerkPathQP(51, DS, PathWeights(l=w_l)).solve((lo, hi), init)
        assert warm.status_val == SOLVED and fresh.status_val == SOLVED
        assert np.max(np.abs(warm.l - fresh.l)) < 1e-5
    # A larger w_l pulls the path closer to the reference.
    init = (0.6, 0.0, 0.0)
    free = (np.full(51, -1.0), np.full(51, 1.0))
    soft = qp.solve(free, init, w_l=1.0)
    stiff = qp.solve(free, init, w_l=4.0)
    assert np.sum(stiff.l**2) < np.sum(soft.l**2)


def test_infeasible_and_bad_bounds_do_not_raise():
    qp = PiecewiseJerkPathQP(51, DS, limits=PathLimits(dl=0.5, ddl=1.0, dddl=4.0))
    lo, hi = np.full(51, -1.0), np.full(51, 1.0)
    lo[2:] = 0.9  # 0.9 m sideways within 0.4 m: beyond the l″ limit
    res = qp.solve((lo, hi), (0.0, 0.0, 0.0))
    assert res.status_val != SOLVED and not res.ok
    bad = qp.solve((np.full(51, 1.0), np.full(51, -1.0)), (0.0, 0.0, 0.0))
    assert bad.status == "bad bounds"
    ok = qp.solve((np.full(51, -1.0), np.full(51, 1.0)), (0.2, 0.0, 0.0))
    assert ok.ok  # the workspace recovers after an infeasible cycle


def test_cold_apollo_baseline_runs_and_is_less_converged():
    lo, hi = np.full(51, -1.0), np.full(51, 1.0)
    lo[10:20] = 0.3
    cold = solve_cold_apollo(51, DS, (lo, hi), (0.0, 0.0, 0.0))
    assert cold.status_val in (1, 2, 7)
    assert cold.iterations > PiecewiseJerkPathQP(51, DS).solve((lo, hi), (0.0, 0.0, 0.0)).iterations
    assert hessian(51, DS, 1.0, 20.0, 1000.0, 50000.0).nnz == 3 * 51 + 50
