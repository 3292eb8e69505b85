"""Procedural worlds: determinism, split partition, valid start/goal, passable path, route obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from floorline.worlds.appearance import AppearanceOptions
from floorline.worlds.errors import WorldError
from floorline.worlds.generator import STYLES, generate_world, passable_grid, path_exists
from floorline.worlds.schema import (
    load_world,
    obstacle_primitives,
    placement_problem,
    primitive_distance,
    save_world,
)
from floorline.worlds.textures import textures_for_split

CASES = [(style, seed, split) for style in STYLES for seed in (0, 1) for split in ("train", "test")]


@pytest.mark.parametrize(("style", "seed", "split"), CASES)
def test_valid_worlds(style, seed, split):
    w = generate_world(style, seed, split)
    assert math.dist(w.start[:2], w.goal) >= 5.0
    assert placement_problem(w, w.start[:2]) is None and placement_problem(w, w.goal) is None
    assert path_exists(w, robot_radius=0.2)
    assert len(w.obstacles) >= 5
    assert any(o.appear_s is not None for o in w.obstacles)
    kinds = {o.shape for o in w.obstacles}
    assert len(kinds) >= 2


@pytest.mark.parametrize(("style", "seed", "split"), CASES[:6])
def test_route_is_obstructed(style, seed, split):
    """Some obstacle stands within 0.6 m of the straight start–goal segment: going straight collides."""
    w = generate_world(style, seed, split)
    a, b = np.array(w.start[:2]), np.array(w.goal)
    line = a[None] + np.linspace(0, 1, 200)[:, None] * (b - a)[None]
    near = [
        p
        for o in w.obstacles
        for p in obstacle_primitives(o, w.base_dir)
        if np.hypot(*(line - np.array(p.pos[:2])).T).min() < 2.0
    ]
    best = min(primitive_distance(p, q) for p in near for q in line)
    assert best < 0.6


def test_same_seed_same_world_and_different_seeds_differ():
    assert generate_world("office", 7, "train") == generate_world("office", 7, "train")
    assert generate_world("office", 7, "train") != generate_world("office", 8, "train")
    assert generate_world("home", 7, "train") != generate_world("home", 7, "test")


@pytest.mark.parametrize("split", ["train", "test"])
def test_split_partition_holds_in_worlds(split):
    floors = set(textures_for_split("floor", split))
    walls = set(textures_for_split("wall", split))
    obs_tex = set(textures_for_split("obstacle", split))
    colors = set(textures_for_split("color", split))
    kinds = set(textures_for_split("object", split))
    any_tex = floors | walls | obs_tex
    for style in STYLES:
        for seed in range(3):
            # without the appearance pass every texture keeps its role ...
            w = generate_world(style, seed, split, appearance=AppearanceOptions.off())
            assert w.floor.texture in floors and w.walls.texture in walls
            for o in w.obstacles:
                kind = o.shape if o.shape != "mesh" else "mesh:" + o.file.split("/")[-1].rsplit("_", 1)[0]
                assert kind in kinds
                assert o.color in colors
                assert o.texture is None or o.texture in obs_tex
            # ... with it (the default), roles mix but every texture stays in the split's pools
            w = generate_world(style, seed, split)
            assert w.floor.texture in any_tex and w.walls.texture in any_tex
            for o in w.obstacles:
                kind = o.shape if o.shape != "mesh" else "mesh:" + o.file.split("/")[-1].rsplit("_", 1)[0]
                assert kind in kinds and o.color in colors and (o.texture is None or o.texture in any_tex)


def test_doors_are_wide_enough_and_rooms_connected():
    """Every room's free space joins the rest: the passable grid (0.2 m disc) is one region
    except for pockets behind furniture; ≥ 90 % of passable cells lie in the largest region."""
    for style in STYLES:
        w = generate_world(style, 2, "train")
        free, ras = passable_grid(w, robot_radius=0.2)
        x0, y0, x1, y1 = w.bounds()
        i, j = np.mgrid[0 : free.shape[0], 0 : free.shape[1]]
        x, y = ras.xy(i, j)
        free &= (x > x0) & (x < x1) & (y > y0) & (y < y1)  # the grid has a margin outside the walls
        lab, _ = ndimage.label(free)
        sizes = np.bincount(lab.ravel())[1:]
        assert sizes.max() >= 0.9 * sizes.sum()


def test_saved_world_is_self_contained(tmp_path):
    # find a seed with meshes in it
    for seed in range(10):
        w = generate_world("home", seed, "train")
        if any(o.shape == "mesh" for o in w.obstacles):
            break
    else:
        pytest.fail("no home world with a mesh in 10 seeds")
    out = save_world(w, tmp_path / "w" / "world.yaml")
    for o in w.obstacles:
        if o.shape == "mesh":
            assert (out.parent / o.file).is_file()
    w2 = load_world(out)
    assert w2 == w


def test_bad_arguments():
    with pytest.raises(WorldError, match="style"):
        generate_world("castle", 0, "train")
    with pytest.raises(WorldError, match="split"):
        generate_world("home", 0, "val")
    with pytest.raises(WorldError, match="seed"):
        generate_world("home", -1, "train")


def test_uniform_helper_handles_rooms_narrower_than_the_margins() -> None:
    import numpy as np

    from floorline.worlds.generator import _u

    rng = np.random.default_rng(0)
    assert _u(rng, 2.0, 1.0) == 1.5  # was ValueError: high - low < 0 (a narrow room in a generated home)
    assert 1.0 <= _u(rng, 1.0, 2.0) <= 2.0
