"""The sensor rig: a monocular camera and a 2D lidar mounted on a differential-drive robot (DESIGN §4.2).

``rig.yaml`` (all lengths in metres, angles in degrees where the key says ``_deg``)::

    camera:
      width: 640
      height: 480
      hfov_deg: 80            # or fx, fy, cx, cy; or calibration: camera.yaml (ROS camera calibration YAML)
      dist: [0, 0, 0, 0, 0]   # OpenCV k1 k2 p1 p2 k3
      height_m: 0.4           # optical centre above the floor
      tilt_deg: 20            # optical axis pitched down from the horizontal
      forward_m: 0.1          # ahead of base_link
      rate_hz: 10
    lidar:
      height_m: 0.2
      resolution_deg: 0.25
      fov_deg: 270
      range_min_m: 0.08
      range_max_m: 8.0
      range_noise_m: 0.01     # 1-σ Gaussian range noise
      forward_m: 0.0
    robot:
      radius_m: 0.2
      max_speed_mps: 0.5
      max_yaw_rate_rps: 1.5

Default tilt: the paper's error analysis uses θ = 40°, which with a ~64° vertical field sees the floor
only from 0.2 m to ~1.3 m: too short to plan around furniture at 0.5 m/s. We tilt 20°: the floor is
visible from ~0.3 m ahead of the lens to the horizon (row ≈ 101 of 480), so walls and the far floor stay
in view, at the price of a coarser metric resolution far away (see ``floorline error-map``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera
from floorline.geometry.transforms import T_base_optical, make_T


@dataclass(frozen=True)
class CameraMount:
    """Camera intrinsics and its mounting on ``base_link``."""

    width: int = 640
    height: int = 480
    fx: float = 381.36  # 80° horizontal field of view at 640 px
    fy: float = 381.36
    cx: float = 319.5
    cy: float = 239.5
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    height_m: float = 0.4
    tilt_rad: float = math.radians(20.0)
    forward_m: float = 0.1
    rate_hz: float = 10.0

    def model(self) -> PinholeCamera:
        """The camera's intrinsics (with its distortion)."""
        return PinholeCamera(self.width, self.height, self.fx, self.fy, self.cx, self.cy, self.dist)

    def T_base_optical(self) -> np.ndarray:
        """``T_base_link_camera_optical`` (4×4)."""
        return T_base_optical(self.height_m, self.tilt_rad, self.forward_m)


@dataclass(frozen=True)
class LidarMount:
    """A planar 2D lidar, level with the floor (the paper's 'horizontal calibration')."""

    height_m: float = 0.2
    resolution_rad: float = math.radians(0.25)
    fov_rad: float = math.radians(270.0)
    range_min_m: float = 0.08
    range_max_m: float = 8.0
    range_noise_m: float = 0.01
    forward_m: float = 0.0

    @property
    def n_beams(self) -> int:
        n = round(self.fov_rad / self.resolution_rad)
        # A full circle would otherwise repeat its first beam (-180° and +180° are the same direction).
        return n if self.fov_rad >= 2 * math.pi - 1e-9 else n + 1

    def angles(self) -> np.ndarray:
        """Beam angles (rad) in the lidar frame, counter-clockwise from x, centred on 0 (LaserScan order)."""
        return -self.fov_rad / 2.0 + self.resolution_rad * np.arange(self.n_beams)

    def T_base_lidar(self) -> np.ndarray:
        """``T_base_link_laser`` (4×4): x forward, y left, z up."""
        return make_T(np.eye(3), [self.forward_m, 0.0, self.height_m])


@dataclass(frozen=True)
class RobotBody:
    """The robot's footprint (a disc) and its speed limits."""

    radius_m: float = 0.2
    max_speed_mps: float = 0.5
    max_yaw_rate_rps: float = 1.5


@dataclass(frozen=True)
class RigConfig:
    """Camera, lidar and robot together."""

    camera: CameraMount = field(default_factory=CameraMount)
    lidar: LidarMount = field(default_factory=LidarMount)
    robot: RobotBody = field(default_factory=RobotBody)

    # --- conversions ---------------------------------------------------------------------------
    def T_lidar_optical(self) -> np.ndarray:
        """Extrinsics from the camera optical frame to the lidar frame (the paper's (R, C))."""
        T_bl = self.lidar.T_base_lidar()
        T_bc = self.camera.T_base_optical()
        return np.linalg.solve(T_bl, T_bc)

    def to_dict(self) -> dict[str, Any]:
        """YAML-ready dictionary with degrees where the key says so."""
        cam = asdict(self.camera)
        cam["tilt_deg"] = math.degrees(cam.pop("tilt_rad"))
        cam["dist"] = list(cam["dist"])
        lid = asdict(self.lidar)
        lid["resolution_deg"] = math.degrees(lid.pop("resolution_rad"))
        lid["fov_deg"] = math.degrees(lid.pop("fov_rad"))
        return {"camera": cam, "lidar": lid, "robot": asdict(self.robot)}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | Path = "<rig>") -> RigConfig:
        """Build from a dictionary as in ``rig.yaml``; unknown keys and wrong types are errors naming the key."""
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise InputError("the rig must be a mapping", path=source)
        _check_keys(data, {"camera", "lidar", "robot"}, source, "")
        # Check the type before copying: dict() of a list or a number raised a bare TypeError here.
        sections: dict[str, dict[str, Any]] = {}
        for name in ("camera", "lidar", "robot"):
            sec = data.get(name)
            if sec is None:
                sec = {}
            if not isinstance(sec, dict):
                raise InputError(f"must be a mapping, got {sec!r}", path=source, field=name)
            sections[name] = dict(sec)
        cam_d, lid_d, rob_d = sections["camera"], sections["lidar"], sections["robot"]

        calib = cam_d.pop("calibration", None)
        hfov = cam_d.pop("hfov_deg", None)
        if "tilt_deg" in cam_d:
            cam_d["tilt_rad"] = math.radians(_num(cam_d.pop("tilt_deg"), source, "camera.tilt_deg"))
        base = CameraMount()
        if calib is not None:
            from floorline.geometry.camera_info import read_camera_info

            calib_path = Path(source).parent / str(calib) if source != "<rig>" else Path(str(calib))
            cam_model = read_camera_info(calib_path)
            base = replace(
                base,
                width=cam_model.width,
                height=cam_model.height,
                fx=cam_model.fx,
                fy=cam_model.fy,
                cx=cam_model.cx,
                cy=cam_model.cy,
                dist=cam_model.dist,
            )
        elif hfov is not None:
            w = _int(cam_d.get("width", base.width), source, "camera.width")
            h = _int(cam_d.get("height", base.height), source, "camera.height")
            m = PinholeCamera.from_fov(w, h, math.radians(_num(hfov, source, "camera.hfov_deg")))
            # plain floats: numpy scalars from from_fov made rig.yaml unwritable (yaml.safe_dump refuses them)
            base = replace(
                base, width=w, height=h, fx=float(m.fx), fy=float(m.fy), cx=float(m.cx), cy=float(m.cy)
            )
        camera = _build(CameraMount, base, cam_d, source, "camera")
        if "resolution_deg" in lid_d:
            lid_d["resolution_rad"] = math.radians(
                _num(lid_d.pop("resolution_deg"), source, "lidar.resolution_deg")
            )
        if "fov_deg" in lid_d:
            lid_d["fov_rad"] = math.radians(_num(lid_d.pop("fov_deg"), source, "lidar.fov_deg"))
        lidar = _build(LidarMount, LidarMount(), lid_d, source, "lidar")
        robot = _build(RobotBody, RobotBody(), rob_d, source, "robot")
        rig = cls(camera, lidar, robot)
        rig.validate(source)
        return rig

    @classmethod
    def load(cls, path: str | Path) -> RigConfig:
        path = Path(path)
        if not path.is_file():
            raise InputError("rig file not found", path=path)
        from floorline.io.yamlerr import yaml_problem

        try:
            data = yaml.safe_load(path.read_text())
        except UnicodeDecodeError as exc:
            raise InputError("not a text file (binary data)", path=path) from exc
        except yaml.YAMLError as exc:
            raise InputError(f"not valid YAML ({yaml_problem(exc)})", path=path) from exc
        if data is None:
            # An empty file was read as the default rig without a word (issue 12): a rig file is
            # given to describe a robot, so an empty one is a mistake, not a request for defaults.
            raise InputError("empty rig file (give camera, lidar and/or robot)", path=path)
        return cls.from_dict(data, source=path)

    def validate(self, source: str | Path = "<rig>") -> None:
        c, lid, r = self.camera, self.lidar, self.robot
        checks = [
            (c.width > 0 and c.height > 0, "camera.width", "image size must be positive"),
            (c.fx > 0 and c.fy > 0, "camera.fx", "focal lengths must be positive"),
            (c.height_m > 0, "camera.height_m", "the camera must be above the floor"),
            (
                0.0 <= c.tilt_rad < math.pi / 2,
                "camera.tilt_deg",
                f"the camera must look down at the floor: tilt must lie in [0°, 90°), got {math.degrees(c.tilt_rad):g}°",
            ),
            (c.rate_hz > 0, "camera.rate_hz", "must be positive"),
            (lid.height_m > 0, "lidar.height_m", "the lidar must be above the floor"),
            (lid.resolution_rad > 0, "lidar.resolution_deg", "must be positive"),
            (0 < lid.fov_rad <= 2 * math.pi, "lidar.fov_deg", "must lie in (0, 360]"),
            (
                0 <= lid.range_min_m < lid.range_max_m,
                "lidar.range_max_m",
                "needs 0 <= range_min_m < range_max_m",
            ),
            (lid.range_noise_m >= 0, "lidar.range_noise_m", "must be >= 0"),
            (r.radius_m > 0, "robot.radius_m", "must be positive"),
            (r.max_speed_mps > 0, "robot.max_speed_mps", "must be positive"),
            (r.max_yaw_rate_rps > 0, "robot.max_yaw_rate_rps", "must be positive"),
        ]
        for ok, key, msg in checks:
            if not ok:
                raise InputError(msg, path=source, field=key)


def _int(value: Any, source: str | Path, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"expected an integer, got {value!r}", path=source, field=key)
    return value


def _num(value: Any, source: str | Path, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"expected a number, got {value!r}", path=source, field=key)
    return float(value)


def _check_keys(d: dict[str, Any], allowed: set[str], source: str | Path, prefix: str) -> None:
    for k in d:
        if k not in allowed:
            raise InputError(
                f"unknown key (valid: {', '.join(sorted(allowed))})", path=source, field=f"{prefix}{k}"
            )


def _build(cls: type, base: Any, d: dict[str, Any], source: str | Path, section: str) -> Any:
    names = {f.name: f for f in fields(cls)}
    extra = {"camera": {"calibration", "hfov_deg", "tilt_deg"}, "lidar": {"resolution_deg", "fov_deg"}}.get(
        section, set()
    )
    _check_keys(d, set(names) | extra, source, f"{section}.")
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k == "dist":
            if (
                not isinstance(v, list | tuple)
                or not all(isinstance(x, int | float) for x in v)
                or len(v) > 5
            ):
                raise InputError(
                    "expected up to 5 numbers (k1 k2 p1 p2 k3)", path=source, field=f"{section}.dist"
                )
            kw[k] = tuple(float(x) for x in v) + (0.0,) * (5 - len(v))
        elif k in ("width", "height"):
            if isinstance(v, bool) or not isinstance(v, int):
                raise InputError(f"expected an integer, got {v!r}", path=source, field=f"{section}.{k}")
            kw[k] = v
        else:
            kw[k] = _num(v, source, f"{section}.{k}")
    return replace(base, **kw)
