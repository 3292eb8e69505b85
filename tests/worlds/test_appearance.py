"""Appearance variety: texture variants, role swaps, distractors, floor decals (issue 11 item 3)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from floorline.worlds.appearance import AppearanceOptions
from floorline.worlds.errors import WorldError
from floorline.worlds.generator import STYLES, generate_world, path_exists
from floorline.worlds.schema import Decal, load_world, placement_problem, save_world
from floorline.worlds.textures import textures_for_split

OFF = AppearanceOptions.off()


def _kind(o) -> str:
    return o.shape if o.shape != "mesh" else "mesh:" + o.file.split("/")[-1].rsplit("_", 1)[0]


def test_deterministic_and_layout_independent_of_appearance():
    for style in STYLES:
        a = generate_world(style, 4, "train")
        assert a == generate_world(style, 4, "train")
        plain = generate_world(style, 4, "train", appearance=OFF)
        # the pass only adds: walls, start, goal and the layout's own obstacles keep their places
        assert a.walls.segments == plain.walls.segments
        assert a.start == plain.start and a.goal == plain.goal
        assert [o.pose for o in a.obstacles[: len(plain.obstacles)]] == [o.pose for o in plain.obstacles]


def test_each_train_world_has_its_own_texture_seed_and_test_worlds_are_unchanged():
    seeds = {generate_world("office", s, "train").texture_seed for s in range(8)}
    assert len(seeds) == 8 and 0 not in seeds
    for style in STYLES:
        assert generate_world(style, 2, "test") == generate_world(style, 2, "test", appearance=OFF)


def test_role_swaps_mix_texture_roles_within_the_train_pools():
    pools = {r: set(textures_for_split(r, "train")) for r in ("floor", "wall", "obstacle")}
    train_all = set().union(*pools.values())
    floor_roles, wall_roles, object_roles = set(), set(), set()
    for seed in range(16):
        w = generate_world("home" if seed % 2 else "office", seed, "train")
        role = lambda t: next(r for r, p in pools.items() if t in p)  # noqa: E731
        floor_roles.add(role(w.floor.texture))
        wall_roles.add(role(w.walls.texture))
        object_roles |= {role(o.texture) for o in w.obstacles if o.texture}
        texs = {w.floor.texture, w.walls.texture} | {o.texture for o in w.obstacles if o.texture}
        texs |= {d.texture for d in w.decals if d.texture}
        assert texs <= train_all
    # over 16 worlds every surface has shown a texture of another role
    assert floor_roles - {"floor"} and wall_roles - {"wall"} and object_roles - {"obstacle"}


@pytest.mark.parametrize("style", STYLES)
def test_test_split_never_uses_train_appearance_even_with_everything_on(style):
    """With every option on, test worlds keep to the test pools (textures, colours, object kinds)."""
    on = AppearanceOptions(role_swap_p=1.0, distractors=(4, 4), decals=(6, 6))
    train = {t for r in ("floor", "wall", "obstacle") for t in textures_for_split(r, "train")}
    train_colors = set(textures_for_split("color", "train"))
    train_kinds = set(textures_for_split("object", "train"))
    for seed in range(2):
        w = generate_world(style, seed, "test", appearance=on)
        assert len(w.decals) == 6
        texs = (
            {w.floor.texture, w.walls.texture}
            | {o.texture for o in w.obstacles}
            | {d.texture for d in w.decals}
        )
        assert not (texs - {None}) & train
        assert not {o.color for o in w.obstacles} & train_colors
        assert not {d.color for d in w.decals} & train_colors
        assert not {_kind(o) for o in w.obstacles} & train_kinds


@pytest.mark.parametrize("style", STYLES)
def test_distractors_keep_the_way_and_stay_off_start_and_goal(style):
    on = AppearanceOptions(distractors=(6, 6), decals=(0, 0))
    w = generate_world(style, 6, "train", appearance=on)
    plain = generate_world(style, 6, "train", appearance=OFF)
    added = w.obstacles[len(plain.obstacles) :]
    assert len(added) >= 3  # most of the 6 find room
    assert all(o.texture is not None for o in added)
    radius = 0.25 if style == "field" else 0.2
    assert path_exists(w, robot_radius=radius)
    for xy in (w.start[:2], w.goal):
        assert placement_problem(w, xy, radius) is None


def test_options_are_checked():
    with pytest.raises(WorldError, match="role_swap_p"):
        generate_world("home", 0, "train", appearance=AppearanceOptions(role_swap_p=1.5))
    with pytest.raises(WorldError, match="decals"):
        generate_world("home", 0, "train", appearance=AppearanceOptions(decals=(3, 1)))


def test_decals_and_texture_seed_round_trip(tmp_path):
    w = generate_world("home", 3, "train")
    assert w.decals and w.texture_seed
    out = save_world(w, tmp_path / "w" / "world.yaml")
    assert load_world(out) == w
    # a bad decal names its key
    text = out.read_text().replace("decals:", "decals:\n- {pose: [1, 1, 0], size: [0.5, -1]}", 1)
    out.write_text(text)
    with pytest.raises(WorldError, match=r"decals\[0\]\.size"):
        load_world(out)


# ----------------------------------------------------------------------------------------------
# the simulator: decals are floor for the ground truth and invisible to lidar and collisions
# ----------------------------------------------------------------------------------------------
def test_decals_are_drivable_floor_for_ground_truth_lidar_and_collisions():
    from floorline.rig import RigConfig
    from floorline.sim import Simulator

    w = replace(generate_world("home", 3, "train", appearance=OFF), decals=())
    # a 1 m decal 1.2 m straight ahead of a free pose, in plain sight
    rig = RigConfig()
    for a in np.linspace(-math.pi, math.pi, 24, endpoint=False):
        pose = (w.start[0], w.start[1], float(a))
        c = (pose[0] + 1.2 * math.cos(a), pose[1] + 1.2 * math.sin(a))
        if all(placement_problem(w, (pose[0] + t * math.cos(a), pose[1] + t * math.sin(a)), 0.7) is None
               for t in (1.0, 1.2, 1.4)):  # fmt: skip
            break
    decal = Decal((c[0], c[1], float(a)), (1.0, 1.0), texture="metal")
    wd = replace(w, decals=(decal,))
    with Simulator(w, rig) as s0, Simulator(wd, rig) as s1:
        s0.set_pose(pose)
        s1.set_pose(pose)
        r0, r1 = s0.render(), s1.render()
        ids = s1.render_geom_ids()
        decal_px = np.isin(ids, s1._scene.floor_geoms) & (ids != s1._scene.floor_geom)
        assert decal_px.sum() > 2000  # the decal is in view ...
        assert np.abs(r0.rgb.astype(int) - r1.rgb.astype(int)).sum(axis=2)[decal_px].mean() > 10  # ... drawn
        assert (r0.floor == r1.floor).mean() > 0.999  # ... and floor in the ground truth
        assert r1.floor[decal_px].all()
        assert (s1.geom_obstacle[np.unique(ids[decal_px])] == -2).all()
        np.testing.assert_array_equal(s0.scan(), s1.scan())  # lidar (so the weak labels) unchanged
        probe = np.array([c, (c[0] + 0.3, c[1])])
        np.testing.assert_array_equal(s0.clearance_many(probe), s1.clearance_many(probe))


def test_texture_seed_changes_the_image_not_the_ground_truth():
    from floorline.rig import RigConfig
    from floorline.sim import Simulator

    w = generate_world("office", 1, "train", appearance=OFF)
    with Simulator(w, RigConfig()) as s0, Simulator(replace(w, texture_seed=12345), RigConfig()) as s1:
        r0, r1 = s0.render(), s1.render()
    assert (r0.floor == r1.floor).all()
    assert np.abs(r0.rgb.astype(int) - r1.rgb.astype(int)).mean() > 2.0
