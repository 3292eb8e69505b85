"""Site re-arrangement for the site protocol (issue 11 item 2): same building, new clutter.

The adaptation run of the site protocol collects in the robot's own building with its movable
clutter moved and partly replaced; the robot then navigates the original arrangement, whose objects
partly never appeared in the collection. :func:`rearrange_clutter` makes that collection world:

- kept exactly: walls, prior map, floor and wall textures, the texture variant (``texture_seed``),
  floor decals (they are part of the floor's look), lighting, start and goal;
- every obstacle is movable clutter: it gets a new free position and heading, drawn uniformly from
  the free cells reachable from the start (5 cm raster, ``placement.FreeSpace``);
- ``redraw_fraction`` of the obstacles are re-drawn: a new object kind (another one where the pool
  allows), size, colour and texture from the same split's pools (``textures_for_split``), so a test
  site stays within the test appearance. Thin posts (a ``field``'s) stay thin posts with a new colour
  and texture, so a field is not turned into a furniture store;
- every placement keeps start and goal joined for a robot disc of ``robot_radius`` (0.25 m by
  default: a 0.5 m wide robot), keeps off the start and goal discs, and seals no room off.

An object that finds no free place in ``_TRIES`` draws stays where it was when that still fits, and
is left out otherwise (rare: the free space of the building is large next to its clutter).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from floorline.worlds.errors import GenerationError, WorldError
from floorline.worlds.schema import Obstacle, World
from floorline.worlds.textures import textures_for_split

_TRIES = 60


def _kind_of(ob: Obstacle) -> str:
    if ob.shape == "mesh" and ob.file:
        return "mesh:" + Path(ob.file).name.rsplit("_", 1)[0]
    return ob.shape


def _is_post(ob: Obstacle) -> bool:
    """A field's thin post: a slim cylinder, capsule or square box (footprint ≤ 0.2 m across)."""
    if ob.shape in ("cylinder", "capsule"):
        return (ob.radius or 1.0) <= 0.1
    return ob.shape == "box" and ob.size is not None and max(ob.size[:2]) <= 0.2


def infer_split(world: World) -> str:
    """``train`` or ``test``: the split whose pools hold every colour and object kind of ``world``."""
    for split in ("train", "test"):
        colors = set(textures_for_split("color", split))
        kinds = set(textures_for_split("object", split))
        if world.obstacles and all(
            (o.color is None or tuple(o.color) in colors) and _kind_of(o) in kinds for o in world.obstacles
        ):
            return split
    raise WorldError(
        f"{world.name}: its objects belong to neither split's pools; pass split='train' or 'test'",
        field="split",
    )


def rearrange_clutter(world: World, seed: int, redraw_fraction: float = 0.5, *, split: str | None = None,
                      robot_radius: float = 0.25) -> World:  # fmt: skip
    """``world`` with its clutter moved and ``redraw_fraction`` of it re-drawn (see the module docstring).

    Deterministic in (world, seed, redraw_fraction, split, robot_radius). ``split`` defaults to the
    one the world's objects come from (:func:`infer_split`).
    """
    from floorline.worlds.generator import _make_object, _u
    from floorline.worlds.placement import FreeSpace

    if not 0.0 <= redraw_fraction <= 1.0:
        raise WorldError(f"must lie in 0..1, got {redraw_fraction}", field="redraw_fraction")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise WorldError(f"seed must be a non-negative integer, got {seed!r}", field="seed")
    if not world.obstacles:
        return replace(world, name=f"{world.name}-rearranged-{seed}")
    split = infer_split(world) if split is None else split
    textures_for_split("color", split)  # checks the split's name
    rng = np.random.default_rng([zlib.crc32(world.name.encode()), int(seed), 0x5EA7])

    # kinds a re-drawn object may take: the split's, meshes only where the world has their files
    mesh_dir = world.resolve("meshes")
    kinds = [
        k
        for k in textures_for_split("object", split)
        if not k.startswith("mesh:") or (mesh_dir / f"{k[5:]}_0.obj").is_file()
    ]
    colors = [tuple(c) for c in textures_for_split("color", split)]
    texs = textures_for_split("obstacle", split)
    n = len(world.obstacles)
    redraw = set(rng.choice(n, size=round(redraw_fraction * n), replace=False).tolist())

    free = FreeSpace(world, obstacles=(), passage_radius=robot_radius)
    if not free.connected():
        raise GenerationError(f"{world.name}: start and goal are not joined for a {robot_radius} m robot")
    xs, ys = free.reachable_cells(robot_radius + 0.1)
    placed: dict[int, Obstacle] = {}
    order = rng.permutation(n)
    for i in order.tolist():
        ob = world.obstacles[i]
        for _ in range(_TRIES):
            k = int(rng.integers(len(xs)))
            x, y = round(float(xs[k]), 3), round(float(ys[k]), 3)
            yaw = _u(rng, -180, 180, 1)
            if i in redraw and _is_post(ob):
                # a thin post stays a thin post (a field keeps its character): new colour and texture
                cand = replace(ob, pose=(x, y, math.radians(yaw)), color=colors[int(rng.integers(len(colors)))],
                               texture=texs[int(rng.integers(len(texs)))] if rng.uniform() < 0.3 else None)  # fmt: skip
            elif i in redraw:
                others = [q for q in kinds if q != _kind_of(ob)] or kinds
                kind = others[int(rng.integers(len(others)))]
                # meshes/<kind>_<variant>.obj, relative to the world like the generator's
                cand = replace(_make_object(rng, kind, split, x, y, yaw), appear_s=ob.appear_s)
            else:
                cand = replace(ob, pose=(x, y, math.radians(yaw)))
            if free.try_add(cand, gap=0.1):
                placed[i] = cand
                break
        else:
            if free.try_add(ob, gap=0.0):  # no new place: it stays where it was
                placed[i] = ob
    obstacles = tuple(placed[i] for i in range(n) if i in placed)
    return replace(world, name=f"{world.name}-rearranged-{seed}", obstacles=obstacles)
