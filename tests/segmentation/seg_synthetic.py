"""Synthetic floor scenes with known geometry, for the segmentation tests.

A scene is a wall above a horizon row and a textured floor below it, with rectangular blocks standing
on the floor. The column-wise free space is known exactly: per column, the floor from the bottom row up
to the lowest block bottom in that column, or to the horizon.
"""

from __future__ import annotations

import math

import numpy as np

from floorline.geometry.camera import PinholeCamera, project_world
from floorline.geometry.transforms import T_base_optical
from floorline.segmentation.poles import FloorGeometry


def scene(
    rng: np.random.Generator,
    width: int = 64,
    height: int = 48,
    floor_rgb: tuple[int, int, int] = (170, 120, 70),
    wall_rgb: tuple[int, int, int] = (70, 110, 180),
    n_blocks: int = 2,
    texture: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One H×W×3 uint8 image and its exact column-wise free-space mask (H×W uint8 0/1)."""
    horizon = int(rng.integers(height // 5, height // 3))
    rows = np.arange(height)[:, None]
    cols = np.arange(width)[None, :]
    image = np.empty((height, width, 3), np.float64)
    image[:] = wall_rgb
    # floor texture: a checker of two shades plus noise, all inside the reference histogram's spread
    checker = (((rows // 4) + (cols // 4)) % 2) * 2 - 1
    floor = np.asarray(floor_rgb, np.float64) + texture * 0.5 * checker[..., None]
    floor = floor + rng.normal(0.0, texture * 0.25, size=(height, width, 3))
    image = np.where(rows[..., None] >= horizon, floor, image)
    boundary = np.full(width, horizon)  # lowest non-floor row + 1 per column
    for _ in range(n_blocks):
        bw = int(rng.integers(width // 8, width // 4))
        c0 = int(rng.integers(0, width - bw))
        bottom = int(rng.integers(horizon + 4, int(height * 0.7)))
        top = int(rng.integers(max(bottom - height // 3, 0), bottom - 2))
        colour = rng.integers(0, 256, size=3)
        # a block is far from the floor's colour so the classic detector can tell it apart
        colour = np.where(np.abs(colour - np.asarray(floor_rgb)) < 60, 255 - colour, colour)
        image[top:bottom, c0 : c0 + bw] = colour
        boundary[c0 : c0 + bw] = np.maximum(boundary[c0 : c0 + bw], bottom)
    mask = (rows >= boundary[None, :]).astype(np.uint8)
    return np.clip(image, 0, 255).astype(np.uint8), mask


WORLD_COLOURS = [
    ((170, 120, 70), (70, 110, 180)),
    ((150, 150, 150), (200, 190, 120)),
    ((90, 140, 90), (180, 90, 90)),
    ((120, 100, 160), (220, 220, 210)),
]


def small_rig(width: int = 64, height: int = 48):
    """The default rig with a small camera (same field of view)."""
    from dataclasses import replace

    from floorline.rig import RigConfig

    rig = RigConfig()
    s = width / rig.camera.width
    cam = replace(
        rig.camera,
        width=width,
        height=height,
        fx=rig.camera.fx * s,
        fy=rig.camera.fy * s,
        cx=(width - 1) / 2,
        cy=(height - 1) / 2,
    )
    return replace(rig, camera=cam)


def write_dataset(
    path,
    worlds: tuple[tuple[str, str], ...] = (("a", "train"), ("b", "train"), ("c", "train"), ("d", "test")),
    frames_per_world: int = 4,
    size: tuple[int, int] = (64, 48),
    seed: int = 0,
    ignore_cols: int = 3,
):
    """A dataset folder of synthetic scenes through ``DatasetWriter``.

    Weak labels are the exact free space with the outermost ``ignore_cols`` columns on each side
    marked 255 (as outside a lidar's field of view); ``gt`` is the exact free space.
    """
    from floorline.dataset import DatasetWriter, Frame

    rng = np.random.default_rng(seed)
    rig = small_rig(*size)
    with DatasetWriter(path, rig, {"source": "synthetic test scenes"}) as writer:
        for k, (world, split) in enumerate(worlds):
            floor_rgb, wall_rgb = WORLD_COLOURS[k % len(WORLD_COLOURS)]
            for i in range(frames_per_world):
                image, gt = scene(rng, *size, floor_rgb=floor_rgb, wall_rgb=wall_rgb)
                label = gt.copy()
                if ignore_cols:
                    label[:, :ignore_cols] = 255
                    label[:, -ignore_cols:] = 255
                writer.add(
                    Frame(
                        image=image,
                        label=label,
                        scan=np.full(16, np.inf, np.float32),
                        world=world,
                        pose=(float(i), 0.0, 0.0),
                        stamp=0.1 * i,
                        split=split,
                        gt=gt,
                    )
                )
    return path


# --- the training camera over a flat floor, for the pasted-object tests (poles, overhangs) --------

W, H = 320, 240
CAM = PinholeCamera.from_fov(W, H, math.radians(80.0))
HEIGHT, TILT = 0.4, math.radians(20.0)
GEOM = FloorGeometry(CAM, HEIGHT, TILT)
T_BO = T_base_optical(HEIGHT, TILT)


def project_base(points_base: np.ndarray) -> np.ndarray:
    """Pixels of base_link points (x forward, y left, z up), by the geometry module's own transform."""
    uv, ok = project_world(CAM, T_BO, points_base)
    assert ok.all()
    return uv


def floor_frame() -> tuple[np.ndarray, np.ndarray]:
    """A grey W×H frame whose floor is drivable below the horizon and non-drivable above it."""
    horizon = math.ceil(CAM.cy - CAM.fy * math.tan(TILT))
    image = np.full((H, W, 3), 0.5, np.float32)
    label = np.zeros((H, W), np.uint8)
    label[horizon + 1 :] = 1
    return image, label
