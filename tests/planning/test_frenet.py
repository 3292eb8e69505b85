# ruff: noqa: E741  (``l`` is the Frenet lateral offset)
"""Cartesian ↔ Frenet round trips (hypothesis) and the state formulas against finite differences."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.planning.frenet import (
    cartesian_to_frenet,
    frenet_to_cartesian,
    frenet_to_state,
    frenet_to_states,
    state_to_frenet,
    states_to_frenet,
)
from floorline.planning.reference_line import ReferenceLine


def wavy_line(amplitude: float, wavelength: float) -> ReferenceLine:
    x = np.linspace(0.0, 20.0, 41)
    return ReferenceLine.from_waypoints(np.column_stack([x, amplitude * np.sin(2 * np.pi * x / wavelength)]))


LINES = {
    (a, w): wavy_line(a, w) for a in (0.0, 1.0, 2.5) for w in (6.0, 10.0)
}  # built once: hypothesis draws from these


@settings(max_examples=60, deadline=None)
@given(
    key=st.sampled_from(sorted(LINES)),
    u=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20),
    v=st.lists(st.floats(-0.9, 0.9), min_size=20, max_size=20),
)
def test_point_round_trip(key, u, v):
    ref = LINES[key]
    s = np.asarray(u) * ref.length
    kmax = max(float(np.max(np.abs(ref.kappa))), 1e-6)
    band = min(2.0, 0.8 / kmax)  # inside the band where the projection is unique
    l = np.asarray(v[: len(u)]) * band
    xy = frenet_to_cartesian(ref, s, l)
    s2, l2 = cartesian_to_frenet(ref, xy)
    assert np.max(np.abs(s2 - s)) <= 1e-6
    assert np.max(np.abs(l2 - l)) <= 1e-6
    assert np.max(np.abs(frenet_to_cartesian(ref, s2, l2) - xy)) <= 1e-6


def test_projection_is_the_nearest_point():
    ref = LINES[(2.5, 6.0)]
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 20, 300), rng.uniform(-3, 3, 300)])
    s, l = cartesian_to_frenet(ref, pts)
    dense = np.column_stack(ref.interpolate(np.linspace(0, ref.length, 40001))[:2])
    brute = np.min(np.linalg.norm(pts[:, None, :] - dense[None, :, :], axis=2), axis=1)
    inside = (s > 0) & (s < ref.length)
    assert np.all(np.abs(l[inside]) <= brute[inside] + 1e-9)
    assert np.allclose(np.abs(l[inside]), brute[inside], atol=1e-4)


def test_left_is_positive():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [10.0, 0.0]]))
    _, l = cartesian_to_frenet(ref, np.array([[5.0, 1.0], [5.0, -2.0]]))
    assert np.allclose(l, [1.0, -2.0])


@settings(max_examples=60, deadline=None)
@given(
    key=st.sampled_from(sorted(LINES)),
    u=st.floats(0.05, 0.95),
    v=st.floats(-0.8, 0.8),
    dl=st.floats(-1.5, 1.5),
    ddl=st.floats(-1.0, 1.0),
)
def test_state_round_trip(key, u, v, dl, ddl):
    ref = LINES[key]
    kmax = max(float(np.max(np.abs(ref.kappa))), 1e-6)
    s, l = u * ref.length, v * min(2.0, 0.8 / kmax)
    x, y, yaw, kappa = frenet_to_state(ref, s, l, dl, ddl)
    st_ = state_to_frenet(ref, x, y, yaw, kappa)
    assert abs(st_.s - s) <= 1e-6 and abs(st_.l - l) <= 1e-6
    assert abs(st_.dl - dl) <= 1e-6 and abs(st_.ddl - ddl) <= 1e-6


def test_state_formulas_against_a_sampled_curve():
    """l(s) = a sin(b s) around a curved line: heading and curvature of the Cartesian curve, measured
    by finite differences, give back the analytic l′ and l″."""
    ref = LINES[(1.0, 10.0)]
    s = np.linspace(2.0, 18.0, 3201)  # 5 mm steps
    a, b = 0.4, 0.9
    l, dl, ddl = a * np.sin(b * s), a * b * np.cos(b * s), -a * b * b * np.sin(b * s)
    xy = frenet_to_cartesian(ref, s, l)
    d1 = np.gradient(xy, axis=0)
    d2 = np.gradient(d1, axis=0)
    yaw = np.arctan2(d1[:, 1], d1[:, 0])
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
    idx = np.arange(5, len(s) - 5, 7)
    _, l2, dl2, ddl2 = states_to_frenet(ref, xy[idx], yaw[idx], kappa[idx])
    assert np.allclose(l2, l[idx], atol=1e-6)
    assert np.allclose(dl2, dl[idx], atol=2e-5)
    # The finite-difference curvature jumps where the spline's third derivative does (at its knots),
    # so l″ is compared by quantiles: a formula error (e.g. a dropped κ_r′ term, ~1e-2 here) shows.
    err = np.abs(ddl2 - ddl[idx])
    assert np.median(err) < 1e-5 and np.quantile(err, 0.9) < 1e-3
    _, _, yaw3, k3 = frenet_to_states(ref, s[idx], l[idx], dl[idx], ddl[idx])
    assert np.allclose(yaw3, yaw[idx], atol=2e-5)
    kerr = np.abs(k3 - kappa[idx])
    assert np.median(kerr) < 1e-5 and np.quantile(kerr, 0.9) < 1e-3


def test_a_repeated_single_point_projection_is_served_from_the_memo_unchanged():
    """The stack projects the robot's position up to three times a cycle; the memo returns the same
    bits as a fresh projection, and a new point (or a different iteration budget) is projected anew."""
    from floorline.planning import frenet

    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 0.0], [6.0, 2.0]]))
    p = np.array([[2.1, 1.4]])
    first = frenet.project(ref, p)
    calls = []
    real = frenet._project
    try:
        frenet._project = lambda *a: calls.append(a) or real(*a)
        again = frenet.project(ref, p.copy())
        assert calls == []  # served from the memo
        np.testing.assert_array_equal(again, first)
        again[0] = -1.0  # the caller owns its array: the memo is not changed through it
        np.testing.assert_array_equal(frenet.project(ref, p), first)
        other = frenet.project(ref, np.array([[3.0, 0.2]]))
        assert len(calls) == 1
        np.testing.assert_array_equal(other, real(ref, np.array([[3.0, 0.2]]), 40))
        frenet.project(ref, np.array([[3.0, 0.2]]), iterations=np.int64(5))  # a numpy budget too
        assert len(calls) == 2
    finally:
        frenet._project = real
    # a fresh line has its own memo: the same point projects onto it afresh
    ref2 = ReferenceLine.from_waypoints(np.array([[0.0, 1.0], [6.0, 1.0]]))
    np.testing.assert_allclose(ref2.s_of_t(frenet.project(ref2, p)), [2.1], atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 25), st.integers(1, 40))
def test_compiled_newton_equals_the_numpy_iteration_bit_for_bit(seed, n_wp, n_pts):
    """The compiled projection gives the numpy iteration's bits, points near the line, far from it and
    beyond its ends included (the bracket-end and bisection branches)."""
    from floorline.planning import frenet

    rng = np.random.default_rng(seed)
    wp = np.cumsum(rng.uniform(-1.0, 1.0, (n_wp, 2)), axis=0)
    wp = wp[np.concatenate([[True], np.linalg.norm(np.diff(wp, axis=0), axis=1) > 0.05])]
    if len(wp) < 2:
        return
    ref = ReferenceLine.from_waypoints(wp)
    pts = wp[rng.integers(len(wp), size=n_pts)] + rng.normal(0.0, rng.choice([0.05, 0.5, 3.0]), (n_pts, 2))
    _, k = ref.tree.query(pts)
    np.testing.assert_array_equal(
        frenet._project(ref, pts, 40), frenet._newton_numpy(ref, pts, np.asarray(k, dtype=np.int64), 40)
    )
