from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.sim.footprints import ROBOT_HEIGHT_BAND_M, Footprints
from floorline.worlds.schema import Obstacle, Primitive, obstacle_primitives, primitive_distance


def _prims():
    obs = [
        Obstacle("box", (2.0, 0.0, 0.0), size=(1.0, 1.0, 0.8)),
        Obstacle("box", (-2.0, 1.0, math.radians(30)), size=(0.6, 0.2, 0.5)),
        Obstacle("cylinder", (0.0, 2.0, 0.0), radius=0.3, height=0.9),
        Obstacle("table", (0.0, -3.0, 0.0), size=(1.2, 0.8, 0.75)),
        Obstacle("capsule", (3.0, 3.0, 0.0), radius=0.15, height=1.0),
        Obstacle("sphere", (-3.0, -2.0, 0.0), radius=0.25),
    ]
    prims = []
    for i, ob in enumerate(obs):
        prims += [Primitive(**{**p.__dict__, "source_index": i}) for p in obstacle_primitives(ob)]
    return prims


def test_known_layout():
    fp = Footprints.from_primitives(_prims())
    assert fp.distance([[0.0, 0.0]])[0] == np.float64(1.5)  # box face at x = 1.5
    np.testing.assert_allclose(fp.distance([[0.0, 1.0]]), [0.7], atol=1e-12)  # cylinder edge at y = 1.7
    np.testing.assert_allclose(fp.distance([[2.0, 0.2]]), [0.0])  # inside the box
    # Under the table: the top (0.71..0.75 m) is above the band, the legs are not.
    leg = math.hypot(0.6 - 0.06, 0.4 - 0.06)
    np.testing.assert_allclose(fp.distance([[0.0, -3.0]]), [leg], atol=1e-12)


def test_matches_schema_distance_on_random_points():
    """A second solver: the schema's per-primitive polygon/circle distance over in-band primitives."""
    prims = _prims()
    band = [p for p in prims if p.z_range()[0] < ROBOT_HEIGHT_BAND_M[1] and p.z_range()[1] > 0.0]
    assert len(band) == len(prims) - 1  # only the table top is out of the band
    fp = Footprints.from_primitives(prims)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-4, 4, size=(400, 2))
    ours = fp.distance(pts)
    ref = np.array([min(primitive_distance(p, q) for p in band) for q in pts])
    # The schema draws circles as inscribed 24-gons: up to r(1 − cos 7.5°) = 2.6 mm farther.
    np.testing.assert_allclose(ours, ref, atol=0.3 * (1 - math.cos(math.pi / 24)) + 1e-9)


def test_hidden_groups_and_high_sphere():
    prims = _prims()
    fp = Footprints.from_primitives(prims)
    # Hiding the box (obstacle 0) leaves the cylinder and the table legs as nearest to the origin.
    d = fp.distance([[0.0, 0.0]], hidden=[0])[0]
    assert d > 1.5
    # A sphere whose lowest point is above the band is ignored; one dipping 5 cm in counts with the
    # radius of its cross-section at the band top.
    hi = Primitive("sphere", (0.0, 0.0, 0.8), radius=0.3)
    lo = Primitive("sphere", (0.0, 0.0, 0.7), radius=0.3)
    assert Footprints.from_primitives([hi]).distance([[1.0, 0.0]])[0] == np.inf
    r_cut = math.sqrt(0.3**2 - (0.7 - 0.45) ** 2)
    np.testing.assert_allclose(Footprints.from_primitives([lo]).distance([[1.0, 0.0]]), [1.0 - r_cut])


def test_mesh_hull(tmp_path):
    obj = tmp_path / "cube.obj"
    obj.write_text("".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1)))
    p = Primitive("mesh", (1.0, 1.0, 0.0), yaw=math.pi / 2, file=str(obj), scale=0.5)
    # Rotated 90°: the unit cube scaled 0.5 spans x in [0.5, 1.0], y in [1.0, 1.5].
    fp = Footprints.from_primitives([p])
    np.testing.assert_allclose(
        fp.distance([[0.0, 1.25], [0.75, 2.0], [0.75, 1.25]]), [0.5, 0.5, 0.0], atol=1e-12
    )


def test_nearest_group_names_the_obstacle_and_agrees_with_distance():
    prims = _prims()
    fp = Footprints.from_primitives(prims)
    in_band = [q for q in prims if q.z_range()[0] < ROBOT_HEIGHT_BAND_M[1] and q.z_range()[1] > 0.0]
    rng = np.random.default_rng(4)
    for p in rng.uniform(-4, 4, (60, 2)):
        d, g = fp.nearest_group(p)
        np.testing.assert_allclose(d, fp.distance(p[None])[0], atol=1e-12)
        # a second solver: the named obstacle's own in-band primitives are that far away
        own = min(primitive_distance(q, p) for q in in_band if q.source_index == g)
        np.testing.assert_allclose(own, d, atol=1e-9)
    assert fp.nearest_group([2.0, 0.2])[1] == 0  # inside the first box
    assert fp.nearest_group([-3.0, -2.0])[1] == 5  # the sphere
    assert fp.nearest_group([2.0, 0.2], hidden=[0])[1] != 0
    assert Footprints.from_primitives([]).nearest_group([0.0, 0.0]) == (math.inf, -2)


def _mesh_prim(tmp_path):
    obj = tmp_path / "wedge.obj"
    verts = [(0, 0), (1, 0), (0.2, 0.8), (0.5, 1.2)]
    obj.write_text("".join(f"v {x} {y} {z}\n" for x, y in verts for z in (0, 0.3)))
    return Primitive("mesh", (-1.0, 2.5, 0.0), yaw=0.4, file=str(obj), scale=0.8, source_index=6)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), hide=st.sets(st.integers(-1, 6), max_size=3))
def test_covers_agrees_with_distance_zero(tmp_path_factory, seed, hide):
    """A second solver: ``covers`` is ``distance == 0`` (random points are never exactly on an
    outline), with hidden groups and with or without the walls."""
    prims = [*_prims(), _mesh_prim(tmp_path_factory.mktemp("mesh"))]
    prims.append(Primitive("box", (0.0, 3.8, 1.0), half_size=(3.0, 0.05, 1.0), source_index=-1))  # a wall
    fp = Footprints.from_primitives(prims)
    pts = np.random.default_rng(seed).uniform(-4, 4, size=(300, 2))
    # and the centres of the box, the cylinder, the capsule and the sphere: inside unless hidden
    pts = np.vstack([pts, [[2.0, 0.0], [0.0, 2.0], [3.0, 3.0], [-3.0, -2.0]]])
    hidden = sorted(h for h in hide if h >= 0)
    walls = -1 not in hide
    inside = fp.covers(pts, hidden=hidden, walls=walls)
    ref = Footprints.from_primitives([p for p in prims if walls or p.source_index >= 0])
    np.testing.assert_array_equal(inside, ref.distance(pts, hidden=hidden) == 0)
    np.testing.assert_array_equal(inside[-4:], [g not in hidden for g in (0, 2, 4, 5)])
    assert not fp.covers(np.zeros((0, 2))).any()
