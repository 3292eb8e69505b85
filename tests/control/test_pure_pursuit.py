"""Pure pursuit in a kinematic unicycle simulation."""

from __future__ import annotations

import numpy as np
import pytest
from control_sim import arc_path, run, straight_path

from floorline.control import PurePursuit, PurePursuitConfig
from floorline.errors import InputError


@pytest.mark.parametrize("start", [(0.0, 0.5, 0.0), (0.0, -0.4, 0.6)])
def test_converges_onto_straight_path(start):
    path = straight_path()
    ctl = PurePursuit()
    poses, cmds = run(ctl, path, start)
    assert abs(path.nearest(poses[-1][:2]).lateral) < 0.02
    assert poses[-1][0] > 9.5
    lim = ctl.config.limits
    assert np.all((cmds[:, 0] >= 0) & (cmds[:, 0] <= lim.max_speed_mps + 1e-12))
    assert np.all(np.abs(cmds[:, 1]) <= lim.max_yaw_rate_rps + 1e-12)


@pytest.mark.parametrize(("radius", "offset"), [(1.5, 0.3), (3.0, -0.4)])
def test_converges_onto_circle(radius, offset):
    path = arc_path(radius)
    poses, cmds = run(PurePursuit(), path, (0.0, offset, 0.0))
    last_half = poses[len(poses) // 2 :]
    assert max(abs(path.nearest(p[:2]).lateral) for p in last_half) < 0.02
    assert np.all(cmds[:, 0] ** 2 / radius <= 0.5 + 1e-9)


def test_bad_config():
    with pytest.raises(InputError):
        PurePursuitConfig(lookahead_min_m=2.0, lookahead_max_m=1.0)
