"""Helpers for the simulator tests: small hand-made worlds and rigs."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from floorline.rig import CameraMount, LidarMount, RigConfig
from floorline.worlds.schema import Floor, Lighting, Walls, World


def stripes_png(path: Path, bright: int = 230, dark: int = 30) -> str:
    """A 64×64 texture: left half bright, right half dark (one period along the image's u axis)."""
    img = np.full((64, 64, 3), dark, dtype=np.uint8)
    img[:, :32] = bright
    Image.fromarray(img).save(path)
    return str(path)


def grey_png(path: Path, level: int = 128) -> str:
    Image.fromarray(np.full((8, 8, 3), level, dtype=np.uint8)).save(path)
    return str(path)


def make_world(
    *,
    segments=(),
    obstacles=(),
    floor_texture: str,
    wall_texture: str | None = None,
    tile_m: float = 1.0,
    start=(0.0, 0.0, 0.0),
    shadows: bool = False,
) -> World:
    walls = Walls(height=2.0, thickness=0.1, texture=wall_texture or floor_texture, segments=tuple(segments))
    return World(
        name="test",
        walls=walls if segments else None,
        floor=Floor(texture=floor_texture, tile_m=tile_m),
        obstacles=tuple(obstacles),
        lighting=Lighting(direction=(0.3, 0.2, 1.0), ambient=0.6, diffuse=0.5, specular=0.0, shadows=shadows),
        start=start,
        goal=(1.0, 1.0),
    )


def small_rig(
    width: int = 160,
    height: int = 120,
    fx: float = 110.0,
    fy: float = 118.0,
    cx: float = 71.3,
    cy: float = 53.6,
    tilt_deg: float = 20.0,
    cam_height: float = 0.4,
    noise: float = 0.01,
) -> RigConfig:
    cam = CameraMount(
        width=width,
        height=height,
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        height_m=cam_height,
        tilt_rad=math.radians(tilt_deg),
    )
    return RigConfig(camera=cam, lidar=replace(LidarMount(), range_noise_m=noise))


@pytest.fixture(scope="session")
def tex_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("textures")


@pytest.fixture(scope="session")
def simkit():
    """The helpers above, for test modules (tests/ has no packages, so they cannot import conftest)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        stripes_png=stripes_png, grey_png=grey_png, make_world=make_world, small_rig=small_rig
    )
