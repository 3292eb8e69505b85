"""Synthetic floor scenes with known geometry, for the segmentation tests.

A scene is a wall above a horizon row and a textured floor below it, with rectangular blocks standing
on the floor. The column-wise free space is known exactly: per column, the floor from the bottom row up
to the lowest block bottom in that column, or to the horizon.
"""

from __future__ import annotations

import numpy as np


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
