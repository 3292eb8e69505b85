"""A kinematic unicycle integrated exactly over each control period (arcs, not Euler steps)."""

from __future__ import annotations

import math

import numpy as np

from floorline.control.path import TrackPath


def step(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    x, y, th = pose
    if abs(omega) < 1e-9:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])
    th2 = th + omega * dt
    return np.array(
        [x + v / omega * (math.sin(th2) - math.sin(th)), y - v / omega * (math.cos(th2) - math.cos(th)), th2]
    )


def run(controller, path: TrackPath, start, dt: float = 0.05, t_max: float = 60.0, **kw):
    """Drive until the robot stops at the path end or ``t_max``; returns poses and commands."""
    pose = np.asarray(start, dtype=float)
    poses, cmds = [pose], []
    for _ in range(int(t_max / dt)):
        v, w = controller.command(pose, path, **kw)
        cmds.append((v, w))
        pose = step(pose, v, w, dt)
        poses.append(pose)
        if v == 0.0 and path.s[-1] - path.nearest(pose[:2]).s < 0.05:
            break
    return np.array(poses), np.array(cmds)


def straight_path(length: float = 10.0, n: int = 201) -> TrackPath:
    s = np.linspace(0.0, length, n)
    return TrackPath(s, np.zeros(n), np.zeros(n), np.zeros(n), s)


def arc_path(radius: float = 1.5, sweep: float = 1.8 * math.pi, n: int = 800) -> TrackPath:
    """Counter-clockwise arc around (0, radius), starting at the origin heading +x."""
    phi = np.linspace(0.0, sweep, n)
    return TrackPath(
        radius * np.sin(phi), radius * (1 - np.cos(phi)), phi, np.full(n, 1.0 / radius), radius * phi
    )
