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
