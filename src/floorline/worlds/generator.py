"""Procedural indoor worlds: rooms, doors, corridors, clutter, lighting, start and goal.

``generate_world(style, seed, split)`` is a pure function of its arguments (same inputs, equal
``World``). Styles:

- ``office``: rooms on both sides of a central corridor, each with a door onto it; desks, chairs,
  shelves, cabinets, boxes, bins, plants;
- ``home``: a flat split recursively into rooms (binary space partition), a door in every
  partition; sofas, beds, tables, chairs, lamps, plants;
- ``corridor``: a long hall 2–3.2 m wide, sometimes with side rooms; clutter along the walls;
- ``field``: a BARN-like obstacle field of thin posts grown by a cellular automaton in a rectangular
  enclosure, with a passage for a 0.5 m wide robot (:mod:`floorline.worlds.field`).

Appearance and object kinds come from the split's partition (``textures_for_split``), so ``test``
worlds look unseen. Start and goal are ≥ 5 m apart (straight line) and joined by a path passable
for a robot disc of radius 0.2 m, checked on a 5 cm grid by connected-component search (the
breadth-first reachability set) over the cells whose clearance exceeds the radius plus a margin.
One to three obstacles are put on or beside the straight start–goal line, at least one with ``appear_s``,
so a planner that ignores what it sees collides.

Mesh obstacles reference small OBJ files this module writes (deterministically) into a per-world
cache folder; the generated ``World.source`` points there, and ``save_world`` copies the meshes
next to the saved file, so a saved world is self-contained.
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from floorline.worlds.errors import GenerationError, WorldError
from floorline.worlds.schema import (
    DEFAULT_ROBOT_RADIUS_M,
    Floor,
    Lighting,
    Obstacle,
    Primitive,
    Walls,
    World,
    obstacle_primitives,
    placement_problem,
    validate_world,
)
from floorline.worlds.textures import textures_for_split

if TYPE_CHECKING:
    from floorline.worlds.appearance import AppearanceOptions

STYLES = ("office", "home", "corridor", "field")
SPLITS = ("train", "test")
GRID_RES_M = 0.05
MIN_START_GOAL_M = 5.0
DOOR_MIN_M = 0.9
_MARGIN_M = 0.05  # extra clearance beyond the robot radius for "passable"
_MESH_VARIANTS = 3

# kinds placed with their back (−y) against a wall
_WALL_KINDS = {"shelf", "cabinet", "sofa", "bed", "desk", "bench"}
# kinds small enough to stand on the start–goal route
_ROUTE_KINDS = (
    "box",
    "cylinder",
    "chair",
    "cabinet",
    "mesh:plant",
    "mesh:vase",
    "sphere",
    "capsule",
    "stool",
    "mesh:rock",
    "lamp",
    "coatstand",
)
_STYLE_KINDS = {
    "office": {
        "desk": 3, "chair": 3, "shelf": 2, "cabinet": 2, "box": 2, "cylinder": 1, "mesh:plant": 1,
        "table": 1, "stool": 1, "lamp": 1, "mesh:vase": 1, "capsule": 1, "sphere": 1, "bench": 1, "mesh:rock": 1,
        "pedestal": 1, "coatstand": 1,
    },
    "home": {
        "sofa": 2, "bed": 2, "table": 2, "chair": 3, "lamp": 2, "mesh:plant": 2, "mesh:vase": 1, "shelf": 1,
        "cabinet": 1, "stool": 2, "box": 1, "sphere": 1, "desk": 1, "bench": 1, "cylinder": 1, "mesh:rock": 1,
        "capsule": 1, "pedestal": 1, "coatstand": 1,
    },
    "corridor": {
        "box": 3, "cylinder": 2, "bench": 2, "shelf": 1, "cabinet": 2, "mesh:plant": 2, "capsule": 2,
        "sphere": 1, "mesh:rock": 1, "mesh:vase": 1, "chair": 1, "stool": 1, "lamp": 1,
        "pedestal": 1, "coatstand": 1,
    },
}  # fmt: skip


# ----------------------------------------------------------------------------------------------
# layout
# ----------------------------------------------------------------------------------------------
@dataclass
class _Layout:
    width: float
    height: float
    rooms: list[tuple[float, float, float, float]] = field(default_factory=list)  # x0, y0, x1, y1
    lines: list[tuple[float, float, float, float]] = field(default_factory=list)  # interior walls
    doors: list[tuple[float, float, float, float]] = field(default_factory=list)  # door gap segments

    def segments(self) -> list[tuple[float, float, float, float]]:
        W, H = self.width, self.height
        segs = [(0.0, 0.0, W, 0.0), (W, 0.0, W, H), (W, H, 0.0, H), (0.0, H, 0.0, 0.0)]
        for x0, y0, x1, y1 in self.lines:
            # cut the door gaps out of this line
            horiz = y0 == y1
            a, b = (x0, x1) if horiz else (y0, y1)
            cuts = sorted(
                (min(d[0], d[2]), max(d[0], d[2])) if horiz else (min(d[1], d[3]), max(d[1], d[3]))
                for d in self.doors
                if (horiz and d[1] == d[3] == y0 and a <= d[0] <= b)
                or (not horiz and d[0] == d[2] == x0 and a <= d[1] <= b)
            )
            pos = a
            for c0, c1 in cuts:
                if c0 - pos > 1e-6:
                    segs.append((pos, y0, c0, y0) if horiz else (x0, pos, x0, c0))
                pos = max(pos, c1)
            if b - pos > 1e-6:
                segs.append((pos, y0, b, y0) if horiz else (x0, pos, x0, b))
        return [tuple(round(v, 3) for v in s) for s in segs]  # type: ignore[misc]


def _door_on(rng: np.random.Generator, horiz: bool, c: float, a: float, b: float, width: float) -> tuple:
    """A door gap of ``width`` on the line at coordinate ``c`` between a and b (kept 0.3 m off the ends)."""
    lo, hi = a + 0.3, b - 0.3 - width
    s = float(rng.uniform(lo, hi)) if hi > lo else (a + b - width) / 2
    s = round(s, 2)
    return (s, c, s + width, c) if horiz else (c, s, c, s + width)


def _layout_banded(
    rng: np.random.Generator, W: float, bands: list[tuple[float, float, str]], door_w: tuple
) -> _Layout:
    H = bands[-1][1]
    lay = _Layout(W, H)
    for k, (y0, y1, kind) in enumerate(bands):
        if k > 0:
            lay.lines.append((0.0, y0, W, y0))
        if kind == "corridor":
            lay.rooms.append((0.0, y0, W, y1))
            continue
        # split the band into rooms of 3.2–5 m; each room gets a door onto the corridor side
        xs = [0.0]
        while W - xs[-1] > 6.0:
            xs.append(round(xs[-1] + float(rng.uniform(3.2, 5.0)), 2))
        xs.append(W)
        corridor_y = y0 if k > 0 and bands[k - 1][2] == "corridor" else y1
        for x0, x1 in itertools.pairwise(xs):
            lay.rooms.append((x0, y0, x1, y1))
            lay.doors.append(_door_on(rng, True, corridor_y, x0, x1, round(float(rng.uniform(*door_w)), 2)))
        for x in xs[1:-1]:
            lay.lines.append((x, y0, x, y1))
    return lay


def _layout_bsp(rng: np.random.Generator, W: float, H: float, door_w: tuple, min_room: float) -> _Layout:
    lay = _Layout(W, H)

    def blocked(horiz: bool, c: float, a: float, b: float) -> bool:
        # a new wall ending on a door gap would halve the door: keep clear of doors on the end lines
        for d in lay.doors:
            dh = d[1] == d[3]
            if dh == horiz:
                continue
            lo, hi = (min(d[0], d[2]), max(d[0], d[2])) if dh else (min(d[1], d[3]), max(d[1], d[3]))
            at = d[1] if dh else d[0]
            if (abs(at - a) < 1e-6 or abs(at - b) < 1e-6) and lo - 0.4 <= c <= hi + 0.4:
                return True
        return False

    def split(x0: float, y0: float, x1: float, y1: float, depth: int) -> None:
        w, h = x1 - x0, y1 - y0
        can_v = w >= 2 * min_room
        can_h = h >= 2 * min_room
        if depth <= 0 or not (can_v or can_h) or (depth < 2 and rng.uniform() < 0.3):
            lay.rooms.append((x0, y0, x1, y1))
            return
        vertical = can_v and (not can_h or (w > h if rng.uniform() < 0.8 else rng.uniform() < 0.5))
        for _ in range(20):
            if vertical:
                c = round(float(rng.uniform(x0 + min_room, x1 - min_room)), 2)
                if not blocked(False, c, y0, y1):
                    break
            else:
                c = round(float(rng.uniform(y0 + min_room, y1 - min_room)), 2)
                if not blocked(True, c, x0, x1):
                    break
        else:
            lay.rooms.append((x0, y0, x1, y1))
            return
        dw = round(float(rng.uniform(*door_w)), 2)
        if vertical:
            lay.lines.append((c, y0, c, y1))
            lay.doors.append(_door_on(rng, False, c, y0, y1, dw))
            split(x0, y0, c, y1, depth - 1)
            split(c, y0, x1, y1, depth - 1)
        else:
            lay.lines.append((x0, c, x1, c))
            lay.doors.append(_door_on(rng, True, c, x0, x1, dw))
            split(x0, y0, x1, c, depth - 1)
            split(x0, c, x1, y1, depth - 1)

    split(0.0, 0.0, W, H, 3)
    return lay


def _make_layout(style: str, rng: np.random.Generator) -> _Layout:
    if style == "office":
        W = round(float(rng.uniform(14, 20)), 1)
        rb = round(float(rng.uniform(3.5, 5.0)), 1)
        cw = round(float(rng.uniform(1.8, 2.6)), 1)
        rt = round(float(rng.uniform(3.5, 5.0)), 1)
        return _layout_banded(
            rng,
            W,
            [(0.0, rb, "rooms"), (rb, rb + cw, "corridor"), (rb + cw, rb + cw + rt, "rooms")],
            (1.0, 1.4),
        )
    if style == "home":
        W = round(float(rng.uniform(9, 13)), 1)
        H = round(float(rng.uniform(7, 10)), 1)
        return _layout_bsp(rng, W, H, (0.9, 1.1), 2.8)
    W = round(float(rng.uniform(18, 28)), 1)
    cw = round(float(rng.uniform(2.0, 3.2)), 1)
    if rng.uniform() < 0.6:
        d = round(float(rng.uniform(3.0, 4.0)), 1)
        return _layout_banded(rng, W, [(0.0, cw, "corridor"), (cw, cw + d, "rooms")], (1.0, 1.3))
    lay = _Layout(W, cw)
    lay.rooms.append((0.0, 0.0, W, cw))
    return lay


# ----------------------------------------------------------------------------------------------
# a clearance raster (5 cm) of walls and obstacles
# ----------------------------------------------------------------------------------------------
class _Raster:
    """Distance (m) from each cell centre to the nearest wall/obstacle footprint, within a 1 m band."""

    PAD = 1.0

    def __init__(self, x0: float, y0: float, x1: float, y1: float, res: float = GRID_RES_M) -> None:
        self.x0, self.y0, self.res = x0, y0, res
        self.nx = math.ceil((x1 - x0) / res)
        self.ny = math.ceil((y1 - y0) / res)
        self.dist = np.full((self.ny, self.nx), np.inf)
        self.reserved = np.zeros((self.ny, self.nx), dtype=bool)

    def _window(self, xmin: float, ymin: float, xmax: float, ymax: float):
        i0 = max(0, int((ymin - self.PAD - self.y0) / self.res))
        i1 = min(self.ny, int((ymax + self.PAD - self.y0) / self.res) + 1)
        j0 = max(0, int((xmin - self.PAD - self.x0) / self.res))
        j1 = min(self.nx, int((xmax + self.PAD - self.x0) / self.res) + 1)
        ys = self.y0 + (np.arange(i0, i1) + 0.5) * self.res
        xs = self.x0 + (np.arange(j0, j1) + 0.5) * self.res
        X, Y = np.meshgrid(xs, ys)
        return (slice(i0, i1), slice(j0, j1)), X, Y

    def segment_field(self, seg: tuple, half_width: float):
        x0, y0, x1, y1 = seg
        win, X, Y = self._window(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        t = np.clip(((X - x0) * dx + (Y - y0) * dy) / L2, 0, 1)
        d = np.hypot(X - (x0 + t * dx), Y - (y0 + t * dy)) - half_width
        return win, np.maximum(d, 0)

    def prim_field(self, prim: Primitive):
        x, y = prim.pos[0], prim.pos[1]
        if prim.kind == "box":
            assert prim.half_size is not None
            hx, hy = prim.half_size[0], prim.half_size[1]
            r = math.hypot(hx, hy)
            win, X, Y = self._window(x - r, y - r, x + r, y + r)
            c, s = math.cos(prim.yaw), math.sin(prim.yaw)
            u = np.abs(c * (X - x) + s * (Y - y)) - hx
            v = np.abs(-s * (X - x) + c * (Y - y)) - hy
            return win, np.hypot(np.maximum(u, 0), np.maximum(v, 0))
        if prim.kind == "mesh":
            fp = prim.footprint()
            assert isinstance(fp, np.ndarray)
            r = float(np.max(np.hypot(fp[:, 0] - x, fp[:, 1] - y)))
        else:
            assert prim.radius is not None
            r = prim.radius
        win, X, Y = self._window(x - r, y - r, x + r, y + r)
        return win, np.maximum(np.hypot(X - x, Y - y) - r, 0)

    def add(self, win, d: np.ndarray) -> None:
        np.minimum(self.dist[win], d, out=self.dist[win])

    def fits(self, fields: list, gap: float) -> bool:
        """True when every field's footprint keeps ``gap`` from what is there and from reserved cells."""
        for win, d in fields:
            inside = d <= 0
            if (inside & (self.dist[win] < gap)).any() or (inside & self.reserved[win]).any():
                return False
            if not inside.any():
                # footprint smaller than a cell: test the nearest cell
                k = np.unravel_index(np.argmin(d), d.shape)
                if self.dist[win][k] < gap or self.reserved[win][k]:
                    return False
        return True

    def free(self, clearance: float) -> np.ndarray:
        return self.dist >= clearance

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return int((y - self.y0) / self.res), int((x - self.x0) / self.res)

    def xy(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.x0 + (j + 0.5) * self.res, self.y0 + (i + 0.5) * self.res


# ----------------------------------------------------------------------------------------------
# procedural meshes
# ----------------------------------------------------------------------------------------------
def _lathe(profile: list[tuple[float, float]], n: int = 16) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """Surface of revolution about z of a (radius, z) profile, closed at both ends."""
    verts = []
    for r, z in profile:
        for k in range(n):
            a = 2 * math.pi * k / n
            verts.append((r * math.cos(a), r * math.sin(a), z))
    faces: list[tuple[int, ...]] = []
    for p in range(len(profile) - 1):
        for k in range(n):
            a, b = p * n + k, p * n + (k + 1) % n
            faces.append((a, b, b + n, a + n))
    bottom = len(verts)
    verts.append((0.0, 0.0, profile[0][1]))
    top = len(verts)
    verts.append((0.0, 0.0, profile[-1][1]))
    last = (len(profile) - 1) * n
    for k in range(n):
        faces.append((bottom, (k + 1) % n, k))
        faces.append((top, last + k, last + (k + 1) % n))
    return np.asarray(verts), faces


def _blob(rng: np.random.Generator, centre: tuple, radii: tuple, rough: float, n: int = 12):
    """A lumpy ellipsoid (UV sphere with radial noise)."""
    verts = []
    rings = n // 2
    for i in range(1, rings):
        th = math.pi * i / rings
        for k in range(n):
            ph = 2 * math.pi * k / n
            f = 1 + rough * rng.uniform(-1, 1)
            verts.append(
                (
                    centre[0] + radii[0] * f * math.sin(th) * math.cos(ph),
                    centre[1] + radii[1] * f * math.sin(th) * math.sin(ph),
                    centre[2] + radii[2] * f * math.cos(th),
                )
            )
    top = len(verts)
    verts.append((centre[0], centre[1], centre[2] + radii[2]))
    bot = len(verts)
    verts.append((centre[0], centre[1], centre[2] - radii[2]))
    faces: list[tuple[int, ...]] = []
    for i in range(rings - 2):
        for k in range(n):
            a, b = i * n + k, i * n + (k + 1) % n
            faces.append((a, a + n, b + n, b))
    last = (rings - 2) * n
    for k in range(n):
        faces.append((top, k, (k + 1) % n))
        faces.append((bot, last + (k + 1) % n, last + k))
    return np.asarray(verts), faces


def _mesh_obj(kind: str, variant: int) -> str:
    """OBJ text of a procedural mesh (z up, base on z = 0, centred on the z axis, metres)."""
    rng = np.random.default_rng([hash_kind(kind), variant])
    parts = []
    if kind == "plant":
        pr = float(rng.uniform(0.12, 0.18))
        ph = float(rng.uniform(0.25, 0.4))
        parts.append(_lathe([(pr * 0.75, 0.0), (pr, ph), (pr * 1.05, ph)]))
        for _ in range(int(rng.integers(2, 4))):
            r = float(rng.uniform(0.14, 0.22))
            c = (
                float(rng.uniform(-0.06, 0.06)),
                float(rng.uniform(-0.06, 0.06)),
                ph + float(rng.uniform(0.2, 0.5)),
            )
            parts.append(_blob(rng, c, (r, r, r * 1.2), 0.25))
    elif kind == "vase":
        r = float(rng.uniform(0.1, 0.16))
        h = float(rng.uniform(0.45, 0.8))
        parts.append(
            _lathe([(r * 0.6, 0.0), (r, h * 0.3), (r * 0.9, h * 0.6), (r * 0.45, h * 0.85), (r * 0.6, h)], 20)
        )
    elif kind == "rock":
        r = float(rng.uniform(0.2, 0.35))
        v, f = _blob(rng, (0.0, 0.0, 0.0), (r, r * 0.8, r * 0.6), 0.2, 14)
        v[:, 2] -= v[:, 2].min()
        parts.append((v, f))
    else:
        raise WorldError(f"unknown procedural mesh {kind!r}")
    lines = [f"# floorline procedural mesh: {kind} variant {variant} (z up, metres)"]
    offset = 1
    flines = []
    for v, faces in parts:
        lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in v]
        flines += ["f " + " ".join(str(i + offset) for i in face) for face in faces]
        offset += len(v)
    return "\n".join(lines + flines) + "\n"


def hash_kind(kind: str) -> int:
    """A stable integer for a string (seeds must not depend on Python's salted ``hash``)."""
    return int.from_bytes(kind.encode()[:8].ljust(8, b"\0"), "little")


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file() and path.read_text() == text:
        return
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def generated_asset_dir(name: str) -> Path:
    """The cache folder holding a generated world's meshes (``$FLOORLINE_CACHE`` or the temp dir)."""
    root = Path(os.environ.get("FLOORLINE_CACHE", Path(tempfile.gettempdir()) / "floorline-cache"))
    return root / "worlds" / name


# ----------------------------------------------------------------------------------------------
# objects
# ----------------------------------------------------------------------------------------------
def floor_and_lighting(rng: np.random.Generator, floors: Sequence[str]) -> tuple[Floor, Lighting]:
    """A floor of one of ``floors`` (tile 0.5–2 m) and a random sun (elevation 34–77°) and light
    levels; draws from ``rng`` in a fixed order (the same seed gives the same world)."""
    floor = Floor(texture=floors[int(rng.integers(len(floors)))], tile_m=_u(rng, 0.5, 2.0))
    az = float(rng.uniform(0, 2 * math.pi))
    el = float(rng.uniform(0.6, 1.35))
    lighting = Lighting(
        direction=(
            round(math.cos(az) * math.cos(el), 3),
            round(math.sin(az) * math.cos(el), 3),
            round(math.sin(el), 3),
        ),
        ambient=_u(rng, 0.25, 0.6),
        diffuse=_u(rng, 0.4, 0.8),
        specular=_u(rng, 0.0, 0.3),
        shadows=bool(rng.uniform() < 0.7),
    )
    return floor, lighting


def _u(rng: np.random.Generator, a: float, b: float, nd: int = 2) -> float:
    """Uniform in [a, b]; an empty range (a room narrower than the margins) gives its midpoint."""
    if b < a:
        a = b = 0.5 * (a + b)
    return round(float(rng.uniform(a, b)), nd)


def _make_object(
    rng: np.random.Generator, kind: str, split: str, x: float, y: float, yaw_deg: float
) -> Obstacle:
    """An obstacle of ``kind`` at (x, y, yaw_deg) with split-partitioned colour/texture."""
    colors = textures_for_split("color", split)
    color = tuple(colors[int(rng.integers(len(colors)))])
    tex = None
    if rng.uniform() < 0.4:
        texs = textures_for_split("obstacle", split)
        tex = texs[int(rng.integers(len(texs)))]
    pose = (x, y, math.radians(yaw_deg))
    kw: dict = {"color": color, "texture": tex}
    if kind.startswith("mesh:"):
        mk = kind.split(":", 1)[1]
        variant = int(rng.integers(_MESH_VARIANTS))
        return Obstacle("mesh", pose, file=f"meshes/{mk}_{variant}.obj", scale=_u(rng, 0.85, 1.25), **kw)
    sizes = {
        "box": lambda: (_u(rng, 0.3, 0.8), _u(rng, 0.3, 0.8), _u(rng, 0.3, 1.0)),
        "table": lambda: (_u(rng, 1.0, 1.6), _u(rng, 0.7, 1.0), _u(rng, 0.72, 0.78)),
        "desk": lambda: (_u(rng, 1.2, 1.6), _u(rng, 0.6, 0.8), _u(rng, 0.72, 0.76)),
        "chair": lambda: (_u(rng, 0.42, 0.5), _u(rng, 0.42, 0.5), _u(rng, 0.8, 0.95)),
        "stool": lambda: (s := _u(rng, 0.32, 0.42), s, _u(rng, 0.45, 0.75)),
        "shelf": lambda: (_u(rng, 0.8, 1.2), _u(rng, 0.3, 0.4), _u(rng, 1.2, 2.0)),
        "cabinet": lambda: (_u(rng, 0.5, 1.0), _u(rng, 0.4, 0.6), _u(rng, 0.7, 1.2)),
        "sofa": lambda: (_u(rng, 1.6, 2.2), _u(rng, 0.8, 0.95), _u(rng, 0.75, 0.9)),
        "bed": lambda: (_u(rng, 1.4, 1.8), _u(rng, 1.9, 2.1), _u(rng, 0.9, 1.1)),
        "bench": lambda: (_u(rng, 1.0, 1.6), _u(rng, 0.35, 0.45), _u(rng, 0.42, 0.48)),
        "lamp": lambda: (s := _u(rng, 0.3, 0.45), s, _u(rng, 1.4, 1.7)),
        "pedestal": lambda: (s := _u(rng, 0.5, 0.8), s, _u(rng, 0.7, 0.76)),
        "coatstand": lambda: (s := _u(rng, 0.35, 0.5), s, _u(rng, 1.6, 1.9)),
    }
    if kind == "cylinder":
        return Obstacle("cylinder", pose, radius=_u(rng, 0.1, 0.3), height=_u(rng, 0.4, 1.0), **kw)
    if kind == "sphere":
        return Obstacle("sphere", pose, radius=_u(rng, 0.15, 0.35), **kw)
    if kind == "capsule":
        r = _u(rng, 0.1, 0.2)
        return Obstacle("capsule", pose, radius=r, height=max(_u(rng, 0.8, 1.7), 2 * r), **kw)
    return Obstacle(kind, pose, size=sizes[kind](), **kw)


def _half_depth(ob: Obstacle) -> float:
    """Half extent along the obstacle's local y (for wall placement)."""
    if ob.size is not None:
        return ob.size[1] / 2
    return ob.radius or 0.3


# ----------------------------------------------------------------------------------------------
# the generator
# ----------------------------------------------------------------------------------------------
def generate_world(
    style: str,
    seed: int,
    split: str = "train",
    robot_radius: float = DEFAULT_ROBOT_RADIUS_M,
    appearance: AppearanceOptions | None = None,
) -> World:
    """A random indoor world; the same (style, seed, split, appearance) always gives an equal ``World``.

    ``appearance`` (default ``AppearanceOptions.for_split(split)``: on for train, off for test) adds
    texture variants, texture-role swaps, distractor objects and floor decals after the layout is
    made (:mod:`floorline.worlds.appearance`); the layout, start and goal do not depend on it.
    """
    from floorline.worlds.appearance import AppearanceOptions as _Opts
    from floorline.worlds.appearance import apply_appearance

    opts = _Opts.for_split(split) if appearance is None else appearance
    if style not in STYLES:
        raise WorldError(f"unknown style {style!r} (valid: {', '.join(STYLES)})", field="style")
    if split not in SPLITS:
        raise WorldError(f"unknown split {split!r} (valid: {', '.join(SPLITS)})", field="split")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise WorldError(f"seed must be a non-negative integer, got {seed!r}", field="seed")
    name = f"{style}-{split}-{int(seed)}"
    for attempt in range(12):
        rng = np.random.default_rng([hash_kind(style), SPLITS.index(split), int(seed), attempt])
        if style == "field":
            from floorline.worlds.field import try_generate_field

            world = try_generate_field(
                rng, split, name, generated_asset_dir(name) / f"{name}.yaml", robot_radius
            )
        else:
            world = _try_generate(rng, style, split, name, robot_radius)
        if world is not None:
            passage = robot_radius
            if style == "field":
                from floorline.worlds.field import PASSAGE_RADIUS_M

                passage = max(robot_radius, PASSAGE_RADIUS_M)
            world = apply_appearance(world, style, int(seed), split, opts, passage)
            validate_world(world, world.source or "<world>", robot_radius)
            return world
    raise GenerationError(f"no valid {style} world for seed {seed} after 12 attempts")


def _try_generate(
    rng: np.random.Generator, style: str, split: str, name: str, robot_radius: float
) -> World | None:
    lay = _make_layout(style, rng)
    floors = textures_for_split("floor", split)
    wall_texs = textures_for_split("wall", split)
    thickness = _u(rng, 0.1, 0.15)
    walls = Walls(
        height=_u(rng, 2.4, 3.0),
        thickness=thickness,
        texture=wall_texs[int(rng.integers(len(wall_texs)))],
        segments=tuple(lay.segments()),
    )
    floor, lighting = floor_and_lighting(rng, floors)

    source = generated_asset_dir(name) / f"{name}.yaml"
    base = source.parent
    allowed = set(textures_for_split("object", split))
    weights = {k: w for k, w in _STYLE_KINDS[style].items() if k in allowed}
    kinds = sorted(weights)
    probs = np.array([weights[k] for k in kinds], dtype=float)
    probs /= probs.sum()
    for k in kinds:
        if k.startswith("mesh:"):
            for v in range(_MESH_VARIANTS):
                _write_atomic(base / "meshes" / f"{k[5:]}_{v}.obj", _mesh_obj(k[5:], v))

    ras = _Raster(-0.5, -0.5, lay.width + 0.5, lay.height + 0.5)
    for seg in walls.segments:
        ras.add(*ras.segment_field(seg, thickness / 2))
    # doors stay clear: a 0.9 m deep band through each gap
    for d in lay.doors:
        horiz = d[1] == d[3]
        x0, x1 = sorted((d[0], d[2]))
        y0, y1 = sorted((d[1], d[3]))
        if horiz:
            y0, y1 = y0 - 0.9, y1 + 0.9
        else:
            x0, x1 = x0 - 0.9, x1 + 0.9
        i0, j0 = ras.cell(x0, y0)
        i1, j1 = ras.cell(x1, y1)
        ras.reserved[max(i0, 0) : i1 + 1, max(j0, 0) : j1 + 1] = True

    obstacles: list[Obstacle] = []
    gap = 2 * robot_radius + 0.15  # leave a passage between objects most of the time

    def try_place(ob: Obstacle, gap_m: float) -> bool:
        prims = obstacle_primitives(ob, base)
        fields = [ras.prim_field(p) for p in prims]
        if not ras.fits(fields, gap_m):
            return False
        for f in fields:
            ras.add(*f)
        obstacles.append(ob)
        return True

    density = {"office": 0.09, "home": 0.1, "corridor": 0.12}[style]
    for rx0, ry0, rx1, ry1 in lay.rooms:
        area = (rx1 - rx0) * (ry1 - ry0)
        n = int(rng.poisson(density * area)) + 1
        for _ in range(n):
            kind = kinds[int(rng.choice(len(kinds), p=probs))]
            for _try in range(15):
                if kind in _WALL_KINDS and rng.uniform() < 0.8:
                    side = int(rng.integers(4))
                    yaw_deg = (0.0, 90.0, 180.0, 270.0)[side]  # local −y faces the wall
                    ob = _make_object(rng, kind, split, 0.0, 0.0, yaw_deg)
                    off = _half_depth(ob) + thickness / 2 + 0.03
                    if side == 0:  # bottom wall
                        x, y = _u(rng, rx0 + 0.8, rx1 - 0.8), ry0 + off
                    elif side == 1:  # right wall: local −y points to +x
                        x, y = rx1 - off, _u(rng, ry0 + 0.8, ry1 - 0.8)
                    elif side == 2:
                        x, y = _u(rng, rx0 + 0.8, rx1 - 0.8), ry1 - off
                    else:
                        x, y = rx0 + off, _u(rng, ry0 + 0.8, ry1 - 0.8)
                    ob = replace(ob, pose=(round(x, 3), round(y, 3), ob.pose[2]))
                    if try_place(ob, 0.02):  # against the wall: the final path check guards passability
                        break
                else:
                    x = _u(rng, rx0 + 0.4, rx1 - 0.4)
                    y = _u(rng, ry0 + 0.4, ry1 - 0.4)
                    ob = _make_object(rng, kind, split, x, y, _u(rng, -180, 180, 1))
                    if try_place(ob, gap):
                        break

    # start and goal: in the largest passable region, ≥ 5 m apart, with extra clearance
    clear = robot_radius + _MARGIN_M
    passable = ras.free(clear)
    lab, n_lab = ndimage.label(passable)
    if n_lab == 0:
        return None
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    main = lab == int(np.argmax(sizes))
    comfy = main & (ras.dist >= robot_radius + 0.3)
    ci, cj = np.nonzero(comfy)
    if len(ci) < 2:
        return None
    pick = rng.choice(len(ci), size=min(300, len(ci)), replace=False)
    px, py = ras.xy(ci[pick], cj[pick])
    pts = np.c_[px, py]
    dmat = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    far = max(MIN_START_GOAL_M, 0.6 * float(dmat.max()))
    pairs = np.argwhere(dmat >= far)
    if len(pairs) == 0:
        return None
    a, b = pairs[int(rng.integers(len(pairs)))]
    start_xy = (round(float(pts[a, 0]), 2), round(float(pts[a, 1]), 2))
    goal_xy = (round(float(pts[b, 0]), 2), round(float(pts[b, 1]), 2))

    # obstacles on or beside the straight route; each must leave start and goal connected
    n_route = int(rng.integers(1, 4))
    n_appear = 0
    route_kinds = [k for k in _ROUTE_KINDS if k in allowed]
    sg = np.subtract(goal_xy, start_xy)
    L = float(np.hypot(*sg))
    normal = np.array([-sg[1], sg[0]]) / L
    placed_route = 0
    for _ in range(n_route * 8):
        if placed_route >= n_route:
            break
        t = float(rng.uniform(0.25, 0.75))
        if t * L < 1.2 or (1 - t) * L < 1.2:
            continue
        p = np.asarray(start_xy) + t * sg + float(rng.uniform(-0.35, 0.35)) * normal
        kind = route_kinds[int(rng.integers(len(route_kinds)))]
        ob = _make_object(
            rng, kind, split, round(float(p[0]), 2), round(float(p[1]), 2), _u(rng, -180, 180, 1)
        )
        if rng.uniform() < 0.5 or (placed_route == n_route - 1 and n_appear == 0):
            ob = replace(ob, appear_s=_u(rng, 2.0, 12.0, 1))
        saved = ras.dist.copy()
        if not try_place(ob, 0.1):
            continue
        if not _connected(ras, clear, start_xy, goal_xy):
            ras.dist = saved
            obstacles.pop()
            continue
        placed_route += 1
        n_appear += ob.appear_s is not None

    if not _connected(ras, clear, start_xy, goal_xy):
        return None
    if n_appear == 0:
        # no route obstacle placed, or none that appears late: the world would not test what the
        # robot sees against what its plan knows; try again
        return None
    world = World(
        name=name,
        walls=walls,
        floor=floor,
        obstacles=tuple(obstacles),
        lighting=lighting,
        start=(start_xy[0], start_xy[1], math.radians(_u(rng, -180, 180, 1))),
        goal=goal_xy,
        prior_map=None,
        source=source,
    )
    for xy in (start_xy, goal_xy):
        if placement_problem(world, xy, robot_radius) is not None:
            return None
    validate_world(world, source, robot_radius)
    return world


def _connected(ras: _Raster, clearance: float, a: tuple, b: tuple) -> bool:
    lab, _ = ndimage.label(ras.free(clearance))
    ia, ja = ras.cell(*a)
    ib, jb = ras.cell(*b)
    return bool(lab[ia, ja] != 0 and lab[ia, ja] == lab[ib, jb])


def passable_grid(world: World, robot_radius: float = DEFAULT_ROBOT_RADIUS_M, res: float = GRID_RES_M):
    """(free mask, raster) of cells where a disc of ``robot_radius`` fits, for checks and tests.

    Includes every obstacle (also those with ``appear_s``) and every wall.
    """
    x0, y0, x1, y1 = world.bounds()
    ras = _Raster(x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5, res)
    for prim in world.primitives():
        ras.add(*ras.prim_field(prim))
    return ras.free(robot_radius), ras


def path_exists(world: World, robot_radius: float = DEFAULT_ROBOT_RADIUS_M, res: float = GRID_RES_M) -> bool:
    """True when the robot disc can move from start to goal on a ``res`` grid (4-connected)."""
    free, ras = passable_grid(world, robot_radius, res)
    lab, _ = ndimage.label(free)
    ia, ja = ras.cell(world.start[0], world.start[1])
    ib, jb = ras.cell(world.goal[0], world.goal[1])
    return bool(lab[ia, ja] != 0 and lab[ia, ja] == lab[ib, jb])
