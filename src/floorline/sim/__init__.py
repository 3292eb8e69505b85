"""MuJoCo simulator: worlds, offscreen camera and ground-truth floor mask, lidar, kinematic robot.

The only floorline package that imports mujoco. ``from floorline.sim import Simulator, Render``.
"""

from __future__ import annotations

from floorline.sim.simulator import Render, Simulator

__all__ = ["Render", "Simulator"]
