"""An episode is a function of its world, mode and seed: the same run twice gives the same bits.

Until round 15 it was not. The costmap's distance field came from OpenCV, whose square root differs
by one float32 ulp with the buffers' alignment; that ulp changed the robot's speed and, in an
obstacle field, the episode's outcome (a train field arrived in 44 s in one run and timed out after
79 replans in another). A second run in the same process, with other allocations between, is what
moved the buffers.
"""

from __future__ import annotations

import numpy as np
import pytest

from floorline.navigation.episode import run_world
from floorline.perception.modes import make_perception
from floorline.rig import RigConfig
from floorline.worlds.generator import generate_world


@pytest.mark.slow
def test_the_same_oracle_episode_twice_drives_the_same_trajectory() -> None:
    world, rig = generate_world("field", 10960, "train"), RigConfig()

    def once():
        return run_world(
            world, rig, "oracle", max_time_s=6.0, seed=10960, perception=make_perception("oracle", rig)
        )

    first = once()
    ballast = [np.empty(int(n), dtype=np.uint8) for n in np.random.default_rng(1).integers(1, 5000, 300)]
    second = once()
    del ballast
    assert first.traj_t.shape == second.traj_t.shape
    np.testing.assert_array_equal(first.trajectory, second.trajectory)
    assert [(e.t, e.kind, e.detail) for e in first.events] == [(e.t, e.kind, e.detail) for e in second.events]
