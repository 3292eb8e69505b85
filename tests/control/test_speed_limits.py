"""The speed policy's regulated floor (Nav2 RPP's ``regulated_linear_scaling_min_speed``), against the
policy's own closed forms."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from floorline.control import SpeedLimits
from floorline.control.errors import ControlError

FLOOR = 0.2


def test_near_an_obstacle_the_floor_replaces_the_creep() -> None:
    base, floored = SpeedLimits(regulated_min_speed_mps=0.0), SpeedLimits(regulated_min_speed_mps=FLOOR)
    # 1 cm above the stop clearance the clearance ramp alone leaves ~1 cm/s
    c = base.stop_clearance_m + 0.01
    ramp = 0.01 / (base.slow_clearance_m - base.stop_clearance_m)
    assert base.speed(0.0, 0.0, c, 5.0) == pytest.approx(base.max_speed_mps * ramp)
    assert floored.speed(0.0, 0.0, c, 5.0) == pytest.approx(FLOOR)


def test_the_floor_never_overrides_a_stop() -> None:
    lim = SpeedLimits(regulated_min_speed_mps=FLOOR)
    assert lim.speed(0.0, 0.0, lim.stop_clearance_m, 5.0) == 0.0  # at the stop clearance
    assert lim.speed(0.0, math.radians(80), 1.0, 5.0) == 0.0  # turning on the spot
    assert lim.speed(0.0, 0.0, 1.0, 0.05) == pytest.approx(lim.goal_gain * 0.05)  # braking to the goal


@given(kappa=st.floats(0.0, 50.0), clear=st.floats(0.0, 2.0), heading=st.floats(-1.2, 1.2),
       dist=st.floats(0.0, 10.0))  # fmt: skip
def test_the_floor_keeps_every_other_bound(kappa, clear, heading, dist) -> None:
    lim = SpeedLimits(regulated_min_speed_mps=FLOOR)
    v = lim.speed(kappa, heading, clear, dist)
    assert 0.0 <= v <= lim.max_speed_mps
    assert v * kappa <= lim.max_yaw_rate_rps + 1e-9  # a bend's yaw-rate bound holds
    assert v <= lim.goal_gain * dist + 1e-12 and v <= math.sqrt(2 * lim.max_decel_mps2 * dist) + 1e-12
    if clear <= lim.stop_clearance_m or abs(heading) >= lim.heading_stop_rad:
        assert v == 0.0
    # the floor only ever raises the speed
    assert v >= SpeedLimits(regulated_min_speed_mps=0.0).speed(kappa, heading, clear, dist) - 1e-12


def test_a_floor_above_top_speed_is_refused() -> None:
    with pytest.raises(ControlError, match="regulated_min_speed_mps"):
        SpeedLimits(regulated_min_speed_mps=0.6)
