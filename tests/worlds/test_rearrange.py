"""Site re-arrangement: same building and look, clutter moved and partly re-drawn."""

from __future__ import annotations

import math

import pytest

from floorline.worlds.errors import WorldError
from floorline.worlds.generator import STYLES, generate_world, path_exists
from floorline.worlds.rearrange import infer_split, rearrange_clutter
from floorline.worlds.schema import load_world, placement_problem, save_world
from floorline.worlds.textures import textures_for_split


def _kind(o) -> str:
    return o.shape if o.shape != "mesh" else "mesh:" + o.file.split("/")[-1].rsplit("_", 1)[0]


@pytest.mark.parametrize(("style", "split"), [(s, sp) for s in STYLES for sp in ("train", "test")])
def test_building_kept_clutter_moved_and_redrawn(style, split):
    w = generate_world(style, 5, split)
    r = rearrange_clutter(w, seed=3, redraw_fraction=0.5)
    # the building and its look: identical
    assert r.walls == w.walls and r.floor == w.floor and r.lighting == w.lighting
    assert r.prior_map == w.prior_map and r.decals == w.decals and r.texture_seed == w.texture_seed
    assert r.start == w.start and r.goal == w.goal
    # the clutter: (nearly) all of it still there, most of it elsewhere
    assert len(r.obstacles) >= 0.95 * len(w.obstacles)
    moved = sum(
        math.dist(a.pose[:2], b.pose[:2]) > 0.5 for a, b in zip(w.obstacles, r.obstacles, strict=False)
    )
    assert moved >= 0.7 * len(w.obstacles)
    # part of it re-drawn, from the same split's pools
    changed = sum(
        (_kind(a), a.color) != (_kind(b), b.color) for a, b in zip(w.obstacles, r.obstacles, strict=False)
    )
    assert 0.3 * len(w.obstacles) <= changed <= 0.6 * len(w.obstacles) + 1
    kinds, colors = set(textures_for_split("object", split)), set(textures_for_split("color", split))
    texs = {t for role in ("floor", "wall", "obstacle") for t in textures_for_split(role, split)}
    for o in r.obstacles:
        assert _kind(o) in kinds and o.color in colors and (o.texture is None or o.texture in texs)
    # still reachable for a 0.5 m wide robot, start and goal uncovered
    assert path_exists(r, robot_radius=0.25)
    for xy in (r.start[:2], r.goal):
        assert placement_problem(r, xy, 0.25) is None


def test_redraw_fraction_bounds_and_determinism():
    w = generate_world("office", 2, "train")
    a = rearrange_clutter(w, 7)
    assert a == rearrange_clutter(w, 7)
    assert a != rearrange_clutter(w, 8)
    none = rearrange_clutter(w, 7, redraw_fraction=0.0)
    assert [(_kind(o), o.color, o.texture) for o in none.obstacles] == [
        (_kind(o), o.color, o.texture) for o in w.obstacles
    ]
    every = rearrange_clutter(w, 7, redraw_fraction=1.0)
    assert all(_kind(a) != _kind(b) for a, b in zip(w.obstacles, every.obstacles, strict=False))
    with pytest.raises(WorldError, match="redraw_fraction"):
        rearrange_clutter(w, 7, redraw_fraction=1.5)


def test_split_is_inferred_and_the_result_saves(tmp_path):
    w = generate_world("home", 1, "test")
    assert infer_split(w) == "test" and infer_split(generate_world("home", 1, "train")) == "train"
    r = rearrange_clutter(w, 2)
    out = save_world(r, tmp_path / "site" / "world.yaml")
    assert load_world(out) == r
