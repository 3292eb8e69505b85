"""The ``field`` world style: a BARN-like obstacle field in a rectangular enclosure.

Modelled on the BARN benchmark (Perille et al. 2020): obstacles grow by a cellular automaton on a
grid of cells, every filled cell holds one thin post, so clusters of posts form porous blobs the
camera sees floor through but a robot cannot cross. Layout (world frame, metres):

- the enclosure: four wall segments around ``[0, W] × [0, H]`` with W 8–12 m and H 5–8 m. Walls are
  the only thing the prior map knows (``prior_map`` stays None: the navigation stack rasterises the
  walls); every post and every piece of clutter is unknown to it;
- a start zone and a goal zone, each 1.5 m deep, at the two short ends (which end holds the start is
  random); the field fills the strip between them from wall to wall;
- cells of ``FIELD_CELL_M``: random fill, then ``B5678/S45678`` smoothing steps (a cell is born with
  ≥ 5 filled neighbours of 8 and survives with ≥ 4), as in BARN's generator;
- a passage: a random-walk polyline from start to goal; posts closer to it than a random half width
  (0.32–0.45 m plus the post radius) are removed, so a 0.5 m wide robot can drive through;
- clutter: a few objects of the split's kinds (boxes, chairs, plants in ``train``; balls, stools,
  rocks in ``test``) dropped where they keep the passage open, some of them with ``appear_s``.

Posts, clutter colours and textures follow the split partition (``textures_for_split``): ``train``
posts are cylinders or square boxes, ``test`` posts are capsules. Every world is checked with
``path_exists`` at a 0.25 m robot radius; a failed attempt is redrawn (``generate_world`` retries).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import ndimage

from floorline.worlds.schema import Obstacle, Walls, World, placement_problem, validate_world
from floorline.worlds.textures import textures_for_split

#: Side of one cellular-automaton cell (m): one post per filled cell.
FIELD_CELL_M = 0.25
#: Depth (m) of the start and goal zones at the enclosure's ends, kept free of posts.
ZONE_M = 1.5
#: Radius (m) of the robot the passage is made and checked for (a 0.5 m wide robot).
PASSAGE_RADIUS_M = 0.25
_MARGIN_M = 0.05


def cellular_field(rng: np.random.Generator, ny: int, nx: int, fill: float, steps: int) -> np.ndarray:
    """A boolean (ny, nx) grid: random fill then ``steps`` B5678/S45678 smoothing steps.

    Cells outside the grid count as empty, so blobs do not stick to the grid's border.
    """
    grid = rng.uniform(size=(ny, nx)) < fill
    kernel = np.ones((3, 3), dtype=int)
    kernel[1, 1] = 0
    for _ in range(steps):
        n = ndimage.convolve(grid.astype(int), kernel, mode="constant", cval=0)
        grid = np.where(grid, n >= 4, n >= 5)
    return grid


def _polyline_distance(px: np.ndarray, py: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance (m) from points (px, py) to the polyline through ``pts`` (N, 2)."""
    best = np.full(px.shape, np.inf)
    for (x0, y0), (x1, y1) in itertools.pairwise(pts):
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        t = np.clip(((px - x0) * dx + (py - y0) * dy) / max(L2, 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.hypot(px - (x0 + t * dx), py - (y0 + t * dy)))
    return best


def _post(rng: np.random.Generator, split: str, x: float, y: float, radius: float, height: float,
          color: tuple, texture: str | None, square: bool) -> Obstacle:  # fmt: skip
    """One thin post: cylinder or square box (train), capsule (test)."""
    pose = (round(x, 3), round(y, 3), 0.0)
    if split == "test":
        return Obstacle("capsule", pose, radius=radius, height=max(height, 2 * radius), color=color,
                        texture=texture)  # fmt: skip
    if square:
        yaw = round(math.radians(float(rng.uniform(0, 90))), 4)
        side = round(radius * math.sqrt(math.pi), 3)  # same floor area as the round post
        return Obstacle(
            "box", (pose[0], pose[1], yaw), size=(side, side, height), color=color, texture=texture
        )
    return Obstacle("cylinder", pose, radius=radius, height=height, color=color, texture=texture)


def try_generate_field(
    rng: np.random.Generator, split: str, name: str, source: Path, robot_radius: float
) -> World | None:
    """One attempt at a field world (None when the attempt failed a check); see the module docstring."""
    # generator helpers (imported here: generator imports this module lazily)
    from floorline.worlds.generator import (
        _MESH_VARIANTS,
        _ROUTE_KINDS,
        _connected,
        _make_object,
        _mesh_obj,
        _Raster,
        _u,
        _write_atomic,
        floor_and_lighting,
        path_exists,
    )

    W = round(float(rng.uniform(8.0, 12.0)), 1)
    H = round(float(rng.uniform(5.0, 8.0)), 1)
    floors = textures_for_split("floor", split)
    wall_texs = textures_for_split("wall", split)
    thickness = _u(rng, 0.1, 0.15)
    walls = Walls(
        height=_u(rng, 1.0, 2.5),
        thickness=thickness,
        texture=wall_texs[int(rng.integers(len(wall_texs)))],
        segments=((0.0, 0.0, W, 0.0), (W, 0.0, W, H), (W, H, 0.0, H), (0.0, H, 0.0, 0.0)),
    )
    floor, lighting = floor_and_lighting(rng, floors)

    # start and goal at the two short ends
    half_t = thickness / 2
    edge = half_t + robot_radius + 0.35
    ys = _u(rng, edge, H - edge)
    yg = _u(rng, edge, H - edge)
    left, right = (round(ZONE_M / 2, 2), ys), (round(W - ZONE_M / 2, 2), yg)
    start_xy, goal_xy = (left, right) if rng.uniform() < 0.5 else (right, left)

    # the cellular automaton over the strip between the zones
    fx0, fx1 = ZONE_M, W - ZONE_M
    nx = int((fx1 - fx0) / FIELD_CELL_M)
    ny = int((H - 2 * half_t) / FIELD_CELL_M)
    fill = float(rng.uniform(0.4, 0.5))  # 15–40 % of cells after smoothing
    steps = int(rng.integers(1, 4))
    grid = cellular_field(rng, ny, nx, fill, steps)
    # plus scattered single posts, so the field is not only blobs
    grid |= rng.uniform(size=grid.shape) < float(rng.uniform(0.02, 0.06))
    ox = fx0 + 0.5 * (fx1 - fx0 - nx * FIELD_CELL_M)
    oy = half_t + 0.5 * (H - 2 * half_t - ny * FIELD_CELL_M)
    gi, gj = np.nonzero(grid)
    jit = 0.25 * FIELD_CELL_M
    px = ox + (gj + 0.5) * FIELD_CELL_M + rng.uniform(-jit, jit, len(gj))
    py = oy + (gi + 0.5) * FIELD_CELL_M + rng.uniform(-jit, jit, len(gi))
    r_mean = float(rng.uniform(0.03, 0.07))
    pr = np.clip(r_mean * rng.uniform(0.7, 1.3, len(gj)), 0.02, 0.09)

    # the passage: a random walk in y from start to goal, posts near it removed
    n_way = max(3, int(abs(goal_xy[0] - start_xy[0]) / 1.2))
    wx = np.linspace(start_xy[0], goal_xy[0], n_way + 1)
    wy = [start_xy[1]]
    for _ in range(n_way - 1):
        wy.append(float(np.clip(wy[-1] + rng.uniform(-1.2, 1.2), edge, H - edge)))
    wy.append(goal_xy[1])
    way = np.c_[wx, wy]
    half_w = float(rng.uniform(0.32, 0.45))
    keep = _polyline_distance(px, py, way) - pr >= half_w
    # posts also keep off the walls' faces by one post radius (no posts inside walls)
    keep &= (py - pr > half_t) & (py + pr < H - half_t)
    px, py, pr, gi, gj = px[keep], py[keep], pr[keep], gi[keep], gj[keep]

    # one colour / texture per blob (8-connected component of the cellular grid)
    lab, n_lab = ndimage.label(grid, structure=np.ones((3, 3)))
    colors = textures_for_split("color", split)
    obs_tex = textures_for_split("obstacle", split)
    blob_color = [tuple(colors[int(rng.integers(len(colors)))]) for _ in range(n_lab + 1)]
    blob_tex = [
        obs_tex[int(rng.integers(len(obs_tex)))] if rng.uniform() < 0.3 else None for _ in range(n_lab + 1)
    ]
    height = _u(rng, 0.5, 1.6)
    square = bool(rng.uniform() < 0.35)
    posts = []
    for k in range(len(px)):
        b = int(lab[gi[k], gj[k]])
        posts.append(_post(rng, split, float(px[k]), float(py[k]), round(float(pr[k]), 3),
                           round(height * float(rng.uniform(0.9, 1.1)), 2), blob_color[b], blob_tex[b],
                           square))  # fmt: skip

    base = source.parent
    allowed = set(textures_for_split("object", split))
    route_kinds = [k for k in _ROUTE_KINDS if k in allowed]
    for k in route_kinds:
        if k.startswith("mesh:"):
            for v in range(_MESH_VARIANTS):
                _write_atomic(base / "meshes" / f"{k[5:]}_{v}.obj", _mesh_obj(k[5:], v))

    from floorline.worlds.schema import obstacle_primitives

    ras = _Raster(-0.5, -0.5, W + 0.5, H + 0.5)
    for seg in walls.segments:
        ras.add(*ras.segment_field(seg, half_t))
    for ob in posts:
        for p in obstacle_primitives(ob, base):
            ras.add(*ras.prim_field(p))
    clear = max(robot_radius, PASSAGE_RADIUS_M) + _MARGIN_M
    if not _connected(ras, clear, start_xy, goal_xy):
        return None

    # clutter: objects of the split's kinds in the field; each must keep the passage open
    obstacles: list[Obstacle] = list(posts)
    n_clutter = int(rng.integers(3, 8))
    n_appear = 0
    placed = 0
    for _ in range(n_clutter * 10):
        if placed >= n_clutter:
            break
        kind = route_kinds[int(rng.integers(len(route_kinds)))]
        x, y = _u(rng, fx0, fx1), _u(rng, half_t + 0.3, H - half_t - 0.3)
        ob = _make_object(rng, kind, split, x, y, _u(rng, -180, 180, 1))
        if rng.uniform() < 0.3 or (placed == n_clutter - 1 and n_appear == 0):
            ob = replace(ob, appear_s=_u(rng, 2.0, 12.0, 1))
        fields = [ras.prim_field(p) for p in obstacle_primitives(ob, base)]
        if not ras.fits(fields, 0.05):
            continue
        saved = ras.dist.copy()
        for f in fields:
            ras.add(*f)
        if not _connected(ras, clear, start_xy, goal_xy):
            ras.dist = saved
            continue
        obstacles.append(ob)
        placed += 1
        n_appear += ob.appear_s is not None

    if n_appear == 0:
        return None  # every world has an obstacle its robot can only learn about by looking
    yaw_to_goal = math.degrees(math.atan2(goal_xy[1] - start_xy[1], goal_xy[0] - start_xy[0]))
    world = World(
        name=name,
        walls=walls,
        floor=floor,
        obstacles=tuple(obstacles),
        lighting=lighting,
        start=(start_xy[0], start_xy[1], math.radians(round(yaw_to_goal + float(rng.uniform(-30, 30)), 1))),
        goal=goal_xy,
        prior_map=None,
        source=source,
    )
    for xy in (start_xy, goal_xy):
        if placement_problem(world, xy, robot_radius) is not None:
            return None
    # the guarantee, on the same check everyone else uses: a 0.5 m wide robot gets through
    if not path_exists(world, robot_radius=max(robot_radius, PASSAGE_RADIUS_M)):
        return None
    validate_world(world, source, robot_radius)
    return world
