"""Build a MuJoCo model (via ``MjSpec``) of a world and a rig.

Layout of the model:

- the floor: one plane geom (geom group 1, left out of lidar rays) spanning ``World.bounds()``, its
  texture tiled every ``Floor.tile_m`` metres;
- decals (``World.decals``): thin boxes whose top is ``DECAL_TOP_M`` above the floor, in the floor's
  geom group (so lidar rays pass over them) and counted as floor by the ground truth
  (``SceneInfo.floor_geoms``); they are no primitives, so collision checks ignore them;
- walls and obstacles from :func:`~floorline.worlds.schema.wall_primitives` /
  :func:`~floorline.worlds.schema.obstacle_primitives` (geom group 0). Textured boxes become box
  *meshes* with texture coordinates in metres: MuJoCo's generated coordinates on box faces do not
  tile uniformly (measured: a 2 × 3 × 1.5 m box shows a different period on each face), while
  explicit UVs make a texture repeat every ``tile`` metres on every face. Other textured shapes use
  MuJoCo's uniform mapping;
- obstacles with ``appear_s`` hang on their own mocap body so they can be moved out of the world
  (far below the floor) until they appear; everything else is static;
- the robot: a mocap body (kinematic, no geoms) at ``base_link`` carrying the camera at
  ``rig.camera.T_base_optical()`` with the rig's exact pinhole intrinsics;
- one directional light from ``World.lighting`` (diffuse, specular, shadows) plus the world's ambient
  level on MuJoCo's headlight (its diffuse and specular set to zero).

MuJoCo cameras look along −z with +y up; the optical frame looks along +z with +y down, so
``R_base_mjcam = R_base_optical · diag(1, −1, −1)``. Intrinsics go in as ``focal_pixel`` /
``principal_pixel`` / ``resolution``; ``principal_pixel`` is the offset of the image centre from the
principal point, ``((W−1)/2 − cx, (H−1)/2 − cy)`` in OpenCV's pixel-centre convention (sign measured
on MuJoCo 4.0.1 against :func:`floorline.geometry.camera.project_world`, see tests/sim).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from floorline.rig import RigConfig
from floorline.sim.errors import SimError, SimInputError
from floorline.worlds.schema import Primitive, World, obstacle_primitives, wall_primitives
from floorline.worlds.textures import is_builtin_texture

#: Metres one repeat of a wall texture covers (the world file gives no scale for walls).
WALL_TILE_M = 1.0
#: Metres one repeat of an obstacle texture covers.
OBSTACLE_TILE_M = 0.5
#: Pixels of each (square) texture image generated from a builtin name.
TEXTURE_SIZE = 256
#: Where obstacles wait before they appear (m, world z): far below the floor, out of every ray.
HIDDEN_Z = -1000.0
FLOOR_GROUP = 1
SOLID_GROUP = 0
# MuJoCo's uniform texture mapping on planes repeats the image texrepeat times per 2 m (measured on
# 4.0.1; tests/sim checks the rendered period), so one repeat per tile_m needs texrepeat = 2 / tile_m.
_PLANE_REPEAT_PER_M = 2.0
_NEAR_M = 0.01  # near clip plane (m): obstacles closer than the robot radius still render
#: Height (m) of a decal's top face above the floor: enough depth-buffer separation from the plane at
#: 10 m range (24-bit depth, near plane 1 cm: about 0.6 mm resolution there), flat for any robot.
DECAL_TOP_M = 0.003


@dataclass
class SceneInfo:
    """Ids the simulator needs after compiling."""

    model: mujoco.MjModel
    floor_geom: int
    robot_body: int
    robot_mocap: int
    camera: int
    #: obstacle index -> mocap index of the body that carries it (only obstacles with appear_s)
    appear_mocap: dict[int, int] = field(default_factory=dict)
    #: obstacle index -> appear_s
    appear_s: dict[int, float] = field(default_factory=dict)
    #: obstacle index -> (mocap body) rest position (world), restored when it appears
    appear_pos: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    primitives: list[Primitive] = field(default_factory=list)
    #: geom id -> obstacle index (``World.obstacles``); -1 for walls, -2 for the floor and decals
    geom_obstacle: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: geom ids that are floor for the ground truth: the floor plane and every decal
    floor_geoms: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _quat_from_mat(R: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def box_mesh_with_uv(
    hx: float, hy: float, hz: float, tile_m: float
) -> tuple[list[float], list[int], list[float]]:
    """A box mesh centred at the origin (24 vertices, 12 outward triangles) with UVs in metres / tile.

    Each face's u runs along its first in-plane axis (x, or y on x faces) and v along the second (z on
    side faces) measured from the box's bottom, so textures line up with the floor on every face.
    """
    hs = np.array([hx, hy, hz], dtype=float)
    verts: list[NDArray[np.float64]] = []
    uv: list[tuple[float, float]] = []
    faces: list[int] = []
    for a, (b, c) in ((0, (1, 2)), (1, (0, 2)), (2, (0, 1))):
        for sgn in (-1.0, 1.0):
            base = len(verts)
            for sb, sc in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[a], p[b], p[c] = sgn * hs[a], sb * hs[b], sc * hs[c]
                verts.append(p)
                # Bottom-anchored v on side faces: bricks and panels start at the floor.
                vcoord = (p[c] + hs[c]) if c == 2 else p[c]
                uv.append((p[b] / tile_m, vcoord / tile_m))
            n = np.zeros(3)
            n[a] = sgn
            e1, e2 = verts[base + 1] - verts[base], verts[base + 2] - verts[base]
            if np.dot(np.cross(e1, e2), n) > 0:
                faces += [base, base + 1, base + 2, base, base + 2, base + 3]
            else:
                faces += [base, base + 2, base + 1, base, base + 3, base + 2]
    return np.asarray(verts).ravel().tolist(), faces, np.asarray(uv).ravel().tolist()


class _Textures:
    """Adds each texture (builtin name or image path) once, with one material per (texture, repeat)."""

    def __init__(self, spec: mujoco.MjSpec, seed: int) -> None:
        self.spec = spec
        self.seed = seed
        self.tex: dict[str, str] = {}
        self.mat: dict[tuple[object, ...], str] = {}

    def _image(self, name: str) -> NDArray[np.uint8]:
        if is_builtin_texture(name):
            from floorline.worlds.textures import texture_image

            kw: dict[str, int] = {"size": TEXTURE_SIZE}
            if "seed" in inspect.signature(texture_image).parameters:
                kw["seed"] = self.seed
            img = np.asarray(texture_image(name, **kw))
        else:
            from PIL import Image, UnidentifiedImageError

            try:
                with Image.open(name) as im:
                    img = np.asarray(im.convert("RGB"))
            except (OSError, UnidentifiedImageError) as exc:
                raise SimInputError(f"cannot read texture image ({exc})", path=name, field="texture") from exc
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise SimInputError(f"texture must be HxWx3 uint8, got {img.shape} {img.dtype}", path=name)
        return img

    def texture(self, name: str) -> str:
        if name not in self.tex:
            img = self._image(name)
            t = self.spec.add_texture()
            t.name = f"tex{len(self.tex)}"
            t.type = mujoco.mjtTexture.mjTEXTURE_2D
            t.height, t.width = int(img.shape[0]), int(img.shape[1])
            t.nchannel = 3
            t.data = np.ascontiguousarray(img).tobytes()
            self.tex[name] = t.name
        return self.tex[name]

    def material(
        self,
        rgba: tuple[float, ...],
        texture: str | None = None,
        repeat: float = 1.0,
        uniform: bool = False,
        specular: float = 0.3,
    ) -> str:
        key = (rgba, texture, repeat, uniform, specular)
        if key not in self.mat:
            m = self.spec.add_material()
            m.name = f"mat{len(self.mat)}"
            m.rgba = list(rgba)
            m.specular = specular
            m.shininess = 0.2
            if texture is not None:
                m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = self.texture(texture)
                m.texrepeat = [repeat, repeat]
                m.texuniform = uniform
            self.mat[key] = m.name
        return self.mat[key]


def build_scene(world: World, rig: RigConfig, *, shadows: bool, seed: int = 0) -> SceneInfo:
    """Compile ``world`` with ``rig`` mounted on a kinematic robot; see the module docstring."""
    spec = mujoco.MjSpec()
    spec.modelname = world.name or "world"
    cam = rig.camera
    spec.visual.global_.offwidth = max(int(cam.width), 64)
    spec.visual.global_.offheight = max(int(cam.height), 64)
    # The ambient term goes on the headlight (diffuse and specular off, so it adds no direction):
    # MuJoCo's shadow test darkens a shadow-casting light's ambient term too, which would leave
    # shadowed faces pitch black.
    spec.visual.headlight.active = 1
    spec.visual.headlight.ambient = [float(world.lighting.ambient)] * 3
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]

    xmin, ymin, xmax, ymax = world.bounds()
    cx, cy = (xmin + xmax) / 2.0, (ymin + ymax) / 2.0
    hx, hy = max((xmax - xmin) / 2.0, 0.05), max((ymax - ymin) / 2.0, 0.05)
    # stat.extent scales the clip planes and the directional light's shadow box: set it from the
    # floor, not from MuJoCo's guess (which includes obstacles parked at HIDDEN_Z).
    extent = max(math.hypot(hx, hy), 1.0)
    spec.stat.extent = extent
    spec.stat.center = [cx, cy, 1.0]
    spec.visual.map.znear = _NEAR_M / extent
    spec.visual.map.zfar = max(4.0 * extent, 60.0) / extent
    spec.visual.map.shadowclip = 1.5
    # A 2048² shadow map instead of MuJoCo's 4096²: under OSMesa the shadow pass dominated the frame
    # (measured on an office world, loaded 2-core machine: 120 ms -> 46 ms per RGB frame).
    spec.visual.quality.shadowsize = 2048

    # the world's own texture variant; ``seed`` offsets it (0 keeps the world's look)
    tex = _Textures(spec, int(world.texture_seed) + int(seed))

    # --- floor -------------------------------------------------------------------------------
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [hx, hy, 0.25]
    floor.pos = [cx, cy, 0.0]
    floor.group = FLOOR_GROUP
    floor.contype = floor.conaffinity = 0
    tile = float(world.floor.tile_m)
    floor.material = tex.material(
        (1.0, 1.0, 1.0, 1.0),
        world.resolve_texture(world.floor.texture),
        repeat=_PLANE_REPEAT_PER_M / tile,
        uniform=True,
        specular=0.1,
    )

    # --- decals: flat floor patches ---------------------------------------------------------
    decal_meshes: dict[tuple[object, ...], str] = {}
    for k, dc in enumerate(world.decals):
        g = spec.worldbody.add_geom()
        g.name = f"decal{k}"
        g.group = FLOOR_GROUP
        g.contype = g.conaffinity = 0
        dhx, dhy, dhz = float(dc.size[0]) / 2.0, float(dc.size[1]) / 2.0, DECAL_TOP_M / 3.0
        g.pos = [float(dc.pose[0]), float(dc.pose[1]), DECAL_TOP_M - dhz]
        g.quat = _yaw_quat(float(dc.pose[2]))
        texture = world.resolve_texture(dc.texture)
        if texture is not None:
            # the image once over the patch's longer side (a crop keeps its aspect)
            span = 2.0 * max(dhx, dhy)
            key = ("decal", round(dhx, 6), round(dhy, 6), round(span, 6))
            if key not in decal_meshes:
                m = spec.add_mesh()
                m.name = f"decalmesh{len(decal_meshes)}"
                v, f, uv = box_mesh_with_uv(dhx, dhy, dhz, span)
                m.uservert = v
                m.userface = f
                m.usertexcoord = uv
                m.userfacetexcoord = f
                decal_meshes[key] = m.name
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = decal_meshes[key]
            g.material = tex.material((1.0, 1.0, 1.0, 1.0), texture, specular=0.1)
        else:
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = [dhx, dhy, dhz]
            color = dc.color if dc.color is not None else (0.6, 0.6, 0.6)
            g.material = tex.material((*(float(c) for c in color), 1.0), specular=0.1)

    # --- walls and obstacles -----------------------------------------------------------------
    prims = list(wall_primitives(world))
    appear_bodies: dict[int, mujoco.MjsBody] = {}
    appear_s: dict[int, float] = {}
    for i, ob in enumerate(world.obstacles):
        parts = obstacle_primitives(ob, world.base_dir)
        for p in parts:
            prims.append(_with_index(p, i))
        if ob.appear_s is not None:
            b = spec.worldbody.add_body()
            b.name = f"appear{i}"
            b.mocap = True
            appear_bodies[i] = b
            appear_s[i] = float(ob.appear_s)
    meshes: dict[tuple[object, ...], str] = {}
    for k, p in enumerate(prims):
        parent = appear_bodies.get(p.source_index, spec.worldbody) if p.source_index >= 0 else spec.worldbody
        _add_primitive(spec, parent, p, k, tex, meshes, wall=p.source_index < 0)

    # --- light -------------------------------------------------------------------------------
    lt = world.lighting
    d = np.asarray(lt.direction, dtype=float)
    n = float(np.linalg.norm(d))
    if not n > 0:
        raise SimInputError("lighting.direction must be a non-zero vector", field="lighting.direction")
    light = spec.worldbody.add_light()
    light.name = "sun"
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    # World files give the direction towards the light; MuJoCo wants the direction light travels.
    light.dir = (-d / n).tolist()
    light.pos = (np.array([cx, cy, 0.0]) + d / n * 2.0 * extent).tolist()
    light.ambient = [0.0, 0.0, 0.0]
    light.diffuse = [float(lt.diffuse)] * 3
    light.specular = [float(lt.specular)] * 3
    light.castshadow = bool(shadows)

    # --- robot and camera --------------------------------------------------------------------
    robot = spec.worldbody.add_body()
    robot.name = "robot"
    robot.mocap = True
    T = cam.T_base_optical()
    camera = robot.add_camera()
    camera.name = "camera"
    camera.pos = T[:3, 3].tolist()
    camera.quat = _quat_from_mat(T[:3, :3] @ np.diag([1.0, -1.0, -1.0])).tolist()
    w, h = int(cam.width), int(cam.height)
    pitch = 1e-5  # any sensor pixel pitch (m): MuJoCo converts pixel intrinsics through it
    camera.resolution = [w, h]
    camera.sensor_size = [w * pitch, h * pitch]
    camera.focal_pixel = [float(cam.fx), float(cam.fy)]
    camera.principal_pixel = [(w - 1) / 2.0 - float(cam.cx), (h - 1) / 2.0 - float(cam.cy)]

    try:
        model = spec.compile()
    except ValueError as exc:
        raise SimError(f"MuJoCo could not compile world {world.name!r}: {exc}") from exc

    info = SceneInfo(
        model=model,
        floor_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        robot_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "robot"),
        robot_mocap=-1,
        camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "camera"),
        appear_s=appear_s,
        primitives=prims,
    )
    info.robot_mocap = int(model.body_mocapid[info.robot_body])
    owner = np.full(model.ngeom, -1, dtype=np.int64)
    owner[info.floor_geom] = -2
    floor_ids = [info.floor_geom]
    for k in range(len(world.decals)):
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"decal{k}")
        owner[gid] = -2
        floor_ids.append(gid)
    info.floor_geoms = np.asarray(floor_ids, dtype=np.int64)
    for k, p in enumerate(prims):
        if p.source_index >= 0:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"ob{k}")
            owner[gid] = p.source_index
    info.geom_obstacle = owner
    for i in appear_bodies:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"appear{i}")
        info.appear_mocap[i] = int(model.body_mocapid[bid])
        info.appear_pos[i] = np.array(model.body_pos[bid], dtype=float)
    return info


def _with_index(p: Primitive, index: int) -> Primitive:
    from dataclasses import replace

    return replace(p, source_index=index)


def _add_primitive(
    spec: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    p: Primitive,
    k: int,
    tex: _Textures,
    meshes: dict[tuple[object, ...], str],
    wall: bool,
) -> None:
    g = parent.add_geom()
    g.name = f"{'wall' if wall else 'ob'}{k}"
    g.group = SOLID_GROUP
    g.contype = g.conaffinity = 0
    g.pos = list(p.pos)
    g.quat = _yaw_quat(p.yaw)
    color = tuple(float(c) for c in p.color)
    tile = WALL_TILE_M if wall else OBSTACLE_TILE_M
    if p.kind == "box":
        assert p.half_size is not None
        hx, hy, hz = (float(v) for v in p.half_size)
        if p.texture is not None:
            key = ("box", round(hx, 6), round(hy, 6), round(hz, 6), tile)
            if key not in meshes:
                m = spec.add_mesh()
                m.name = f"boxmesh{len(meshes)}"
                v, f, uv = box_mesh_with_uv(hx, hy, hz, tile)
                m.uservert = v
                m.userface = f
                m.usertexcoord = uv
                m.userfacetexcoord = f
                meshes[key] = m.name
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = meshes[key]
            g.material = tex.material((1.0, 1.0, 1.0, 1.0), p.texture)
        else:
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = [hx, hy, hz]
            g.material = tex.material((*color, 1.0))
        return
    if p.kind == "mesh":
        path = Path(p.file or "")
        if not path.is_file():
            raise SimInputError("mesh file not found", path=path, field="file")
        key = ("file", str(path.resolve()), float(p.scale))
        if key not in meshes:
            m = spec.add_mesh()
            m.name = f"filemesh{len(meshes)}"
            m.file = str(path.resolve())
            m.scale = [float(p.scale)] * 3
            meshes[key] = m.name
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = meshes[key]
    elif p.kind == "cylinder":
        assert p.radius is not None and p.half_height is not None
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = [float(p.radius), float(p.half_height), 0.0]
    elif p.kind == "capsule":
        assert p.radius is not None and p.half_height is not None
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.size = [float(p.radius), float(p.half_height), 0.0]
    elif p.kind == "sphere":
        assert p.radius is not None
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [float(p.radius), 0.0, 0.0]
    else:
        raise SimInputError(f"unknown primitive kind {p.kind!r}", field="shape")
    if p.texture is not None:
        g.material = tex.material(
            (1.0, 1.0, 1.0, 1.0), p.texture, repeat=_PLANE_REPEAT_PER_M / tile, uniform=True
        )
    else:
        g.material = tex.material((*color, 1.0))
