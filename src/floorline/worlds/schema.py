"""The ``world.yaml`` schema (DESIGN §4.1) as frozen dataclasses, with validation and primitives.

World frame: ROS REP 103 ``map`` frame, x forward, y left, z up, metres; the floor is the plane z = 0.
YAML gives yaw angles in degrees (``pose: [x, y, yaw_deg]``, ``start: [x, y, yaw_deg]``); the
dataclasses hold radians. Every validation error names the file and the key path, e.g.
``world.yaml: obstacles[2].size: expected 3 numbers``.

Obstacles are decomposed into simulator-ready :class:`Primitive` parts by :func:`obstacle_primitives`
(furniture = several boxes/cylinders), walls into boxes by :func:`wall_primitives`. Both the simulator
and the top view use these, so what is drawn is what is simulated.

Relative paths (texture images, mesh files, the prior map) are kept in the dataclasses exactly as
written and resolved against the world file's folder with :meth:`World.resolve`.
"""

from __future__ import annotations

import functools
import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from floorline.worlds.errors import WorldError
from floorline.worlds.textures import is_builtin_texture

PRIMITIVE_SHAPES: tuple[str, ...] = ("box", "cylinder", "sphere", "capsule", "mesh")
#: Furniture made of primitives; ``size`` is the full (x, y, z) extent in the obstacle frame.
FURNITURE_SHAPES: tuple[str, ...] = (
    "table",
    "chair",
    "shelf",
    "sofa",
    "desk",
    "stool",
    "bed",
    "cabinet",
    "lamp",
    "bench",
    "pedestal",
    "coatstand",
)
SHAPES: tuple[str, ...] = PRIMITIVE_SHAPES + FURNITURE_SHAPES
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl")
DEFAULT_ROBOT_RADIUS_M = 0.2
DEFAULT_COLOR: tuple[float, float, float] = (0.6, 0.6, 0.6)

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


# ----------------------------------------------------------------------------------------------
# dataclasses
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Walls:
    """Wall segments: each a vertical slab ``thickness`` wide centred on the line (x0, y0)–(x1, y1), m."""

    height: float = 2.5
    thickness: float = 0.1
    texture: str = "plaster"
    segments: tuple[tuple[float, float, float, float], ...] = ()


@dataclass(frozen=True)
class Floor:
    """Floor appearance: ``texture`` repeats every ``tile_m`` metres (tiled in metres, not stretched)."""

    texture: str = "wood"
    tile_m: float = 1.0


@dataclass(frozen=True)
class Obstacle:
    """One obstacle standing on the floor; ``pose`` is (x, y, yaw_rad) of its centre in the world frame.

    ``size``: full (x, y, z) extents in m (box and furniture); ``radius``/``height`` in m (cylinder,
    capsule: total height including the caps; sphere: radius only); ``file``/``scale`` for meshes
    (OBJ/STL, mesh frame z up with z = 0 on the floor). ``appear_s``: the obstacle is absent until that
    many seconds into an episode (None = always present).
    """

    shape: str
    pose: Vec3
    size: Vec3 | None = None
    radius: float | None = None
    height: float | None = None
    color: Vec3 | None = None
    texture: str | None = None
    file: str | None = None
    scale: float = 1.0
    appear_s: float | None = None


@dataclass(frozen=True)
class Decal:
    """A flat patch on the floor (a rug, a sticker, a pasted object crop): drawn, never an obstacle.

    ``pose`` is (x, y, yaw_rad) of its centre, ``size`` its full (x, y) extent in m. It shows
    ``texture`` (stretched once over the patch) or else ``color``. Decals lie a few millimetres above
    the floor plane and count as floor: the camera sees them, the lidar, collision checks and the
    ground-truth floor mask treat them as drivable floor.
    """

    pose: Vec3
    size: Vec2
    color: Vec3 | None = None
    texture: str | None = None


@dataclass(frozen=True)
class Lighting:
    """A directional light: ``direction`` points from the scene *towards* the light (world frame).

    ``ambient``, ``diffuse``, ``specular`` are grey intensities in 0..1; ``shadows`` turns shadow maps on
    (about 2× render cost in large scenes, DESIGN §5.5).
    """

    direction: Vec3 = (1.0, 0.5, 2.0)
    ambient: float = 0.5
    diffuse: float = 0.6
    specular: float = 0.1
    shadows: bool = True


@dataclass(frozen=True)
class World:
    """A whole world; ``start`` is (x, y, yaw_rad), ``goal`` (x, y), both in the world frame (m).

    ``source`` is the file the world was loaded from (or the folder base for relative paths of a
    generated world); it takes no part in equality, so ``load_world(save_world(w))`` compares equal.
    """

    name: str
    walls: Walls | None
    floor: Floor
    obstacles: tuple[Obstacle, ...]
    lighting: Lighting
    start: Vec3
    goal: Vec2
    prior_map: Path | None = None
    source: Path | None = field(default=None, compare=False)
    #: Flat floor patches (drawn only; floor for every sensor and for the ground truth).
    decals: tuple[Decal, ...] = ()
    #: Seed of the builtin textures' variant (tint, tones, layout): worlds with equal texture names
    #: still look different.
    texture_seed: int = 0

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in this world are resolved against."""
        return self.source.parent if self.source is not None else Path.cwd()

    def resolve(self, ref: str | Path) -> Path:
        """Absolute path of a file reference written in the world (relative to the world file)."""
        p = Path(ref)
        return p if p.is_absolute() else self.base_dir / p

    def resolve_texture(self, texture: str | None) -> str | None:
        """A builtin texture name unchanged, an image path made absolute, None unchanged."""
        if texture is None or is_builtin_texture(texture):
            return texture
        return str(self.resolve(texture))

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the floor in m.

        The floor spans the walls (with their thickness) and the prior map's extent; a world with
        neither has a floor 1 m beyond its obstacles, start and goal.
        """
        xs: list[float] = []
        ys: list[float] = []
        if self.walls is not None and self.walls.segments:
            seg = np.asarray(self.walls.segments, dtype=float)
            h = self.walls.thickness / 2.0
            xs += [float(seg[:, [0, 2]].min()) - h, float(seg[:, [0, 2]].max()) + h]
            ys += [float(seg[:, [1, 3]].min()) - h, float(seg[:, [1, 3]].max()) + h]
        if self.prior_map is not None:
            m = _cached_map(self.resolve(self.prior_map))
            x0, y0, x1, y1 = m.extent()
            xs += [x0, x1]
            ys += [y0, y1]
        if not xs:
            pts = [self.start[:2], self.goal]
            for ob in self.obstacles:
                for prim in obstacle_primitives(ob, self.base_dir):
                    pts.extend(map(tuple, _footprint_points(prim)))
            arr = np.asarray(pts, dtype=float)
            return (
                float(arr[:, 0].min()) - 1.0,
                float(arr[:, 1].min()) - 1.0,
                float(arr[:, 0].max()) + 1.0,
                float(arr[:, 1].max()) + 1.0,
            )
        return (min(xs), min(ys), max(xs), max(ys))

    def primitives(self, include_walls: bool = True) -> list[Primitive]:
        """All parts of the world (walls first, then obstacles in order), paths resolved."""
        out: list[Primitive] = list(wall_primitives(self)) if include_walls else []
        for i, ob in enumerate(self.obstacles):
            out.extend(replace(p, source_index=i) for p in obstacle_primitives(ob, self.base_dir))
        return out


@dataclass(frozen=True)
class Primitive:
    """A simulator-ready solid in world coordinates (m, rad).

    ``pos`` is the centre (x, y, z) — for a mesh, where its frame's origin goes; ``yaw`` rotates about
    world z. Per kind:

    - ``box``: ``half_size`` (hx, hy, hz) in the box frame;
    - ``cylinder``: ``radius``, ``half_height`` (axis vertical);
    - ``capsule``: ``radius``, ``half_height`` of the cylindrical part (total height 2·(half_height + radius));
    - ``sphere``: ``radius``;
    - ``mesh``: ``file`` (OBJ/STL path; absolute when the primitive came with a base folder), ``scale``.

    ``color`` is RGB in 0..1; ``texture`` a builtin texture name, an image path, or None. ``appear_s``
    is copied from the obstacle (None = always there); ``source_index`` is the obstacle's index in
    ``World.obstacles`` (-1 for walls).
    """

    kind: str
    pos: Vec3
    yaw: float = 0.0
    half_size: Vec3 | None = None
    radius: float | None = None
    half_height: float | None = None
    file: str | None = None
    scale: float = 1.0
    color: Vec3 = DEFAULT_COLOR
    texture: str | None = None
    appear_s: float | None = None
    source_index: int = -1

    def footprint(self) -> np.ndarray | tuple[float, float, float]:
        """Floor footprint: an (N, 2) polygon (box, mesh: convex hull) or a circle (cx, cy, r)."""
        if self.kind in ("cylinder", "capsule", "sphere"):
            assert self.radius is not None
            return (self.pos[0], self.pos[1], self.radius)
        return _footprint_points(self)

    def z_range(self) -> tuple[float, float]:
        """(zmin, zmax) in m."""
        z = self.pos[2]
        if self.kind == "box":
            assert self.half_size is not None
            return (z - self.half_size[2], z + self.half_size[2])
        if self.kind == "cylinder":
            assert self.half_height is not None
            return (z - self.half_height, z + self.half_height)
        if self.kind == "capsule":
            assert self.half_height is not None and self.radius is not None
            return (z - self.half_height - self.radius, z + self.half_height + self.radius)
        if self.kind == "sphere":
            assert self.radius is not None
            return (z - self.radius, z + self.radius)
        v = mesh_vertices(self.file or "") * self.scale
        return (z + float(v[:, 2].min()), z + float(v[:, 2].max()))


# ----------------------------------------------------------------------------------------------
# primitives
# ----------------------------------------------------------------------------------------------
def _place(ob: Obstacle, local: Sequence[float]) -> Vec3:
    """Obstacle-frame (x, y, z) -> world (x, y, z)."""
    x, y, yaw = ob.pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * local[0] - s * local[1], y + s * local[0] + c * local[1], float(local[2]))


def obstacle_primitives(obstacle: Obstacle, base_dir: Path | None = None) -> list[Primitive]:
    """Decompose an obstacle into primitives in world coordinates.

    Furniture parts (obstacle frame x along ``size[0]``, y along ``size[1]``; "back" is at −y):
    table = top + 4 legs; desk = top + 2 side panels + modesty panel; chair = seat + 4 legs + back;
    stool = round seat + 3 legs; bench = board + 2 end slabs; shelf = 2 sides + back + 4 boards;
    cabinet = plinth + body; sofa = base + back + 2 arms; bed = frame + mattress + headboard;
    lamp = base disc + pole + shade; pedestal (a bistro table) = base disc + column + round top;
    coatstand = base disc + pole + hook ring. With ``base_dir``, relative texture/mesh paths become absolute.
    """
    ob = obstacle
    color = ob.color if ob.color is not None else DEFAULT_COLOR
    tex = ob.texture
    if (
        tex is not None
        and base_dir is not None
        and not is_builtin_texture(tex)
        and not Path(tex).is_absolute()
    ):
        tex = str(base_dir / tex)
    yaw = ob.pose[2]
    common: dict[str, Any] = {"color": color, "texture": tex, "appear_s": ob.appear_s}

    def box(cx: float, cy: float, cz: float, hx: float, hy: float, hz: float) -> Primitive:
        return Primitive("box", _place(ob, (cx, cy, cz)), yaw, half_size=(hx, hy, hz), **common)

    def cyl(cx: float, cy: float, cz: float, r: float, hh: float) -> Primitive:
        return Primitive("cylinder", _place(ob, (cx, cy, cz)), yaw, radius=r, half_height=hh, **common)

    shape = ob.shape
    if shape == "box":
        sx, sy, sz = _need(ob.size)
        return [box(0, 0, sz / 2, sx / 2, sy / 2, sz / 2)]
    if shape == "cylinder":
        r, h = _need(ob.radius), _need(ob.height)
        return [cyl(0, 0, h / 2, r, h / 2)]
    if shape == "capsule":
        r, h = _need(ob.radius), _need(ob.height)
        return [
            Primitive("capsule", _place(ob, (0, 0, h / 2)), yaw, radius=r, half_height=h / 2 - r, **common)
        ]
    if shape == "sphere":
        r = _need(ob.radius)
        return [Primitive("sphere", _place(ob, (0, 0, r)), yaw, radius=r, **common)]
    if shape == "mesh":
        f = _need(ob.file)
        if base_dir is not None and not Path(f).is_absolute():
            f = str(base_dir / f)
        return [Primitive("mesh", _place(ob, (0, 0, 0)), yaw, file=f, scale=ob.scale, **common)]

    sx, sy, sz = _need(ob.size)
    hx, hy = sx / 2, sy / 2
    if shape == "table":
        top = min(0.04, sz * 0.1)
        leg = min(0.03, hx * 0.2, hy * 0.2)
        lh = (sz - top) / 2
        parts = [box(0, 0, sz - top / 2, hx, hy, top / 2)]
        for ix in (-1, 1):
            for iy in (-1, 1):
                parts.append(box(ix * (hx - leg), iy * (hy - leg), lh, leg, leg, lh))
        return parts
    if shape == "desk":
        top = min(0.04, sz * 0.1)
        side = min(0.025, hx * 0.1)
        ph = (sz - top) / 2
        return [
            box(0, 0, sz - top / 2, hx, hy, top / 2),
            box(-(hx - side), 0, ph, side, hy, ph),
            box(hx - side, 0, ph, side, hy, ph),
            box(0, -(hy - side), sz * 0.55, hx - 2 * side, side, sz * 0.3),
        ]
    if shape == "chair":
        seat_z = 0.45 * sz / 0.9 if sz < 0.9 else 0.45
        seat_t = 0.04
        leg = min(0.02, hx * 0.15, hy * 0.15)
        lh = (seat_z - seat_t) / 2
        back_h = (sz - seat_z) / 2
        parts = [box(0, 0, seat_z - seat_t / 2, hx, hy, seat_t / 2)]
        for ix in (-1, 1):
            for iy in (-1, 1):
                parts.append(box(ix * (hx - leg), iy * (hy - leg), lh, leg, leg, lh))
        parts.append(box(0, -(hy - 0.02), seat_z + back_h, hx, 0.02, back_h))
        return parts
    if shape == "stool":
        r = min(hx, hy)
        seat_t = min(0.05, sz * 0.1)
        leg_r = max(0.012, r * 0.08)
        lh = (sz - seat_t) / 2
        parts = [cyl(0, 0, sz - seat_t / 2, r, seat_t / 2)]
        for k in range(3):
            a = 2 * math.pi * k / 3
            parts.append(cyl((r - leg_r) * math.cos(a), (r - leg_r) * math.sin(a), lh, leg_r, lh))
        return parts
    if shape == "bench":
        board = min(0.05, sz * 0.12)
        slab = min(0.04, hx * 0.1)
        sh = (sz - board) / 2
        return [
            box(0, 0, sz - board / 2, hx, hy, board / 2),
            box(-(hx - 2 * slab), 0, sh, slab, hy * 0.9, sh),
            box(hx - 2 * slab, 0, sh, slab, hy * 0.9, sh),
        ]
    if shape == "shelf":
        side = min(0.02, hx * 0.1)
        back = min(0.01, hy * 0.1)
        n_boards = 4
        parts = [
            box(-(hx - side), 0, sz / 2, side, hy, sz / 2),
            box(hx - side, 0, sz / 2, side, hy, sz / 2),
            box(0, -(hy - back), sz / 2, hx - 2 * side, back, sz / 2),
        ]
        for k in range(n_boards):
            z = 0.02 + k * (sz - 0.04) / (n_boards - 1)
            parts.append(box(0, 0, z, hx - 2 * side, hy - back, 0.015))
        return parts
    if shape == "cabinet":
        plinth = min(0.08, sz * 0.1)
        return [
            box(0, 0, plinth / 2, hx * 0.95, hy * 0.9, plinth / 2),
            box(0, 0, plinth + (sz - plinth) / 2, hx, hy, (sz - plinth) / 2),
        ]
    if shape == "sofa":
        base_h = 0.45 * sz
        arm_w = min(0.15, hx * 0.2)
        back_d = min(0.2, hy * 0.3)
        arm_h = 0.65 * sz
        return [
            box(0, back_d / 2, base_h / 2, hx - arm_w, hy - back_d / 2, base_h / 2),
            box(0, -(hy - back_d / 2), sz / 2, hx, back_d / 2, sz / 2),
            box(-(hx - arm_w / 2), back_d / 2, arm_h / 2, arm_w / 2, hy - back_d / 2, arm_h / 2),
            box(hx - arm_w / 2, back_d / 2, arm_h / 2, arm_w / 2, hy - back_d / 2, arm_h / 2),
        ]
    if shape == "bed":
        frame_h = 0.25 * sz
        matt_h = 0.25 * sz
        head_d = min(0.06, hy * 0.05)
        return [
            box(0, head_d, frame_h / 2, hx, hy - head_d, frame_h / 2),
            box(0, head_d, frame_h + matt_h / 2, hx * 0.97, (hy - head_d) * 0.97, matt_h / 2),
            box(0, -(hy - head_d / 2), sz / 2, hx, head_d / 2, sz / 2),
        ]
    if shape in ("lamp", "pedestal", "coatstand"):
        return _pole_on_base(shape, cyl, min(hx, hy), sz)
    raise WorldError(f"unknown shape {shape!r}")


def _pole_on_base(shape: str, cyl: Callable[..., Primitive], r: float, sz: float) -> list[Primitive]:
    """A flat base disc, a pole from it and one disc higher up, for the kinds built that way: a lamp
    (base at 0.6 r, shade of radius r on top), a pedestal table (a bistro table: base at 0.7 r,
    2.5 cm high, a round top) and a coat stand (base of radius r, a hook ring, as one disc, 15 cm
    below the top when it fits). Every base is lower than 5 cm, below any planar scan; ``r`` is the
    half of the smaller horizontal extent (m), ``sz`` the height (m)."""
    if shape == "lamp":
        base_r, base_t = r * 0.6, 0.03
        disc_h = min(0.3, sz * 0.25)
        pole_r, pole_h = max(0.012, r * 0.06), sz - base_t - disc_h
        disc_r, disc_z = r, sz - disc_h / 2
    elif shape == "pedestal":
        base_r, base_t = r * 0.7, 0.025
        disc_h = min(0.03, sz * 0.05)
        pole_r, pole_h = max(0.02, r * 0.1), sz - disc_h - base_t
        disc_r, disc_z = r, sz - disc_h / 2
    else:  # coatstand: the pole runs through the ring to the top
        base_r, base_t = r, min(0.03, sz * 0.1)
        disc_h = min(0.06, sz * 0.1)
        pole_r, pole_h = min(0.018, r * 0.5), sz - base_t
        disc_r, disc_z = r * 0.8, max(sz - 0.15 - disc_h / 2, base_t + disc_h / 2)
    return [
        cyl(0, 0, base_t / 2, base_r, base_t / 2),
        cyl(0, 0, base_t + pole_h / 2, pole_r, pole_h / 2),
        cyl(0, 0, disc_z, disc_r, disc_h / 2),
    ]


def wall_primitives(world: World) -> list[Primitive]:
    """Boxes for the wall segments (each lengthened by half a thickness at both ends so corners close)
    and, with a prior map, boxes along its occupied cells' outlines (see ``map_walls``)."""
    walls = world.walls if world.walls is not None else Walls()
    tex = world.resolve_texture(walls.texture)
    color = (0.85, 0.85, 0.82)
    hz = walls.height / 2
    out: list[Primitive] = []
    for x0, y0, x1, y1 in walls.segments:
        length = math.hypot(x1 - x0, y1 - y0)
        yaw = math.atan2(y1 - y0, x1 - x0)
        out.append(
            Primitive(
                "box",
                ((x0 + x1) / 2, (y0 + y1) / 2, hz),
                yaw,
                half_size=(length / 2 + walls.thickness / 2, walls.thickness / 2, hz),
                color=color,
                texture=tex,
            )
        )
    if world.prior_map is not None:
        from floorline.worlds.map_walls import map_walls

        for cx, cy, yaw, length, thick in map_walls(_cached_map(world.resolve(world.prior_map))):
            out.append(
                Primitive(
                    "box", (cx, cy, hz), yaw, half_size=(length / 2, thick / 2, hz), color=color, texture=tex
                )
            )
    return out


# ----------------------------------------------------------------------------------------------
# geometry helpers (footprints, distances)
# ----------------------------------------------------------------------------------------------
def _need(v: Any) -> Any:
    if v is None:
        raise WorldError("obstacle lacks a value its shape needs")
    return v


@functools.lru_cache(maxsize=64)
def _mesh_vertices_cached(path: str, mtime: float) -> np.ndarray:
    p = Path(path)
    if p.suffix.lower() == ".obj":
        verts = []
        for line in p.read_text().splitlines():
            if line.startswith("v "):
                verts.append([float(t) for t in line.split()[1:4]])
        arr = np.asarray(verts, dtype=float).reshape(-1, 3)
    else:
        arr = _stl_vertices(p)
    if len(arr) == 0:
        raise WorldError("mesh has no vertices", path=path)
    _check_solid(arr, path)
    return arr


def _check_solid(verts: np.ndarray, path: str) -> None:
    """MuJoCo compiles a mesh into its convex hull and inertia: it needs a solid, i.e. at least four
    vertices that are not coplanar (a 3-vertex OBJ passed here and then failed MuJoCo's compile)."""
    if not np.all(np.isfinite(verts)):
        raise WorldError("mesh has non-finite vertex coordinates", path=path)
    pts = np.unique(verts, axis=0)
    if len(pts) < 4:
        raise WorldError(f"mesh has {len(pts)} distinct vertices; a solid needs at least 4", path=path)
    centred = pts - pts.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    # Relative flatness: the thinnest extent against the largest (1e-6 of a 1 m mesh is 1 µm).
    if sv[2] <= 1e-6 * max(sv[0], 1e-12):
        raise WorldError("mesh vertices are coplanar (flat); MuJoCo needs a solid with volume", path=path)


def _stl_vertices(p: Path) -> np.ndarray:
    data = p.read_bytes()
    if data[:5].lower() == b"solid" and b"facet" in data[:400]:
        verts = [
            [float(t) for t in ln.split()[1:4]]
            for ln in data.decode(errors="replace").splitlines()
            if ln.strip().startswith("vertex")
        ]
        return np.asarray(verts, dtype=float).reshape(-1, 3)
    n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tri = np.frombuffer(data[84 : 84 + n * rec.itemsize], dtype=rec)
    return tri["v"].reshape(-1, 3).astype(float)


def mesh_vertices(path: str | Path) -> np.ndarray:
    """(N, 3) vertices of an OBJ or STL file in its own frame (cached by path and mtime)."""
    p = Path(path)
    try:
        return _mesh_vertices_cached(str(p), p.stat().st_mtime)
    except WorldError:
        raise
    except OSError as exc:
        raise WorldError(f"cannot read mesh ({exc.strerror})", path=p) from exc
    except (ValueError, IndexError) as exc:
        raise WorldError(f"not a readable OBJ/STL mesh ({exc})", path=p) from exc


def _convex_hull(pts: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain, counter-clockwise, no repeated end point."""
    pts = np.unique(np.round(pts, 9), axis=0)
    if len(pts) < 3:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1])


def _footprint_points(prim: Primitive) -> np.ndarray:
    """Polygon (N, 2) around the primitive's floor footprint (circles as 24-gons)."""
    c, s = math.cos(prim.yaw), math.sin(prim.yaw)
    R = np.array([[c, -s], [s, c]])
    if prim.kind == "box":
        assert prim.half_size is not None
        hx, hy = prim.half_size[0], prim.half_size[1]
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    elif prim.kind == "mesh":
        local = _convex_hull(mesh_vertices(prim.file or "")[:, :2] * prim.scale)
    else:
        assert prim.radius is not None
        a = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        return np.c_[prim.pos[0] + prim.radius * np.cos(a), prim.pos[1] + prim.radius * np.sin(a)]
    return local @ R.T + np.array(prim.pos[:2])


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    L2 = float(d @ d)
    t = 0.0 if L2 == 0 else float(np.clip((p - a) @ d / L2, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def _point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from p to a convex polygon (0 inside)."""
    n = len(poly)
    if n == 1:
        return float(np.linalg.norm(p - poly[0]))
    inside = True
    best = math.inf
    area2 = 0.0
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        area2 += a[0] * b[1] - b[0] * a[1]
    sign = 1.0 if area2 >= 0 else -1.0
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        best = min(best, _point_segment_distance(p, a, b))
        if sign * ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) < 0:
            inside = False
    return 0.0 if inside and n >= 3 else best


def primitive_distance(prim: Primitive, xy: Sequence[float]) -> float:
    """2D distance (m) from a floor point to the primitive's footprint (0 inside)."""
    p = np.asarray(xy, dtype=float)
    fp = prim.footprint()
    if isinstance(fp, tuple):
        return max(0.0, math.hypot(p[0] - fp[0], p[1] - fp[1]) - fp[2])
    return _point_polygon_distance(p, fp)


# ----------------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------------
_TOP_KEYS = ("name", "prior_map", "walls", "floor", "obstacles", "lighting", "start", "goal", "decals",
             "texture_seed")  # fmt: skip
_WALL_KEYS = ("height", "thickness", "texture", "segments")
_FLOOR_KEYS = ("texture", "tile_m")
_LIGHT_KEYS = ("direction", "ambient", "diffuse", "specular", "shadows")
_COMMON_OB_KEYS = ("shape", "pose", "color", "texture", "appear_s")
_SHAPE_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # shape: (required, optional) besides the common keys
    "box": (("size",), ()),
    "cylinder": (("radius", "height"), ()),
    "capsule": (("radius", "height"), ()),
    "sphere": (("radius",), ()),
    "mesh": (("file",), ("scale",)),
    **{f: (("size",), ()) for f in FURNITURE_SHAPES},
}


class _Ctx:
    """The file name and key path for error messages."""

    def __init__(self, source: str | Path) -> None:
        self.source = source

    def err(self, key: str, msg: str) -> WorldError:
        return WorldError(msg, path=self.source, field=key or None)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _num(ctx: _Ctx, key: str, v: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if not _is_num(v):
        raise ctx.err(key, f"expected a number, got {v!r}")
    if positive and v <= 0:
        raise ctx.err(key, f"must be positive, got {v!r}")
    if nonneg and v < 0:
        raise ctx.err(key, f"must be >= 0, got {v!r}")
    return float(v)


def _nums(
    ctx: _Ctx, key: str, v: Any, n: int | tuple[int, ...], *, positive: bool = False
) -> tuple[float, ...]:
    counts = (n,) if isinstance(n, int) else n
    want = " or ".join(str(c) for c in counts)
    if not isinstance(v, list | tuple) or len(v) not in counts or not all(_is_num(x) for x in v):
        raise ctx.err(key, f"expected {want} numbers, got {v!r}")
    if positive and any(x <= 0 for x in v):
        raise ctx.err(key, f"all values must be positive, got {v!r}")
    return tuple(float(x) for x in v)


def _str(ctx: _Ctx, key: str, v: Any) -> str:
    if not isinstance(v, str) or not v:
        raise ctx.err(key, f"expected a non-empty string, got {v!r}")
    return v


def _mapping(ctx: _Ctx, key: str, v: Any, allowed: Sequence[str]) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ctx.err(key, f"expected a mapping, got {type(v).__name__}")
    prefix = f"{key}." if key else ""
    for k in v:
        if k not in allowed:
            raise ctx.err(f"{prefix}{k}", f"unknown key (valid: {', '.join(allowed)})")
    return v


def _texture(ctx: _Ctx, key: str, v: Any, base: Path | None) -> str:
    name = _str(ctx, key, v)
    if is_builtin_texture(name):
        return name
    if base is not None:
        p = Path(name) if Path(name).is_absolute() else base / name
        if not p.is_file():
            raise ctx.err(key, f"{name!r} is neither a builtin texture nor an image file (looked for {p})")
    return name


def _color(ctx: _Ctx, key: str, v: Any) -> Vec3:
    c = _nums(ctx, key, v, 3)
    if any(x < 0 or x > 1 for x in c):
        raise ctx.err(key, f"RGB values must lie in 0..1, got {v!r}")
    return (c[0], c[1], c[2])


def _parse_obstacle(ctx: _Ctx, key: str, d: Any, base: Path | None) -> Obstacle:
    if not isinstance(d, dict):
        raise ctx.err(key, f"expected a mapping, got {type(d).__name__}")
    if "shape" not in d:
        raise ctx.err(f"{key}.shape", "missing")
    shape = _str(ctx, f"{key}.shape", d["shape"])
    if shape not in _SHAPE_KEYS:
        raise ctx.err(f"{key}.shape", f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
    req, opt = _SHAPE_KEYS[shape]
    _mapping(ctx, key, d, _COMMON_OB_KEYS + req + opt)
    for k in (*req, "pose"):
        if k not in d:
            raise ctx.err(f"{key}.{k}", f"missing (shape {shape} needs {', '.join((*req, 'pose'))})")
    px, py, yaw_deg = _nums(ctx, f"{key}.pose", d["pose"], 3)
    kw: dict[str, Any] = {"shape": shape, "pose": (px, py, math.radians(yaw_deg))}
    if "size" in d:
        s = _nums(ctx, f"{key}.size", d["size"], 3, positive=True)
        kw["size"] = (s[0], s[1], s[2])
    if "radius" in d:
        kw["radius"] = _num(ctx, f"{key}.radius", d["radius"], positive=True)
    if "height" in d:
        kw["height"] = _num(ctx, f"{key}.height", d["height"], positive=True)
        if shape == "capsule" and kw["height"] < 2 * kw["radius"]:
            raise ctx.err(
                f"{key}.height", f"a capsule's height must be at least 2·radius ({2 * kw['radius']})"
            )
    if "color" in d:
        kw["color"] = _color(ctx, f"{key}.color", d["color"])
    if "texture" in d:
        kw["texture"] = _texture(ctx, f"{key}.texture", d["texture"], base)
    if "appear_s" in d and d["appear_s"] is not None:
        kw["appear_s"] = _num(ctx, f"{key}.appear_s", d["appear_s"], nonneg=True)
    if "scale" in d:
        kw["scale"] = _num(ctx, f"{key}.scale", d["scale"], positive=True)
    if shape == "mesh":
        f = _str(ctx, f"{key}.file", d["file"])
        if Path(f).suffix.lower() not in MESH_SUFFIXES:
            raise ctx.err(f"{key}.file", f"mesh must be OBJ or STL, got {f!r}")
        if base is not None:
            p = Path(f) if Path(f).is_absolute() else base / f
            if not p.is_file():
                raise ctx.err(f"{key}.file", f"mesh file not found: {p}")
            try:
                mesh_vertices(p)
            except WorldError as exc:
                raise ctx.err(f"{key}.file", str(exc)) from exc
        kw["file"] = f
    return Obstacle(**kw)


def world_from_dict(data: Any, source: str | Path = "<world>", base_dir: Path | None = None) -> World:
    """Build a :class:`World` from a parsed ``world.yaml`` mapping (files checked under ``base_dir``)."""
    ctx = _Ctx(source)
    if data is None:
        data = {}
    d = _mapping(ctx, "", data, _TOP_KEYS)
    name = _str(ctx, "name", d["name"]) if "name" in d else (Path(str(source)).stem or "world")

    prior_map = None
    if d.get("prior_map") is not None:
        pm = _str(ctx, "prior_map", d["prior_map"])
        if base_dir is not None:
            p = Path(pm) if Path(pm).is_absolute() else base_dir / pm
            if not p.is_file():
                raise ctx.err("prior_map", f"map file not found: {p}")
        prior_map = Path(pm)

    walls = None
    if d.get("walls") is not None:
        w = _mapping(ctx, "walls", d["walls"], _WALL_KEYS)
        kw: dict[str, Any] = {}
        if "height" in w:
            kw["height"] = _num(ctx, "walls.height", w["height"], positive=True)
        if "thickness" in w:
            kw["thickness"] = _num(ctx, "walls.thickness", w["thickness"], positive=True)
        if "texture" in w:
            kw["texture"] = _texture(ctx, "walls.texture", w["texture"], base_dir)
        segs = w.get("segments", [])
        if not isinstance(segs, list):
            raise ctx.err("walls.segments", f"expected a list of [x0, y0, x1, y1], got {segs!r}")
        parsed = []
        for i, s in enumerate(segs):
            x0, y0, x1, y1 = _nums(ctx, f"walls.segments[{i}]", s, 4)
            if x0 == x1 and y0 == y1:
                raise ctx.err(f"walls.segments[{i}]", "segment has zero length")
            parsed.append((x0, y0, x1, y1))
        if not parsed and prior_map is None:
            raise ctx.err("walls.segments", "no segments (and no prior_map to take walls from)")
        walls = Walls(segments=tuple(parsed), **kw)

    floor = Floor()
    if d.get("floor") is not None:
        f = _mapping(ctx, "floor", d["floor"], _FLOOR_KEYS)
        kw = {}
        if "texture" in f:
            kw["texture"] = _texture(ctx, "floor.texture", f["texture"], base_dir)
        if "tile_m" in f:
            kw["tile_m"] = _num(ctx, "floor.tile_m", f["tile_m"], positive=True)
        floor = Floor(**kw)

    obs_raw = d.get("obstacles") or []
    if not isinstance(obs_raw, list):
        raise ctx.err("obstacles", f"expected a list, got {type(obs_raw).__name__}")
    obstacles = tuple(_parse_obstacle(ctx, f"obstacles[{i}]", o, base_dir) for i, o in enumerate(obs_raw))

    lighting = Lighting()
    if d.get("lighting") is not None:
        li = _mapping(ctx, "lighting", d["lighting"], _LIGHT_KEYS)
        kw = {}
        if "direction" in li:
            v = _nums(ctx, "lighting.direction", li["direction"], 3)
            if not any(v):
                raise ctx.err("lighting.direction", "must not be the zero vector")
            kw["direction"] = v
        for k in ("ambient", "diffuse", "specular"):
            if k in li:
                val = _num(ctx, f"lighting.{k}", li[k], nonneg=True)
                if val > 1:
                    raise ctx.err(f"lighting.{k}", f"must lie in 0..1, got {val}")
                kw[k] = val
        if "shadows" in li:
            if not isinstance(li["shadows"], bool):
                raise ctx.err("lighting.shadows", f"expected true or false, got {li['shadows']!r}")
            kw["shadows"] = li["shadows"]
        lighting = Lighting(**kw)

    decals = _parse_decals(ctx, d.get("decals"), base_dir)
    texture_seed = 0
    if d.get("texture_seed") is not None:
        ts = d["texture_seed"]
        if isinstance(ts, bool) or not isinstance(ts, int) or ts < 0:
            raise ctx.err("texture_seed", f"expected a non-negative integer, got {ts!r}")
        texture_seed = ts

    for k in ("start", "goal"):
        if k not in d:
            raise ctx.err(k, "missing")
    sx, sy, syaw = _nums(ctx, "start", d["start"], 3)
    gx, gy = _nums(ctx, "goal", d["goal"], 2)
    src = Path(source) if source != "<world>" else None
    return World(
        name=name,
        walls=walls,
        floor=floor,
        obstacles=obstacles,
        lighting=lighting,
        start=(sx, sy, math.radians(syaw)),
        goal=(gx, gy),
        prior_map=prior_map,
        source=src,
        decals=decals,
        texture_seed=texture_seed,
    )


def _parse_decals(ctx: _Ctx, raw: Any, base: Path | None) -> tuple[Decal, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ctx.err("decals", f"expected a list, got {type(raw).__name__}")
    out = []
    for i, d in enumerate(raw):
        key = f"decals[{i}]"
        if not isinstance(d, dict):
            raise ctx.err(key, f"expected a mapping, got {type(d).__name__}")
        _mapping(ctx, key, d, ("pose", "size", "color", "texture"))
        for k in ("pose", "size"):
            if k not in d:
                raise ctx.err(f"{key}.{k}", "missing")
        px, py, yaw_deg = _nums(ctx, f"{key}.pose", d["pose"], 3)
        sx, sy = _nums(ctx, f"{key}.size", d["size"], 2, positive=True)
        color = _color(ctx, f"{key}.color", d["color"]) if "color" in d else None
        tex = _texture(ctx, f"{key}.texture", d["texture"], base) if "texture" in d else None
        out.append(Decal((px, py, math.radians(yaw_deg)), (sx, sy), color, tex))
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# validation of start / goal
# ----------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _cached_map_inner(path: str, mtime: float) -> Any:
    from floorline.io.map_server import load_map

    return load_map(path)


def _cached_map(path: Path) -> Any:
    try:
        mtime = path.stat().st_mtime
    except OSError as exc:
        raise WorldError("prior map not found", path=path) from exc
    return _cached_map_inner(str(path), mtime)


def prior_map_of(world: World):
    """The world's prior map as an ``OccupancyMap`` (cached), or None."""
    if world.prior_map is None:
        return None
    return _cached_map(world.resolve(world.prior_map))


def placement_problem(
    world: World, xy: Sequence[float], robot_radius: float = DEFAULT_ROBOT_RADIUS_M
) -> str | None:
    """Why a robot disc of ``robot_radius`` (m) cannot stand at ``xy``, or None when it can.

    Checks: inside the floor bounds; clear of wall slabs; clear of every obstacle footprint (including
    those that appear later); with a prior map, no occupied or unknown cell under the disc.
    """
    p = np.asarray(xy, dtype=float)
    x0, y0, x1, y1 = world.bounds()
    # with walls or a map, the checks below keep the disc inside; otherwise the bounds must hold it
    has_walls = world.walls is not None and bool(world.walls.segments)
    r_in = 0.0 if has_walls or world.prior_map is not None else robot_radius
    if not (x0 + r_in <= p[0] <= x1 - r_in and y0 + r_in <= p[1] <= y1 - r_in):
        return f"({p[0]:g}, {p[1]:g}) is off the floor (bounds {x0:g}..{x1:g} × {y0:g}..{y1:g} m, robot radius {robot_radius:g} m)"
    if world.walls is not None:
        half = world.walls.thickness / 2
        for i, (a0, b0, a1, b1) in enumerate(world.walls.segments):
            dist = _point_segment_distance(p, np.array([a0, b0]), np.array([a1, b1]))
            if dist < half + robot_radius:
                return f"({p[0]:g}, {p[1]:g}) is inside wall walls.segments[{i}] (clearance {dist - half:.3f} m < robot radius {robot_radius:g} m)"
    for i, ob in enumerate(world.obstacles):
        for prim in obstacle_primitives(ob, world.base_dir):
            dist = primitive_distance(prim, p)
            if dist < robot_radius:
                return f"({p[0]:g}, {p[1]:g}) is inside obstacles[{i}] ({ob.shape}, clearance {dist:.3f} m < robot radius {robot_radius:g} m)"
    if world.prior_map is not None:
        m = _cached_map(world.resolve(world.prior_map))
        r_cells = math.ceil(robot_radius / m.resolution)
        ci, cj = m.world_to_cell(p[0], p[1])
        ii, jj = np.mgrid[-r_cells : r_cells + 1, -r_cells : r_cells + 1]
        disc = ii**2 + jj**2 <= (robot_radius / m.resolution) ** 2
        rows = ci + ii[disc]
        cols = cj + jj[disc]
        h, w = m.data.shape
        if rows.min() < 0 or cols.min() < 0 or rows.max() >= h or cols.max() >= w:
            return f"({p[0]:g}, {p[1]:g}) is off the prior map"
        vals = m.data[rows, cols]
        if (vals == 100).any():
            return f"({p[0]:g}, {p[1]:g}) touches occupied cells of the prior map"
        if (vals < 0).any():
            return f"({p[0]:g}, {p[1]:g}) touches unknown cells of the prior map"
    return None


def validate_world(
    world: World, source: str | Path = "<world>", robot_radius: float = DEFAULT_ROBOT_RADIUS_M
) -> None:
    """Raise :class:`WorldError` naming ``start`` or ``goal`` when the robot cannot stand there."""
    for key, xy in (("start", world.start[:2]), ("goal", world.goal)):
        why = placement_problem(world, xy, robot_radius)
        if why is not None:
            raise WorldError(why, path=source, field=key)
    d = math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
    if d < robot_radius:
        # Else the planner said only "xy: need at least two distinct waypoints" (issue 12).
        raise WorldError(
            f"the goal {list(world.goal)} is {d:.3g} m from the start: it must be at least the robot "
            f"radius ({robot_radius} m) away",
            path=source,
            field="goal",
        )


# ----------------------------------------------------------------------------------------------
# load / save
# ----------------------------------------------------------------------------------------------
def load_world(path: str | Path, robot_radius: float = DEFAULT_ROBOT_RADIUS_M) -> World:
    """Read and validate ``world.yaml``; errors name the file and the key path."""
    path = Path(path)
    if not path.is_file():
        raise WorldError("world file not found", path=path)
    from floorline.io.yamlerr import yaml_problem

    try:
        data = yaml.safe_load(path.read_text())
    except UnicodeDecodeError as exc:
        raise WorldError("not a text file (binary data, not world YAML)", path=path) from exc
    except yaml.YAMLError as exc:
        raise WorldError(f"not valid YAML ({yaml_problem(exc)})", path=path) from exc
    world = world_from_dict(data, source=path, base_dir=path.parent)
    validate_world(world, path, robot_radius)
    return world


def _deg(rad: float) -> float:
    """Degrees whose ``math.radians`` is exactly ``rad`` (shortest such decimal), so saving is lossless."""
    d = math.degrees(rad)
    for digits in range(0, 17):
        cand = round(d, digits)
        if math.radians(cand) == rad:
            return float(cand)
    for step in range(1, 64):
        for cand in (d + step * math.ulp(d), d - step * math.ulp(d)):
            if math.radians(cand) == rad:
                return cand
    return d


def world_to_dict(world: World) -> dict[str, Any]:
    """The YAML mapping of a world (degrees in poses and start), defaults included."""
    out: dict[str, Any] = {"name": world.name}
    if world.prior_map is not None:
        out["prior_map"] = str(world.prior_map)
    if world.walls is not None:
        w = world.walls
        out["walls"] = {
            "height": w.height,
            "thickness": w.thickness,
            "texture": w.texture,
            "segments": [list(s) for s in w.segments],
        }
    out["floor"] = {"texture": world.floor.texture, "tile_m": world.floor.tile_m}
    obs = []
    for ob in world.obstacles:
        o: dict[str, Any] = {"shape": ob.shape}
        if ob.size is not None:
            o["size"] = list(ob.size)
        if ob.radius is not None:
            o["radius"] = ob.radius
        if ob.height is not None:
            o["height"] = ob.height
        if ob.file is not None:
            o["file"] = ob.file
        if ob.shape == "mesh":
            o["scale"] = ob.scale
        o["pose"] = [ob.pose[0], ob.pose[1], _deg(ob.pose[2])]
        if ob.color is not None:
            o["color"] = list(ob.color)
        if ob.texture is not None:
            o["texture"] = ob.texture
        if ob.appear_s is not None:
            o["appear_s"] = ob.appear_s
        obs.append(o)
    out["obstacles"] = obs
    li = world.lighting
    out["lighting"] = {
        "direction": list(li.direction),
        "ambient": li.ambient,
        "diffuse": li.diffuse,
        "specular": li.specular,
        "shadows": li.shadows,
    }
    out["start"] = [world.start[0], world.start[1], _deg(world.start[2])]
    out["goal"] = list(world.goal)
    if world.decals:  # optional keys: written only when used, so older files stay as they were
        out["decals"] = [
            {"pose": [dc.pose[0], dc.pose[1], _deg(dc.pose[2])], "size": list(dc.size)}
            | ({"color": list(dc.color)} if dc.color is not None else {})
            | ({"texture": dc.texture} if dc.texture is not None else {})
            for dc in world.decals
        ]
    if world.texture_seed:
        out["texture_seed"] = world.texture_seed
    return out


def _referenced_files(world: World) -> list[str]:
    """Relative file references of a world (texture images, meshes, prior map and its image)."""
    refs: list[str] = []
    texs = (
        [world.floor.texture]
        + ([world.walls.texture] if world.walls else [])
        + [o.texture for o in world.obstacles if o.texture]
        + [dc.texture for dc in world.decals if dc.texture]
    )
    refs += [t for t in texs if not is_builtin_texture(t)]
    refs += [o.file for o in world.obstacles if o.file]
    if world.prior_map is not None:
        refs.append(str(world.prior_map))
        try:
            img = yaml.safe_load(world.resolve(world.prior_map).read_text()).get("image")
        except (OSError, yaml.YAMLError, AttributeError):
            img = None
        if isinstance(img, str):
            refs.append(str(Path(world.prior_map).parent / img))
    return [r for r in refs if not Path(r).is_absolute()]


def save_world(world: World, path: str | Path) -> Path:
    """Write ``world.yaml`` (atomically); relative files the world uses are copied beside it when
    it is saved to another folder than its source, so the saved world is self-contained."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if world.source is not None:
        src_dir = world.base_dir.resolve()
        dst_dir = path.parent.resolve()
        if src_dir != dst_dir:
            for ref in _referenced_files(world):
                src = src_dir / ref
                dst = dst_dir / ref
                if src.is_file() and (not dst.is_file() or dst.read_bytes() != src.read_bytes()):
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
    text = yaml.safe_dump(world_to_dict(world), sort_keys=False, default_flow_style=None, width=120)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(f"# floorline world (DESIGN §4.1): poses [x, y, yaw_deg], metres\n{text}")
    tmp.replace(path)
    return path


def with_source(world: World, source: Path | None) -> World:
    """A copy of ``world`` whose relative paths resolve against ``source``'s folder."""
    return replace(world, source=source)
