"""The MuJoCo simulator behind a small interface (DESIGN §2): a kinematic robot with a camera and a lidar.

Frames (REP 103): world/``map`` x forward, y left, z up; the robot pose is ``(x, y, yaw)`` of
``base_link`` on the floor. Images follow the rig's undistorted pinhole model exactly (fx, fy, cx, cy);
``Render.floor`` marks the pixels that see floor the robot could drive on (the ground truth that
labels are scored against): the floor plane or a decal, less the floor under an obstacle's part within
the robot's height band (beneath a ball's overhang, a bench's board, a lying capsule), which the camera
sees but the robot cannot reach. Lidar ranges are in the lidar frame, in ``LidarMount.angles()`` order.
"""

from __future__ import annotations

import atexit
import math
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.geometry.camera import backproject_to_floor
from floorline.geometry.transforms import pose2d_to_T
from floorline.rig import RigConfig
from floorline.sim.errors import SimError
from floorline.sim.footprints import ROBOT_HEIGHT_BAND_M, Footprints
from floorline.sim.kinematics import arc_step, clip_command
from floorline.sim.scene import FLOOR_GROUP, HIDDEN_Z, SOLID_GROUP, build_scene
from floorline.worlds.schema import World

#: Longest distance (m) the robot travels between collision checks inside one ``step``: well under
#: the thinnest wall (0.1 m), so a step cannot jump through it.
_MAX_CHECK_STEP_M = 0.02
_MAX_CHECK_STEP_RAD = math.radians(5.0)


# Simulators holding a GL renderer: closed at interpreter exit, while OpenGL's Python modules are still
# importable (otherwise MuJoCo's Renderer.__del__ prints ctypes/OpenGL teardown errors).
_LIVE: weakref.WeakSet[Simulator] = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for sim in list(_LIVE):
        sim.close()


@dataclass(frozen=True)
class Render:
    """One camera frame: ``rgb`` (H, W, 3) uint8 and ``floor`` (H, W) bool (pixel sees drivable floor:
    the floor plane or a decal, not under an obstacle within the robot's height band; None when the
    render skipped the ground truth)."""

    rgb: NDArray[np.uint8]
    floor: NDArray[np.bool_] | None


class Simulator:
    """A world with the rig on a kinematic differential-drive robot.

    Args:
        world: the world to build.
        rig: camera, lidar and robot body.
        seed: seeds the lidar range noise (and texture generation where it takes a seed).
        shadows: override ``world.lighting.shadows`` (None keeps the world's choice).
    """

    def __init__(self, world: World, rig: RigConfig, seed: int = 0, shadows: bool | None = None) -> None:
        self.world = world
        self.rig = rig
        self.shadows = bool(world.lighting.shadows if shadows is None else shadows)
        # Textures depend on the world alone (seed 0), not on the noise seed of this run.
        self._scene = build_scene(world, rig, shadows=self.shadows, seed=0)
        self.model = self._scene.model
        self.data = mujoco.MjData(self.model)
        self._rng = np.random.default_rng(seed)
        self._footprints = Footprints.from_primitives(self._scene.primitives, ROBOT_HEIGHT_BAND_M)
        self._renderer: mujoco.Renderer | None = None
        self._scene_option = mujoco.MjvOption()
        # Lidar: beam directions in the lidar frame, rays only against walls and obstacles.
        ang = rig.lidar.angles()
        self._beams_lidar = np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
        self._ray_groups = np.zeros(6, dtype=np.uint8)
        self._ray_groups[SOLID_GROUP] = 1
        self._ray_geomid = np.zeros(len(ang), dtype=np.int32)
        self._ray_dist = np.zeros(len(ang), dtype=np.float64)
        self._hidden: set[int] = set()
        self._pose = np.zeros(3)
        self.time_s = 0.0
        self.reset()

    # --- state ---------------------------------------------------------------------------------
    def reset(self, pose: ArrayLike | None = None) -> None:
        """Back to time 0 (obstacles with ``appear_s`` > 0 hidden again) at ``pose`` or ``world.start``."""
        self.time_s = 0.0
        self._update_appearances()
        self.set_pose(self.world.start if pose is None else pose)

    def set_pose(self, pose: ArrayLike) -> None:
        """Teleport the robot to ``(x, y, yaw)`` (no collision check: see :meth:`in_collision`)."""
        p = np.asarray(pose, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise SimError(f"pose must be finite, got {p.tolist()}")
        self._pose = np.array([p[0], p[1], math.remainder(p[2], 2.0 * math.pi)])
        mid = self._scene.robot_mocap
        self.data.mocap_pos[mid] = [p[0], p[1], 0.0]
        self.data.mocap_quat[mid] = [math.cos(p[2] / 2.0), 0.0, 0.0, math.sin(p[2] / 2.0)]
        self._forward()

    def pose(self) -> NDArray[np.float64]:
        """The robot's ``(x, y, yaw)`` (m, m, rad) in the world frame."""
        return self._pose.copy()

    def _forward(self) -> None:
        # Kinematics only: positions of bodies, geoms and the camera; no dynamics, no contacts.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    #: An obstacle due to appear waits while its footprint is closer than this (m) to the robot's disc:
    #: nothing is put down on top of the robot (a person sets a chair down beside it, not on it), so
    #: an appearance is never scored as a collision the robot could not avoid.
    APPEAR_CLEARANCE_M = 0.1

    def _update_appearances(self) -> None:
        hidden = {i for i, t in self._scene.appear_s.items() if self.time_s < t}
        due = [i for i in self._hidden if i not in hidden]
        if due:
            groups = {-1} | set(self._scene.appear_s) | set(range(len(self.world.obstacles)))  # -1: walls
            for i in due:
                d = float(self._footprints.distance(self._pose[:2][None], groups - {i})[0])
                if d < self.rig.robot.radius_m + self.APPEAR_CLEARANCE_M:
                    hidden.add(i)
        if hidden == self._hidden and self.time_s > 0.0:
            return
        for i, mid in self._scene.appear_mocap.items():
            pos = self._scene.appear_pos[i].copy()
            if i in hidden:
                pos[2] = HIDDEN_Z
            self.data.mocap_pos[mid] = pos
        self._hidden = hidden
        self._forward()

    @property
    def hidden_obstacles(self) -> frozenset[int]:
        """Indices (into ``world.obstacles``) of the obstacles that have not appeared yet."""
        return frozenset(self._hidden)

    # --- motion ---------------------------------------------------------------------------------
    def step(self, v: float, omega: float, dt: float) -> bool:
        """Drive at ``(v, omega)`` (clipped to the rig's limits) for ``dt`` s on an exact arc.

        Time advances by ``dt`` (obstacles appear when it passes their ``appear_s``). The motion is
        checked for collisions every 2 cm / 5°; at the first pose where the robot disc would touch a
        wall or obstacle the robot stops at the last free pose and the call returns True.
        """
        if not dt >= 0.0:
            raise SimError(f"dt must be >= 0, got {dt}")
        r = self.rig.robot
        v, omega = clip_command(float(v), float(omega), r.max_speed_mps, r.max_yaw_rate_rps)
        self.time_s += dt
        self._update_appearances()
        n = max(1, math.ceil(max(abs(v) * dt / _MAX_CHECK_STEP_M, abs(omega) * dt / _MAX_CHECK_STEP_RAD)))
        start = self._pose.copy()
        last_free = start
        for k in range(1, n + 1):
            candidate = arc_step(start, v, omega, dt * k / n)
            if self.clearance(candidate[:2]) < r.radius_m:
                self.set_pose(last_free)
                return True
            last_free = candidate
        self.set_pose(last_free)
        return False

    # --- queries --------------------------------------------------------------------------------
    def clearance(self, xy: ArrayLike | None = None) -> float:
        """2D distance (m) from ``xy`` (default: the robot centre) to the nearest wall or obstacle
        footprint within the robot's height band (0 inside one; inf in an empty world)."""
        p = self._pose[:2] if xy is None else np.asarray(xy, dtype=float).reshape(2)
        return float(self._footprints.distance(p[None], self._hidden)[0])

    def clearance_many(self, xy: ArrayLike, include_hidden: bool = False) -> NDArray[np.float64]:
        """:meth:`clearance` for (N, 2) points at once; ``include_hidden`` counts obstacles that have
        not appeared yet (for the shortest path of the whole episode)."""
        return self._footprints.distance(xy, frozenset() if include_hidden else self._hidden)

    def nearest_obstacle(self, xy: ArrayLike | None = None) -> tuple[float, int]:
        """Distance (m) from ``xy`` (default: the robot centre) to the nearest footprint, and its
        obstacle index in the world file (-1: a wall; -2: nothing). Ground truth: the referee's."""
        p = self._pose[:2] if xy is None else np.asarray(xy, dtype=float).reshape(2)
        return self._footprints.nearest_group(p, self._hidden)

    def in_collision(self) -> bool:
        """True when the robot disc touches a wall or obstacle (clearance < radius)."""
        return self.clearance() < self.rig.robot.radius_m

    def T_world_optical(self) -> NDArray[np.float64]:
        """Pose (4×4) of the camera optical frame in the world."""
        return pose2d_to_T(self._pose) @ self.rig.camera.T_base_optical()

    def T_world_lidar(self) -> NDArray[np.float64]:
        """Pose (4×4) of the lidar frame in the world."""
        return pose2d_to_T(self._pose) @ self.rig.lidar.T_base_lidar()

    # --- sensors --------------------------------------------------------------------------------
    def scan(self) -> NDArray[np.float32]:
        """Lidar ranges (m, float32) for ``rig.lidar.angles()``; inf = no return.

        Ray casting against walls and visible obstacles (the floor and the robot are excluded), plus
        Gaussian range noise (σ = ``range_noise_m``) from the seeded generator; returns beyond
        ``range_max_m`` or below ``range_min_m`` become inf.
        """
        lid = self.rig.lidar
        T = self.T_world_lidar()
        vec = np.ascontiguousarray((self._beams_lidar @ T[:3, :3].T).ravel())
        pnt = np.ascontiguousarray(T[:3, 3])
        cutoff = lid.range_max_m + 6.0 * lid.range_noise_m + 1e-6
        mujoco.mj_multiRay(
            self.model,
            self.data,
            pnt,
            vec,
            self._ray_groups,
            1,
            self._scene.robot_body,
            self._ray_geomid,
            self._ray_dist,
            None,
            len(self._ray_dist),
            cutoff,
        )
        d = self._ray_dist.copy()
        hit = self._ray_geomid >= 0
        if lid.range_noise_m > 0:
            d = d + self._rng.normal(0.0, lid.range_noise_m, size=d.shape)
        out = np.where(hit & (d >= lid.range_min_m) & (d <= lid.range_max_m), d, np.inf)
        return out.astype(np.float32)

    def _ensure_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            cam = self.rig.camera
            try:
                self._renderer = mujoco.Renderer(self.model, int(cam.height), int(cam.width))
            except Exception as exc:  # GL context creation errors come in many types
                raise SimError(
                    f"offscreen rendering failed ({exc}); set MUJOCO_GL=osmesa (or egl) and install libosmesa6"
                ) from exc
            _LIVE.add(self)
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
            # Only the world's geoms: no sites, frames or the robot's own decorations.
            self._scene_option.geomgroup[:] = 0
            self._scene_option.geomgroup[SOLID_GROUP] = 1
            self._scene_option.geomgroup[FLOOR_GROUP] = 1
            self._scene_option.sitegroup[:] = 0
        return self._renderer

    @property
    def geom_obstacle(self) -> NDArray[np.int64]:
        """Geom id -> obstacle index in ``world.obstacles`` (-1 walls, -2 the floor and decals)."""
        return self._scene.geom_obstacle

    def _segment(self, r: mujoco.Renderer) -> NDArray[np.int32]:
        r.enable_segmentation_rendering()
        try:
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        return np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(np.int32)

    def render(self, floor: bool = True) -> Render:
        """RGB and floor mask at the rig's image size and intrinsics (undistorted image).

        ``floor=False`` skips the segmentation pass (about half the cost) and returns ``floor=None``:
        a camera-only robot needs the image alone; ground truth is for evaluation and the oracle.
        """
        r = self._ensure_renderer()
        r.update_scene(self.data, camera=self._scene.camera, scene_option=self._scene_option)
        rgb = r.render()
        if not floor:
            return Render(rgb=rgb, floor=None)
        ids = self._segment(r)
        # floor = the plane and the decals lying on it (flat patches are drivable floor)
        floor = np.isin(ids, self._scene.floor_geoms)
        return Render(rgb=rgb, floor=floor & ~self._under_obstacles(floor))

    def _under_obstacles(self, floor: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """(H, W) True at the ``floor`` pixels whose floor point lies inside an obstacle's footprint.

        The camera sees the floor beneath an overhang (a ball's lower half, a bench board, a lying
        capsule) up to where its outline meets the floor, behind the solid's nearest point. Scored as
        drivable, that floor would put the obstacle where the robot meets it too late. Footprints are
        the solids' widest cross-sections within the robot's height band, as for collisions; walls are
        vertical and hide no floor. Pixel centres follow OpenCV (integer uv).
        """
        h, w = floor.shape
        idx = np.flatnonzero(floor.ravel())
        uv = np.column_stack([idx % w, idx // w]).astype(float)
        pts, ok = backproject_to_floor(self.rig.camera.model(), self.T_world_optical(), uv)
        under = np.zeros(h * w, dtype=bool)
        under[idx[ok]] = self._footprints.covers(pts[ok, :2], self._hidden, walls=False)
        return under.reshape(h, w)

    def render_geom_ids(self) -> NDArray[np.int32]:
        """(H, W) geom id seen at each pixel (-1 = nothing); map to obstacles with :attr:`geom_obstacle`."""
        r = self._ensure_renderer()
        r.update_scene(self.data, camera=self._scene.camera, scene_option=self._scene_option)
        return self._segment(r)

    def close(self) -> None:
        """Free the renderer (and its GL context). The simulator can still scan and step."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            _LIVE.discard(self)

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        # Free GL resources while the interpreter is still alive (avoids teardown warnings at exit).
        try:
            self.close()
        except Exception:
            return
