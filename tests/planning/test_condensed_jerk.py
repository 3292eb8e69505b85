# ruff: noqa: E741  (``l`` is the Frenet lateral offset)
"""The condensed piecewise-jerk QP (DAQP): the propagation maps meet the sparse form's continuity
rows, H and f encode the objective term by term, the optimum matches OSQP on the sparse form and
trust-constr, infeasibility is found, and bad input is refused."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import LinearConstraint, minimize

from floorline.planning.condensed_jerk import CondensedJerkPathQP, propagation_maps
from floorline.planning.errors import PlanningInputError
from floorline.planning.local_planner import LocalPlanner, LocalPlannerConfig
from floorline.planning.piecewise_jerk import (
    PRIMAL_INFEASIBLE,
    SOLVED,
    PathLimits,
    PathWeights,
    PiecewiseJerkPathQP,
    _structure,
)
from floorline.planning.reference_line import ReferenceLine

DS = 0.2


def objective(x: np.ndarray, n: int, ds: float, w: PathWeights, l_end: float = 0.0) -> float:
    """Δs · J written out term by term (piecewise_jerk's docstring), independent of any matrix."""
    l, dl, ddl = x[:n], x[n : 2 * n], x[2 * n :]
    j = w.l * np.sum(l**2) + w.dl * np.sum(dl**2) + w.ddl * np.sum(ddl**2)
    j += w.dddl * np.sum((np.diff(ddl) / ds) ** 2)
    j += w.end_l * (l[-1] - l_end) ** 2 + w.end_dl * dl[-1] ** 2 + w.end_ddl * ddl[-1] ** 2
    return ds * j


def state(qp: CondensedJerkPathQP, u: np.ndarray, init: tuple[float, float, float]) -> np.ndarray:
    c0, c1 = qp._affine(init)
    return np.concatenate([c0 + qp._M0 @ u, c1 + qp._M1 @ u, u])


def test_propagation_maps_meet_the_sparse_forms_continuity_rows():
    n = 17
    A, _ = _structure(n, DS)
    qp = CondensedJerkPathQP(n, DS)
    rng = np.random.default_rng(1)
    for _ in range(5):
        init = tuple(rng.uniform(-0.5, 0.5, 3))
        u = rng.normal(size=n)
        u[0] = init[2]
        x = state(qp, u, init)
        r = A @ x
        m_cont = 3 * n + (n - 1)
        np.testing.assert_allclose(r[m_cont : m_cont + 2 * (n - 1)], 0.0, atol=1e-12)
        np.testing.assert_allclose(r[-3:], init, atol=1e-12)
    M0, M1 = propagation_maps(n, DS)
    # constant curvature u: l′ = u·s and l = ½u·s² exactly (a parabola is a piecewise cubic)
    s = DS * np.arange(n)
    np.testing.assert_allclose(M1 @ np.full(n, 0.7), 0.7 * s, atol=1e-12)
    np.testing.assert_allclose(M0 @ np.full(n, 0.7), 0.35 * s**2, atol=1e-12)


def test_hessian_and_linear_term_encode_the_objective():
    n = 12
    w = PathWeights(1.5, 4.0, 10.0, 40.0, end_l=2.0, end_dl=1.0, end_ddl=0.5)
    qp = CondensedJerkPathQP(n, DS, w)
    init, l_end = (0.3, -0.2, 0.1), 0.25
    H, f = qp.objective_terms(init, l_end)
    const = objective(state(qp, np.zeros(n), init), n, DS, w, l_end)
    rng = np.random.default_rng(2)
    for _ in range(5):
        u = rng.normal(size=n)
        assert 0.5 * u @ H @ u + f @ u + const == pytest.approx(
            objective(state(qp, u, init), n, DS, w, l_end), rel=1e-10
        )
    # with the consistency term: the objective plus w_c Σ (l − l_prev)² over the covered stations
    qc = CondensedJerkPathQP(n, DS, w, consistency=1.5)
    l_prev = np.linspace(0.4, -0.2, n)
    l_prev[9:] = np.nan
    H, f = qc.objective_terms(init, l_end, l_prev)
    m = np.isfinite(l_prev)

    def total(u: np.ndarray) -> float:
        x = state(qc, u, init)
        return objective(x, n, DS, w, l_end) + DS * 1.5 * np.sum((x[:n][m] - l_prev[m]) ** 2)

    const = total(np.zeros(n))
    for _ in range(5):
        u = rng.normal(size=n)
        assert 0.5 * u @ H @ u + f @ u + const == pytest.approx(total(u), rel=1e-10)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    start=st.integers(3, 35),
    width=st.integers(2, 10),
    side=st.sampled_from([-1.0, 1.0]),
    depth=st.floats(0.0, 0.6),
    l0=st.floats(-0.3, 0.3),
    dl0=st.floats(-0.3, 0.3),
    w_l=st.floats(0.5, 4.0),
)
def test_optimum_matches_osqp_on_the_sparse_form(start, width, side, depth, l0, dl0, w_l):
    n = 51
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    if side > 0:
        lo[start : start + width] = depth  # an obstacle on the right pushes the path left
    else:
        hi[start : start + width] = -depth
    init = (l0, dl0, 0.0)
    exact = CondensedJerkPathQP(n, DS, PathWeights(l=w_l)).solve((lo, hi), init)
    ref = PiecewiseJerkPathQP(n, DS, PathWeights(l=w_l), max_iter=20000, eps=1e-7).solve((lo, hi), init)
    assume(ref.status_val in (SOLVED, PRIMAL_INFEASIBLE))  # else the reference is inconclusive
    if ref.status_val == SOLVED:
        assert exact.ok
        assert np.max(np.abs(exact.l - ref.l)) < 1e-4
        assert np.max(np.abs(exact.dl - ref.dl)) < 1e-3
    else:  # OSQP proved it infeasible: so must the exact solver find it
        assert exact.status_val == PRIMAL_INFEASIBLE


def test_optimum_matches_trust_constr_with_end_weights():
    n = 14
    w = PathWeights(end_l=1.0, end_dl=0.5)
    lim = PathLimits()
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    lo[5:9] = 0.3
    init, l_end = (-0.4, 0.3, 0.1), 0.1
    res = CondensedJerkPathQP(n, DS, w, lim).solve((lo, hi), init, l_end=l_end)
    assert res.status_val == SOLVED
    # trust-constr on the *sparse* form: 3n variables with the continuity rows as equalities
    A, _ = _structure(n, DS)
    sparse = PiecewiseJerkPathQP(n, DS, w, lim)
    lvec, uvec = sparse.bounds_vectors((lo, hi), init)
    tc = minimize(
        lambda v: objective(v, n, DS, w, l_end),
        np.zeros(3 * n),
        method="trust-constr",
        constraints=[LinearConstraint(A.toarray(), lvec, uvec)],
        options={"gtol": 1e-10, "xtol": 1e-12, "maxiter": 5000},
    )
    np.testing.assert_allclose(np.concatenate([res.l, res.dl, res.ddl]), tc.x, atol=1e-4)


def test_dynamic_w_l_matches_a_fresh_workspace():
    lo, hi = np.full(51, -1.0), np.full(51, 1.0)
    lo[20:26] = 0.4
    qp = CondensedJerkPathQP(51, DS)
    for w_l in (3.0, 1.0, 1.75):
        a = qp.solve((lo, hi), (0.2, 0.0, 0.0), w_l=w_l)
        b = CondensedJerkPathQP(51, DS, PathWeights(l=w_l)).solve((lo, hi), (0.2, 0.0, 0.0))
        np.testing.assert_allclose(a.l, b.l, atol=1e-10)


def test_infeasible_bad_bounds_and_bad_shapes():
    qp = CondensedJerkPathQP(51, DS, limits=PathLimits(dl=0.5, ddl=1.0, dddl=4.0))
    lo, hi = np.full(51, -1.0), np.full(51, 1.0)
    lo[2:] = 0.9  # 0.9 m sideways within 0.4 m: beyond the l″ limit
    res = qp.solve((lo, hi), (0.0, 0.0, 0.0))
    assert res.status_val == PRIMAL_INFEASIBLE and not res.ok and np.all(np.isnan(res.l))
    # OSQP, given all the iterations it wants, agrees
    osqp_res = PiecewiseJerkPathQP(51, DS, limits=qp.limits, max_iter=20000).solve((lo, hi), (0.0, 0.0, 0.0))
    assert not osqp_res.ok
    assert qp.solve((np.full(51, 1.0), np.full(51, -1.0)), (0.0, 0.0, 0.0)).status == "bad bounds"
    nan_lo = np.full(51, -1.0)
    nan_lo[7] = np.nan
    assert qp.solve((nan_lo, hi), (0.0, 0.0, 0.0)).status == "bad bounds"
    assert qp.solve((np.full(51, -1.0), hi), (0.2, 0.0, 0.0)).ok  # solves again after a failure
    with pytest.raises(PlanningInputError, match="length 51"):
        qp.solve((np.zeros(50), np.zeros(50)), (0.0, 0.0, 0.0))
    with pytest.raises(PlanningInputError, match="stations"):
        CondensedJerkPathQP(2, DS)


def test_planner_config_names_its_solver():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [12.0, 0.0]]))
    assert isinstance(LocalPlanner(ref, LocalPlannerConfig()).qp, PiecewiseJerkPathQP)  # the default
    daqp_planner = LocalPlanner(ref, LocalPlannerConfig(qp_solver="daqp", qp_consistency=0.5))
    assert isinstance(daqp_planner.qp, CondensedJerkPathQP) and daqp_planner.qp.consistency == 0.5
    assert isinstance(daqp_planner.qp_relaxed, CondensedJerkPathQP)
    with pytest.raises(PlanningInputError, match="qp_solver"):
        LocalPlannerConfig(qp_solver="cvx")
    with pytest.raises(PlanningInputError, match="qp_consistency"):
        LocalPlannerConfig(qp_solver="daqp", qp_consistency=float("nan"))


def test_consistency_term_encodes_its_objective_and_pulls_towards_the_previous_plan():
    n = 21
    w = PathWeights()
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    lo[6:12] = 0.2
    init = (0.1, 0.0, 0.0)
    free = CondensedJerkPathQP(n, DS, w).solve((lo, hi), init)
    qp = CondensedJerkPathQP(n, DS, w, consistency=2.0)
    l_prev = np.full(n, 0.6)
    l_prev[15:] = np.nan  # the previous plan ends at station 14
    res = qp.solve((lo, hi), init, l_prev=l_prev)
    assert res.ok

    # the optimum of the objective with the term added, written out: no feasible point does better
    def total(x: np.ndarray) -> float:
        m = np.isfinite(l_prev)
        return objective(x, n, DS, w) + DS * 2.0 * np.sum((x[:n][m] - l_prev[m]) ** 2)

    x_res = np.concatenate([res.l, res.dl, res.ddl])
    x_free = np.concatenate([free.l, free.dl, free.ddl])
    assert total(x_res) < total(x_free)
    rng = np.random.default_rng(3)
    for _ in range(20):  # feasible perturbations of the curvature never lower the total
        u = res.ddl + 1e-3 * rng.normal(size=n)
        u[0] = 0.0
        x = state(qp, u, init)
        if np.all(x[:n] >= lo) and np.all(x[:n] <= hi):
            assert total(x) >= total(x_res) - 1e-9
    # towards the previous plan where it exists, not beyond it
    assert np.mean(np.abs(res.l[:15] - 0.6)) < np.mean(np.abs(free.l[:15] - 0.6))
    # a previous plan that covers nothing changes nothing
    none = qp.solve((lo, hi), init, l_prev=np.full(n, np.nan))
    np.testing.assert_allclose(none.l, free.l, atol=1e-9)
    with pytest.raises(PlanningInputError, match="consistency"):
        CondensedJerkPathQP(n, DS, consistency=-1.0)
