"""Reference line: arc length, heading and curvature against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.planning.errors import PlanningInputError
from floorline.planning.reference_line import ReferenceLine


def circle_waypoints(radius: float, arc: float, n: int) -> np.ndarray:
    a = np.linspace(0.0, arc, n)
    return np.column_stack([radius * np.sin(a), radius * (1.0 - np.cos(a))])


def test_circle_length_heading_curvature():
    ref = ReferenceLine.from_waypoints(circle_waypoints(3.0, np.pi, 60), ds=0.05)
    assert ref.length == pytest.approx(3.0 * np.pi, rel=2e-4)
    mid = (ref.s > 1.0) & (ref.s < ref.length - 1.0)  # natural end conditions bend the ends
    assert np.allclose(ref.kappa[mid], 1.0 / 3.0, atol=2e-3)
    # On a circle starting at the origin heading +x, the heading equals s / R.
    assert np.allclose(ref.theta[mid], ref.s[mid] / 3.0, atol=2e-3)
    assert np.allclose(np.diff(ref.s), ref.s[1] - ref.s[0])


def test_samples_are_spaced_by_arc_length():
    xy = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, -1.0], [7.0, 0.5], [9.0, 3.0]])
    ref = ReferenceLine.from_waypoints(xy, ds=0.05)
    # Densely resampled chord sum over each sample step equals the step in s.
    s_fine = np.linspace(0.0, ref.length, 20001)
    x, y, _, _ = ref.interpolate(s_fine)
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    assert np.max(np.abs(chord - s_fine)) < 1e-4
    x0, y0, th0, k0 = ref.interpolate(ref.s)
    assert np.allclose(x0, ref.x) and np.allclose(y0, ref.y)
    assert np.allclose(th0, ref.theta) and np.allclose(k0, ref.kappa)
    assert np.allclose(ref.xy[[0, -1]], xy[[0, -1]])


def test_curvature_matches_finite_differences_of_heading():
    xy = np.column_stack([np.linspace(0, 12, 13), np.sin(np.linspace(0, 12, 13) / 2.0)])
    ref = ReferenceLine.from_waypoints(xy, ds=0.01)
    dtheta = np.gradient(np.unwrap(ref.theta), ref.s)
    assert np.allclose(dtheta[2:-2], ref.kappa[2:-2], atol=2e-3)
    # dκ/ds of a cubic spline jumps at its knots: compare away from them, by quantile.
    dk = np.gradient(ref.kappa, ref.s)
    err = np.abs(dk - ref.dkappa)[2:-2]
    assert np.median(err) < 1e-3 * np.abs(ref.dkappa).max() + 1e-6


def test_straight_line_and_extension():
    ref = ReferenceLine.from_waypoints(np.array([[0.0, 0.0], [3.0, 4.0]]))
    assert ref.length == pytest.approx(5.0)
    assert np.allclose(ref.kappa, 0.0, atol=1e-12)
    x, y, th, k = ref.interpolate(np.array([-1.0, 6.0]))
    assert np.allclose(x, [-0.6, 3.6]) and np.allclose(y, [-0.8, 4.8])
    assert np.allclose(th, np.arctan2(4, 3)) and np.allclose(k, 0.0)


def test_duplicate_waypoints_are_dropped():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.5]])
    ref = ReferenceLine.from_waypoints(xy)
    assert np.all(np.isfinite(ref.kappa))


@pytest.mark.parametrize(
    "xy", [np.zeros((1, 2)), np.zeros((3, 3)), np.array([[0.0, 0.0], [np.nan, 1.0]]), np.zeros((4, 2))]
)
def test_bad_waypoints_raise(xy):
    with pytest.raises(PlanningInputError):
        ReferenceLine.from_waypoints(xy)
