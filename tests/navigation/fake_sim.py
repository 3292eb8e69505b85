"""A simulator without MuJoCo for the navigation stack's tests: a disc robot among wall segments
and round obstacles, a 2D lidar by sphere tracing, exact unicycle motion.

It satisfies ``floorline.navigation.episode.SimulatorLike``; ``render`` returns None (no camera), so
camera modes see dropped frames and tests feed the stack through lidar or scripted perception.
"""

from __future__ import annotations

import math

import numpy as np

from floorline.rig import RigConfig
from floorline.worlds.schema import World, world_from_dict


def box_world(name: str, w: float, h: float, start, goal, inner: list | None = None) -> World:
    """A rectangular room (walls in the floor plan) with optional inner wall segments."""
    segs = [[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]] + (inner or [])
    return world_from_dict(
        {
            "name": name,
            "walls": {"height": 1.5, "thickness": 0.1, "texture": "plaster", "segments": segs},
            "floor": {"texture": "wood", "tile_m": 1.0},
            "start": list(start),
            "goal": list(goal),
        }
    )


class FakeSim:
    """Walls (segments, 0.1 m thick) from ``world`` plus discs ``(x, y, r)`` the floor plan lacks."""

    def __init__(self, world: World, rig: RigConfig, discs=(), thickness: float = 0.1) -> None:
        self.world = world
        self.rig = rig
        self.segs = np.asarray(world.walls.segments, dtype=float).reshape(-1, 4)
        self.half = thickness / 2
        self.discs = np.asarray(discs, dtype=float).reshape(-1, 3)
        self._pose = np.asarray(world.start, dtype=float).copy()
        self._pose[2] = math.radians(world.start[2]) if abs(world.start[2]) > 2 * math.pi else world.start[2]
        self.steps = 0

    # --- geometry -------------------------------------------------------------------------------
    def clearance_many(self, xy, include_hidden: bool = False) -> np.ndarray:
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        a, b = self.segs[:, :2], self.segs[:, 2:]
        ab = b - a
        t = np.clip(np.einsum("nkd,kd->nk", p[:, None, :] - a[None], ab) / np.sum(ab * ab, axis=1), 0, 1)
        closest = a[None] + t[..., None] * ab[None]
        d = np.min(np.linalg.norm(p[:, None, :] - closest, axis=2), axis=1) - self.half
        if len(self.discs):
            dd = np.linalg.norm(p[:, None, :] - self.discs[None, :, :2], axis=2) - self.discs[None, :, 2]
            d = np.minimum(d, dd.min(axis=1))
        return np.maximum(d, 0.0)

    def clearance(self, xy=None) -> float:
        p = self._pose[:2] if xy is None else np.asarray(xy, dtype=float)
        return float(self.clearance_many(p[None])[0])

    def in_collision(self) -> bool:
        return self.clearance() < self.rig.robot.radius_m

    # --- robot ----------------------------------------------------------------------------------
    def reset(self, pose=None) -> None:
        if pose is not None:
            self._pose = np.asarray(pose, dtype=float).copy()

    def pose(self) -> np.ndarray:
        return self._pose.copy()

    def step(self, v: float, omega: float, dt: float) -> bool:
        self.steps += 1
        x, y, th = self._pose
        n = 4
        for _ in range(n):
            h = dt / n
            if abs(omega) < 1e-9:
                nx, ny = x + v * h * math.cos(th), y + v * h * math.sin(th)
            else:
                nx = x + v / omega * (math.sin(th + omega * h) - math.sin(th))
                ny = y - v / omega * (math.cos(th + omega * h) - math.cos(th))
            nth = th + omega * h
            if self.clearance(np.array([nx, ny])) < self.rig.robot.radius_m:
                self._pose = np.array([x, y, th])
                return True
            x, y, th = nx, ny, nth
        self._pose = np.array([x, y, math.atan2(math.sin(th), math.cos(th))])
        return False

    # --- sensors --------------------------------------------------------------------------------
    def scan(self) -> np.ndarray:
        lid = self.rig.lidar
        ang = lid.angles() + self._pose[2]
        origin = self._pose[:2] + lid.forward_m * np.array([math.cos(self._pose[2]), math.sin(self._pose[2])])
        dirs = np.column_stack([np.cos(ang), np.sin(ang)])
        r = np.zeros(len(ang))
        for _ in range(60):  # sphere tracing: exact for the distance field, converges geometrically
            d = self.clearance_many(origin + r[:, None] * dirs)
            r = r + d
        hit = self.clearance_many(origin + r[:, None] * dirs) < 1e-3
        out = np.where(hit & (r <= lid.range_max_m), r, np.inf)
        return out.astype(np.float32)

    def render(self, floor: bool = True):
        return None
