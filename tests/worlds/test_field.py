"""The ``field`` style: BARN-like obstacle fields with a passage for a 0.5 m wide robot."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from floorline.mapping.prior_map import PriorMap
from floorline.sim.footprints import Footprints
from floorline.worlds.appearance import AppearanceOptions
from floorline.worlds.field import PASSAGE_RADIUS_M, ZONE_M, cellular_field
from floorline.worlds.generator import STYLES, generate_world, path_exists
from floorline.worlds.schema import obstacle_primitives

CASES = [(seed, split) for split in ("train", "test") for seed in range(6)]


def _free_grid(world, radius: float, res: float = 0.025):
    """Independent passability: the simulator's own collision footprints (height band of the robot),
    point distances on a ``res`` grid, 4-connected components."""
    fp = Footprints.from_primitives(world.primitives())
    x0, y0, x1, y1 = world.bounds()
    xs = np.arange(x0 + res / 2, x1, res)
    ys = np.arange(y0 + res / 2, y1, res)
    X, Y = np.meshgrid(xs, ys)
    d = fp.distance(np.c_[X.ravel(), Y.ravel()]).reshape(X.shape)
    return d >= radius, xs, ys


@pytest.mark.parametrize(("seed", "split"), CASES)
def test_every_field_has_a_passage_for_a_half_metre_robot(seed, split):
    w = generate_world("field", seed, split)
    free, xs, ys = _free_grid(w, PASSAGE_RADIUS_M)
    lab, _ = ndimage.label(free)
    cell = lambda p: (int(np.argmin(abs(ys - p[1]))), int(np.argmin(abs(xs - p[0]))))  # noqa: E731
    a, b = lab[cell(w.start)], lab[cell(w.goal)]
    assert a != 0 and a == b
    assert path_exists(w, robot_radius=PASSAGE_RADIUS_M)


@pytest.mark.parametrize(("seed", "split"), CASES[::3])
def test_start_and_goal_on_opposite_ends_and_field_is_dense(seed, split):
    # without the appearance pass: its distractors (anywhere, any size) are not the field's posts
    w = generate_world("field", seed, split, appearance=AppearanceOptions.off())
    W = max(max(s[0], s[2]) for s in w.walls.segments)  # the enclosure's inner x extent
    sx, gx = w.start[0], w.goal[0]
    ends = sorted([sx, gx])
    assert ends[0] <= ZONE_M and ends[1] >= W - ZONE_M
    assert 8.0 <= W <= 12.0 + 1e-6
    # posts: thin, many, and none in the start/goal zones
    thin = [o for o in w.obstacles if (o.radius or 1.0) <= 0.09 or (o.size and max(o.size[:2]) <= 0.17)]
    assert len(thin) >= 40
    for o in thin:
        assert ZONE_M - 0.1 <= o.pose[0] <= W - ZONE_M + 0.1
    assert any(o.appear_s is not None for o in w.obstacles)


@pytest.mark.parametrize("split", ["train", "test"])
def test_prior_map_is_the_enclosure_only(split):
    w = generate_world("field", 1, split)
    assert w.prior_map is None
    segs = np.asarray(w.walls.segments)
    assert len(segs) == 4
    W, H = segs[:, [0, 2]].max(), segs[:, [1, 3]].max()
    assert segs[:, [0, 2]].min() == 0.0 and segs[:, [1, 3]].min() == 0.0
    prior = PriorMap.from_world(w, resolution=0.05).fine_grid()
    occ = prior.occupied
    # no occupied cell farther than a wall's half thickness (+ one cell) from the rectangle
    i, j = np.nonzero(occ)
    x = prior.origin[0] + (j + 0.5) * prior.resolution
    y = prior.origin[1] + (i + 0.5) * prior.resolution
    edge = np.minimum.reduce([np.abs(x), np.abs(x - W), np.abs(y), np.abs(y - H)])
    assert edge.max() <= w.walls.thickness / 2 + prior.resolution
    # ... and every obstacle stands on free prior cells
    for o in w.obstacles:
        for p in obstacle_primitives(o, w.base_dir):
            r = int((p.pos[1] - prior.origin[1]) / prior.resolution)
            c = int((p.pos[0] - prior.origin[0]) / prior.resolution)
            assert not occ[r, c]


def test_deterministic_per_seed():
    assert "field" in STYLES
    a, b = generate_world("field", 11, "train"), generate_world("field", 11, "train")
    assert a == b
    assert a != generate_world("field", 12, "train")
    assert a != generate_world("field", 11, "test")


def test_cellular_rule_b5678_s45678():
    """A full 3×3 block on an empty grid: corners (3 neighbours) die, edges (5) and centre (8) stay;
    an isolated cell dies; an empty cell with 5 filled neighbours is born."""
    rng = np.random.default_rng(0)
    g = cellular_field(rng, 7, 7, 0.0, 0)
    assert not g.any()

    # drive the rule by hand through the fill: fill 1.0 then one step keeps everything but corners
    full = cellular_field(np.random.default_rng(1), 3, 3, 1.0, 1)
    expect = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
    assert (full == expect).all()
    # one more step: the plus shape's arms have 3 neighbours (die), the centre 4 (survives)
    two = cellular_field(np.random.default_rng(1), 3, 3, 1.0, 2)
    assert (two == np.array([[0, 0, 0], [0, 1, 0], [0, 0, 0]], dtype=bool)).all()
