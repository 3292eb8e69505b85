"""Procedural textures: determinism, seamless tiling, variety, and the train/test partition."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.worlds.errors import WorldError
from floorline.worlds.textures import (
    ALL_TEXTURES,
    FLOOR_TEXTURES,
    OBSTACLE_TEXTURES,
    WALL_TEXTURES,
    texture_image,
    textures_for_split,
)


def test_counts():
    assert len(FLOOR_TEXTURES) >= 8 and len(WALL_TEXTURES) >= 6 and len(OBSTACLE_TEXTURES) >= 4
    assert len(set(ALL_TEXTURES)) == len(ALL_TEXTURES)


@pytest.mark.parametrize("name", ALL_TEXTURES)
def test_deterministic_and_seed_varies(name):
    a = texture_image(name, 64, seed=3)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    from floorline.worlds import textures

    textures._texture_cached.cache_clear()
    assert np.array_equal(a, texture_image(name, 64, seed=3))
    b = texture_image(name, 64, seed=4)
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0  # a new seed changes tint/layout
    assert a.std() > 1.0  # not a flat colour


@pytest.mark.parametrize("name", ALL_TEXTURES)
def test_tiles_seamlessly(name):
    """The jump across the tile edge is no larger than the largest jump between neighbouring
    columns (rows) inside the image: the edge looks like any pattern boundary, not a seam."""
    img = texture_image(name, 128, seed=1).astype(float)
    col_jumps = np.abs(np.diff(img, axis=1)).mean(axis=(0, 2))
    row_jumps = np.abs(np.diff(img, axis=0)).mean(axis=(1, 2))
    assert np.abs(img[:, 0] - img[:, -1]).mean() <= col_jumps.max() + 0.5
    assert np.abs(img[0] - img[-1]).mean() <= row_jumps.max() + 0.5


def test_textures_differ_from_each_other():
    means = np.array([texture_image(n, 64).reshape(-1, 3).mean(0) for n in FLOOR_TEXTURES])
    d = np.linalg.norm(means[:, None] - means[None], axis=2) + np.eye(len(means)) * 1e9
    imgs = [texture_image(n, 64).astype(float) for n in FLOOR_TEXTURES]
    for i in range(len(imgs)):
        for j in range(i + 1, len(imgs)):
            assert d[i, j] > 3 or np.abs(imgs[i] - imgs[j]).mean() > 10


@pytest.mark.parametrize("kind", ["floor", "wall", "obstacle", "color", "object"])
def test_split_partition_is_disjoint_and_nonempty(kind):
    train = set(textures_for_split(kind, "train"))
    test = set(textures_for_split(kind, "test"))
    assert train and test and not (train & test)
    if kind in ("floor", "wall", "obstacle"):
        assert train | test == set(
            {"floor": FLOOR_TEXTURES, "wall": WALL_TEXTURES, "obstacle": OBSTACLE_TEXTURES}[kind]
        )


def test_bad_names():
    with pytest.raises(WorldError, match="unknown builtin texture"):
        texture_image("velvet")
    with pytest.raises(WorldError, match="split"):
        textures_for_split("floor", "val")
