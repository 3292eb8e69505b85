"""Appearance variety for zero-shot generalisation (issue 11 item 3), applied after a world's layout.

A camera model that learns "wood means floor, brick means wall" fails on the first building with a
brick floor. Four controls, each an :class:`AppearanceOptions` field, break such shortcuts:

- ``texture_variants``: the world gets its own ``texture_seed``, so each builtin texture is drawn with
  another tint, tone and layout in every world (before, every world rendered seed 0);
- ``role_swap_p``: the floor, the walls and each obstacle take, with this probability, a texture of
  another role (a floor texture on a wall or an object, an object texture on the floor, ...), so the
  texture stops predicting the class;
- ``distractors``: a number of extra objects of random kinds, sizes, colours and textures (any role's
  texture) dropped into free space;
- ``decals``: a number of flat patches pasted onto the floor, showing object textures and colours
  (the look of an object, lying flat): drawn by the camera, floor for the lidar, the collision checks
  and the ground truth (``World.decals``).

Every choice comes from the world's split pools (``textures_for_split``), so test-split worlds still
share no texture, colour or object kind with the training split. Defaults (:meth:`AppearanceOptions.
for_split`): all on for ``train``; all off for ``test``, so the benchmark's test worlds are exactly
those of earlier runs (turn them on explicitly to vary test worlds within the test pools).

The pass draws from its own random stream (seeded by style, split and seed), so a world's layout,
start and goal do not depend on these options. Distractors keep start and goal connected for the
world's passage radius (``placement.FreeSpace``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from floorline.worlds.errors import WorldError
from floorline.worlds.schema import Decal, Obstacle, World
from floorline.worlds.textures import textures_for_split

_ROLES = ("floor", "wall", "obstacle")


@dataclass(frozen=True)
class AppearanceOptions:
    """What the appearance pass changes (see the module docstring).

    Attributes:
        texture_variants: give the world its own texture seed.
        role_swap_p: probability (0..1) that a surface takes a texture of another role.
        distractors: (min, max) number of distractor objects, both inclusive.
        decals: (min, max) number of floor decals, both inclusive.
    """

    texture_variants: bool = True
    role_swap_p: float = 0.3
    distractors: tuple[int, int] = (2, 6)
    decals: tuple[int, int] = (3, 10)

    @classmethod
    def for_split(cls, split: str) -> AppearanceOptions:
        """All on for ``train``, all off for ``test`` (the benchmark's worlds stay as they were)."""
        return cls() if split == "train" else cls.off()

    @classmethod
    def off(cls) -> AppearanceOptions:
        """No change at all: the generator's plain world."""
        return cls(texture_variants=False, role_swap_p=0.0, distractors=(0, 0), decals=(0, 0))

    def check(self) -> None:
        """Raise :class:`WorldError` naming the bad field."""
        if not 0.0 <= self.role_swap_p <= 1.0:
            raise WorldError(f"must lie in 0..1, got {self.role_swap_p}", field="appearance.role_swap_p")
        for name in ("distractors", "decals"):
            lo, hi = getattr(self, name)
            if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi <= 200):
                raise WorldError(
                    f"expected 0 <= min <= max <= 200, got {(lo, hi)}", field=f"appearance.{name}"
                )


def _pool(split: str, roles: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(t for r in roles for t in textures_for_split(r, split))


def _swap(rng: np.random.Generator, split: str, role: str, current: str | None, p: float) -> str | None:
    """With probability ``p``, a texture of one of the other roles (same split), else ``current``."""
    if p <= 0.0 or rng.uniform() >= p:
        return current
    others = _pool(split, tuple(r for r in _ROLES if r != role))
    return others[int(rng.integers(len(others)))]


def _distractor(rng: np.random.Generator, split: str, x: float, y: float) -> Obstacle:
    """A random object of the split's kinds, rescaled, with a colour and any-role texture of the split."""
    from floorline.worlds.generator import _make_object, _u

    kinds = [k for k in textures_for_split("object", split) if not k.startswith("mesh:")]
    kind = kinds[int(rng.integers(len(kinds)))]
    ob = _make_object(rng, kind, split, x, y, _u(rng, -180, 180, 1))
    f = float(rng.uniform(0.6, 1.4))  # odd proportions: distractors need not look like furniture
    if ob.size is not None:
        g = float(rng.uniform(0.7, 1.3))
        ob = replace(ob, size=(round(ob.size[0] * f, 3), round(ob.size[1] * g, 3), round(ob.size[2] * f, 3)))
    elif ob.radius is not None:
        r = round(ob.radius * f, 3)
        h = None if ob.height is None else round(max(ob.height * float(rng.uniform(0.7, 1.3)), 2 * r), 3)
        ob = replace(ob, radius=r, height=h)
    pool = _pool(split, _ROLES)
    return replace(ob, texture=pool[int(rng.integers(len(pool)))])


def _decal(rng: np.random.Generator, split: str, x: float, y: float) -> Decal:
    """A flat patch: mostly an object texture or colour (an object's look, lying on the floor)."""
    u = rng.uniform()
    size = (round(float(rng.uniform(0.2, 1.2)), 2), round(float(rng.uniform(0.2, 1.2)), 2))
    # yaw from whole tenths of a degree, so the saved world (degrees) loads back equal
    pose = (round(x, 3), round(y, 3), math.radians(round(float(rng.uniform(-180.0, 180.0)), 1)))
    if u < 0.6:
        texs = textures_for_split("obstacle", split)
        return Decal(pose, size, texture=texs[int(rng.integers(len(texs)))])
    if u < 0.8:
        colors = textures_for_split("color", split)
        return Decal(pose, size, color=tuple(colors[int(rng.integers(len(colors)))]))
    texs = _pool(split, ("floor", "wall"))
    return Decal(pose, size, texture=texs[int(rng.integers(len(texs)))])


def apply_appearance(world: World, style: str, seed: int, split: str, options: AppearanceOptions,
                     passage_radius: float) -> World:  # fmt: skip
    """``world`` with the appearance options applied (deterministic in style, seed, split, options)."""
    from floorline.worlds.generator import SPLITS, hash_kind

    options.check()
    if options == AppearanceOptions.off():
        return world
    rng = np.random.default_rng([hash_kind(style), SPLITS.index(split), int(seed), hash_kind("appear")])
    texture_seed = int(rng.integers(1, 2**31)) if options.texture_variants else world.texture_seed

    p = options.role_swap_p
    floor = replace(world.floor, texture=_swap(rng, split, "floor", world.floor.texture, p))
    walls = world.walls
    if walls is not None:
        walls = replace(walls, texture=_swap(rng, split, "wall", walls.texture, p))
    obstacles = [replace(o, texture=_swap(rng, split, "obstacle", o.texture, p)) for o in world.obstacles]
    out = replace(world, floor=floor, walls=walls, obstacles=tuple(obstacles), texture_seed=texture_seed)

    n_dis = int(rng.integers(options.distractors[0], options.distractors[1] + 1))
    n_dec = int(rng.integers(options.decals[0], options.decals[1] + 1))
    if n_dis == 0 and n_dec == 0:
        return out
    from floorline.worlds.placement import FreeSpace

    free = FreeSpace(out, passage_radius=passage_radius)
    if n_dis:
        xs, ys = free.reachable_cells(passage_radius + 0.3)
        placed = 0
        for _ in range(n_dis * 15):
            if placed >= n_dis or len(xs) == 0:
                break
            k = int(rng.integers(len(xs)))
            if free.try_add(_distractor(rng, split, round(float(xs[k]), 2), round(float(ys[k]), 2)), gap=0.1):
                placed += 1
        out = replace(out, obstacles=tuple(free.obstacles))
    decals: list[Decal] = list(out.decals)
    x0, y0, x1, y1 = out.bounds()
    for _ in range(n_dec * 10):
        if len(decals) - len(out.decals) >= n_dec:
            break
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        dc = _decal(rng, split, x, y)
        if free.inside_walls((x, y), 0.5 * math.hypot(*dc.size) + 0.02):
            decals.append(dc)
    return replace(out, decals=tuple(decals))
