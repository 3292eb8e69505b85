"""world.yaml schema: round trips, validation messages that name file and key, primitives."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from floorline.worlds.errors import WorldError
from floorline.worlds.schema import (
    Floor,
    Lighting,
    Obstacle,
    Walls,
    World,
    load_world,
    obstacle_primitives,
    primitive_distance,
    save_world,
    wall_primitives,
    world_from_dict,
)

BASE = {
    "name": "office-a",
    "walls": {
        "height": 2.5,
        "thickness": 0.1,
        "texture": "plaster",
        "segments": [[0, 0, 10, 0], [10, 0, 10, 6], [10, 6, 0, 6], [0, 6, 0, 0]],
    },
    "floor": {"texture": "wood", "tile_m": 1.0},
    "obstacles": [
        {"shape": "box", "size": [0.6, 0.4, 0.8], "pose": [3.0, 1.2, 30], "color": [0.7, 0.2, 0.2]},
        {
            "shape": "cylinder",
            "radius": 0.2,
            "height": 0.9,
            "pose": [5.0, 2.0, 0],
            "texture": "metal",
            "appear_s": 6.0,
        },
        {"shape": "table", "size": [1.2, 0.8, 0.75], "pose": [7.0, 3.0, 90], "color": [0.5, 0.35, 0.2]},
    ],
    "lighting": {
        "direction": [1.0, 0.5, 2.0],
        "ambient": 0.6,
        "diffuse": 0.5,
        "specular": 0.1,
        "shadows": True,
    },
    "start": [1.0, 1.0, 0],
    "goal": [9.0, 5.0],
}


def _write(tmp_path: Path, data: dict, name: str = "world.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_design_example_loads_in_radians(tmp_path):
    w = load_world(_write(tmp_path, BASE))
    assert w.obstacles[0].pose == (3.0, 1.2, math.radians(30))
    assert w.obstacles[2].pose[2] == pytest.approx(math.pi / 2)
    assert w.obstacles[1].appear_s == 6.0
    assert w.start == (1.0, 1.0, 0.0) and w.goal == (9.0, 5.0)
    assert w.bounds() == pytest.approx((-0.05, -0.05, 10.05, 6.05))
    assert w.walls is not None and len(w.walls.segments) == 4
    prims = w.primitives()
    assert [p.source_index for p in prims] == [-1] * 4 + [0, 1] + [2] * 5
    assert prims[5].appear_s == 6.0 and prims[5].texture == "metal"


def test_save_load_round_trip_exact(tmp_path):
    w = load_world(_write(tmp_path, BASE))
    out = save_world(w, tmp_path / "sub" / "again.yaml")
    w2 = load_world(out)
    assert w2 == w
    assert w2.source == out


finite = st.floats(min_value=-50, max_value=50, allow_nan=False, allow_infinity=False)
pos = st.floats(min_value=0.01, max_value=5, allow_nan=False)
unit = st.floats(min_value=0, max_value=1, allow_nan=False)
# worlds come from YAML degrees: yaws are math.radians of a float (not every double is one)
yaw = st.floats(min_value=-180, max_value=180, allow_nan=False).map(math.radians)


@st.composite
def obstacles(draw):
    shape = draw(st.sampled_from(["box", "cylinder", "sphere", "capsule", "table", "chair", "sofa", "lamp"]))
    kw = {"shape": shape, "pose": (draw(finite), draw(finite), draw(yaw))}
    if shape in ("cylinder", "capsule", "sphere"):
        kw["radius"] = draw(pos)
        if shape != "sphere":
            kw["height"] = 2 * kw["radius"] + draw(pos)
    else:
        kw["size"] = (draw(pos), draw(pos), draw(pos))
    if draw(st.booleans()):
        kw["color"] = (draw(unit), draw(unit), draw(unit))
    if draw(st.booleans()):
        kw["appear_s"] = draw(st.floats(min_value=0, max_value=100, allow_nan=False))
    return Obstacle(**kw)


@st.composite
def worlds(draw):
    segs = draw(
        st.lists(
            st.tuples(finite, finite, finite, finite).filter(lambda s: s[:2] != s[2:]), min_size=1, max_size=4
        )
    )
    return World(
        name=draw(st.text("abcxyz-_0123456789", min_size=1, max_size=12)),
        walls=Walls(draw(pos), draw(pos), draw(st.sampled_from(["brick", "paint"])), tuple(segs)),
        floor=Floor(draw(st.sampled_from(["wood", "tiles", "carpet"])), draw(pos)),
        obstacles=tuple(draw(st.lists(obstacles(), max_size=5))),
        lighting=Lighting(
            (draw(finite), draw(finite), 1.0), draw(unit), draw(unit), draw(unit), draw(st.booleans())
        ),
        start=(draw(finite), draw(finite), draw(yaw)),
        goal=(draw(finite), draw(finite)),
    )


@settings(max_examples=60, deadline=None)
@given(worlds())
def test_round_trip_property(tmp_path_factory, w):
    """Any world survives save -> parse unchanged, radians included (exact float equality)."""
    path = tmp_path_factory.mktemp("rt") / "w.yaml"
    save_world(w, path)
    w2 = world_from_dict(yaml.safe_load(path.read_text()), source=path, base_dir=path.parent)
    assert w2 == w


def _err(tmp_path: Path, data: dict) -> str:
    with pytest.raises(WorldError) as exc:
        load_world(_write(tmp_path, data))
    return str(exc.value)


def _mod(**changes):
    d = yaml.safe_load(yaml.safe_dump(BASE))
    for path, value in changes.items():
        keys = path.split("__")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is _DELETE:
            del node[int(last) if last.isdigit() else last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value
    return d


_DELETE = object()


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"colour": 1}, "colour", "unknown key"),
        ({"walls__colour": 1}, "walls.colour", "unknown key"),
        ({"obstacles__1__colour": [1, 0, 0]}, "obstacles[1].colour", "unknown key"),
        ({"obstacles__0__size": [0.6, 0.4]}, "obstacles[0].size", "expected 3 numbers"),
        ({"obstacles__2__size": "big"}, "obstacles[2].size", "expected 3 numbers"),
        ({"obstacles__0__shape": "blob"}, "obstacles[0].shape", "unknown shape"),
        ({"obstacles__0__radius": 0.3}, "obstacles[0].radius", "unknown key"),
        ({"obstacles__1__radius": "wide"}, "obstacles[1].radius", "expected a number"),
        ({"obstacles__1__radius": _DELETE}, "obstacles[1].radius", "missing"),
        ({"obstacles__0__color": [2, 0, 0]}, "obstacles[0].color", "0..1"),
        ({"obstacles__0__pose": [3, 1]}, "obstacles[0].pose", "expected 3 numbers"),
        ({"walls__height": "tall"}, "walls.height", "expected a number"),
        ({"walls__segments": [[0, 0, 1]]}, "walls.segments[0]", "expected 4 numbers"),
        ({"floor__texture": "nothing.png"}, "floor.texture", "neither a builtin texture nor an image"),
        ({"walls__texture": "gone/brick.jpg"}, "walls.texture", "neither a builtin texture nor an image"),
        ({"lighting__shadows": "yes"}, "lighting.shadows", "true or false"),
        ({"start": [1, 1]}, "start", "expected 3 numbers"),
        ({"goal": _DELETE}, "goal", "missing"),
        ({"start": [3.0, 1.2, 0]}, "start", "inside obstacles[0]"),
        ({"goal": [7.0, 3.3]}, "goal", "inside obstacles[2]"),
        ({"goal": [5.0, 2.1]}, "goal", "inside obstacles[1]"),
        ({"start": [0.15, 3.0, 0]}, "start", "inside wall walls.segments[3]"),
        ({"goal": [12.0, 3.0]}, "goal", "off the floor"),
        ({"prior_map": "maps/none.yaml"}, "prior_map", "not found"),
    ],
)
def test_errors_name_file_and_key(tmp_path, changes, key, words):
    msg = _err(tmp_path, _mod(**changes))
    assert msg.startswith(f"{tmp_path / 'world.yaml'}: {key}: "), msg
    assert words in msg, msg
    assert "\n" not in msg


def test_missing_mesh_and_texture_image(tmp_path):
    d = _mod()
    d["obstacles"].append({"shape": "mesh", "file": "meshes/plant.obj", "pose": [8, 1, 0]})
    msg = _err(tmp_path, d)
    assert msg.startswith(f"{tmp_path / 'world.yaml'}: obstacles[3].file: mesh file not found")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "plant.obj").write_text(
        "v -0.2 -0.2 0\nv 0.2 -0.2 0\nv 0 0.2 0\nv 0 0 0.5\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"
    )
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "floor.png")
    d["floor"]["texture"] = "floor.png"
    w = load_world(_write(tmp_path, d))
    (prim,) = obstacle_primitives(w.obstacles[3], w.base_dir)
    assert prim.kind == "mesh" and Path(prim.file).is_absolute()
    assert prim.z_range() == pytest.approx((0.0, 0.5))
    assert w.resolve_texture("floor.png") == str(tmp_path / "floor.png")
    # saved elsewhere, the mesh and the texture image travel with it
    out = save_world(w, tmp_path / "elsewhere" / "w.yaml")
    assert (out.parent / "meshes" / "plant.obj").is_file() and (out.parent / "floor.png").is_file()
    assert load_world(out) == w


def test_not_yaml_and_not_a_file(tmp_path):
    p = tmp_path / "world.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(WorldError, match="not valid YAML"):
        load_world(p)
    with pytest.raises(WorldError, match="world file not found"):
        load_world(tmp_path / "nope.yaml")


def test_table_is_top_and_four_legs():
    ob = Obstacle("table", (2.0, 1.0, math.pi / 2), size=(1.2, 0.8, 0.75))
    parts = obstacle_primitives(ob)
    assert len(parts) == 5 and all(p.kind == "box" for p in parts)
    top = parts[0]
    assert top.z_range() == pytest.approx((0.71, 0.75))
    legs = parts[1:]
    # rotated 90°: the legs' x spread is the table's y extent
    xs = sorted({round(p.pos[0], 6) for p in legs})
    ys = sorted({round(p.pos[1], 6) for p in legs})
    assert xs == pytest.approx([2.0 - 0.37, 2.0 + 0.37]) and ys == pytest.approx([1.0 - 0.57, 1.0 + 0.57])
    assert all(p.z_range()[0] == pytest.approx(0.0) for p in parts[1:])


@pytest.mark.parametrize(
    "shape",
    ["chair", "shelf", "sofa", "desk", "stool", "bed", "cabinet", "lamp", "bench", "pedestal", "coatstand"],
)
def test_furniture_parts_stay_inside_their_size(shape):
    """Every part lies within the stated full extents (checked on footprints and heights)."""
    size = (1.0, 0.6, 0.9)
    ob = Obstacle(shape, (0.0, 0.0, 0.0), size=size)
    parts = obstacle_primitives(ob)
    assert len(parts) >= 2
    for p in parts:
        z0, z1 = p.z_range()
        assert -1e-9 <= z0 < z1 <= size[2] + 1e-9
        fp = p.footprint()
        pts = (
            np.array(
                [
                    [fp[0] + fp[2], fp[1]],
                    [fp[0] - fp[2], fp[1]],
                    [fp[0], fp[1] + fp[2]],
                    [fp[0], fp[1] - fp[2]],
                ]
            )
            if isinstance(fp, tuple)
            else fp
        )
        assert np.all(np.abs(pts[:, 0]) <= size[0] / 2 + 1e-9) and np.all(
            np.abs(pts[:, 1]) <= size[1] / 2 + 1e-9
        )


@pytest.mark.parametrize("shape", ["lamp", "pedestal", "coatstand"])
def test_pole_kinds_are_wider_below_a_planar_scan_than_at_it(shape):
    """A floor lamp, a pedestal table and a coat stand stand on a flat base under 5 cm high that
    reaches several times farther than the pole a 0.2 m scan plane cuts."""
    ob = Obstacle(shape, (0.0, 0.0, 0.0), size=(0.5, 0.5, 1.6 if shape != "pedestal" else 0.74))
    parts = obstacle_primitives(ob)
    at_scan = [p for p in parts if p.z_range()[0] <= 0.2 <= p.z_range()[1]]
    base = [p for p in parts if p.z_range()[1] <= 0.05]
    assert len(at_scan) == 1 and len(base) == 1
    pole_r, base_r = at_scan[0].footprint()[2], base[0].footprint()[2]
    assert pole_r <= 0.03 and base_r >= 4 * pole_r


def test_primitive_distance_box_and_circle():
    (box,) = obstacle_primitives(Obstacle("box", (0.0, 0.0, math.pi / 4), size=(2.0, 2.0, 1.0)))
    assert primitive_distance(box, (0, 0)) == 0.0
    assert primitive_distance(box, (3.0, 0.0)) == pytest.approx(3.0 - math.sqrt(2))
    (cyl,) = obstacle_primitives(Obstacle("cylinder", (1.0, 1.0, 0.0), radius=0.5, height=1.0))
    assert primitive_distance(cyl, (1.0, 3.0)) == pytest.approx(1.5)


def test_capsule_and_sphere_sit_on_the_floor():
    (cap,) = obstacle_primitives(Obstacle("capsule", (0, 0, 0), radius=0.2, height=1.0))
    assert cap.half_height == pytest.approx(0.3) and cap.z_range() == pytest.approx((0.0, 1.0))
    (sph,) = obstacle_primitives(Obstacle("sphere", (0, 0, 0), radius=0.3))
    assert sph.z_range() == pytest.approx((0.0, 0.6))


def test_wall_primitives_close_corners(tmp_path):
    w = load_world(_write(tmp_path, BASE))
    boxes = wall_primitives(w)
    assert len(boxes) == 4
    first = boxes[0]
    assert first.half_size == pytest.approx((5.05, 0.05, 1.25))
    # the corner point (0, 0) is covered by both walls that meet there
    assert primitive_distance(boxes[0], (0, 0)) == 0 and primitive_distance(boxes[3], (0, 0)) == 0


def test_prior_map_walls_and_validation(tmp_path, nav2_maps):
    import shutil

    for f in ("tb3_sandbox.yaml", "tb3_sandbox.pgm"):
        shutil.copy(nav2_maps / f, tmp_path / f)
    d = {
        "name": "sandbox",
        "prior_map": "tb3_sandbox.yaml",
        "walls": {"height": 1.0, "texture": "brick"},
        "start": [-2.0, -0.5, 0],
        "goal": [2.0, 0.5],
    }
    w = load_world(_write(tmp_path, d))
    boxes = wall_primitives(w)
    assert len(boxes) > 20 and all(b.half_size[2] == 0.5 for b in boxes)
    assert w.bounds() == pytest.approx((-10.0, -10.0, 9.2, 9.2))
    d["start"] = [-9.0, -9.0, 0]  # outside the arena: unknown cells
    assert "unknown cells" in _err(tmp_path, d)
    d["start"] = [-1.1, 0.0, 0]  # on a pillar
    msg = _err(tmp_path, d)
    assert msg.startswith(f"{tmp_path / 'world.yaml'}: start: ") and ("occupied" in msg or "unknown" in msg)
