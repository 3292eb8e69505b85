"""MuJoCo simulator: worlds, offscreen camera and ground-truth floor mask, lidar, kinematic robot.

The only floorline package that imports mujoco. ``from floorline.sim import Simulator, Render``.
"""

from __future__ import annotations

import os

# Offscreen rendering must be chosen before mujoco is imported. Without a choice MuJoCo tries GLFW,
# which needs a display and aborts the process on a headless machine; OSMesa works everywhere (set
# MUJOCO_GL=egl on a machine with a GPU).
if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "osmesa"
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from floorline.sim.simulator import Render, Simulator

__all__ = ["Render", "Simulator"]
