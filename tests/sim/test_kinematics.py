from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.sim.kinematics import arc_step, clip_command

finite = st.floats(-3.0, 3.0, allow_nan=False)


def test_quarter_circle_closed_form():
    # v = 1, ω = 1: radius 1; a quarter turn from the origin facing +x ends at (1, 1) facing +y.
    p = arc_step((0.0, 0.0, 0.0), 1.0, 1.0, math.pi / 2)
    np.testing.assert_allclose(p, [1.0, 1.0, math.pi / 2], atol=1e-12)


def test_full_circle_returns_to_start():
    p = arc_step((2.0, -1.0, 0.7), 0.5, -0.25, 2 * math.pi / 0.25)
    np.testing.assert_allclose(p[:2], [2.0, -1.0], atol=1e-9)
    assert abs(math.remainder(p[2] - 0.7, 2 * math.pi)) < 1e-9


def test_straight_line_and_turn_in_place():
    np.testing.assert_allclose(
        arc_step((1.0, 2.0, math.pi / 2), 0.5, 0.0, 2.0), [1.0, 3.0, math.pi / 2], atol=1e-12
    )
    np.testing.assert_allclose(arc_step((1.0, 2.0, 0.0), 0.0, 1.0, 1.0), [1.0, 2.0, 1.0], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    finite,
    finite,
    st.floats(-math.pi, math.pi),
    st.floats(-1, 1),
    st.floats(-2, 2),
    st.floats(0, 3),
    st.floats(0, 3),
)
def test_arc_composes(x, y, th, v, w, t1, t2):
    a = arc_step(arc_step((x, y, th), v, w, t1), v, w, t2)
    b = arc_step((x, y, th), v, w, t1 + t2)
    np.testing.assert_allclose(a[:2], b[:2], atol=1e-9)
    assert abs(math.remainder(a[2] - b[2], 2 * math.pi)) < 1e-9


@given(st.floats(-1, 1), st.floats(1e-13, 1e-7), st.floats(0, 2))
def test_small_omega_continuous_with_straight_line(v, w, dt):
    np.testing.assert_allclose(
        arc_step((0, 0, 0.3), v, w, dt)[:2], arc_step((0, 0, 0.3), v, 0.0, dt)[:2], atol=1e-7
    )


def test_clip_command():
    assert clip_command(2.0, -5.0, 0.5, 1.5) == (0.5, -1.5)
    assert clip_command(-0.2, 0.1, 0.5, 1.5) == (-0.2, 0.1)
