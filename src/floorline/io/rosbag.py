"""ROS bags in and out with the ``rosbags`` library (no ROS installation needed).

Import: ROS 1 bags and rosbag2 (sqlite3 and MCAP) through ``rosbags.highlevel.AnyReader``;
``sensor_msgs/Image`` (rgb8, bgr8, mono8), ``sensor_msgs/CompressedImage``, ``sensor_msgs/LaserScan``,
``sensor_msgs/CameraInfo`` and ``nav_msgs/Odometry``. Each image is paired with the nearest scan within a
tolerance (frames without one are skipped and counted), undistorted with the calibration, weakly
labelled exactly as simulated data, and written to a dataset folder (no ``gt/``: a real robot has no
ground truth). A bag without message definitions (rosbag2 before Iron stores none) falls back to the
types of a stated ROS 2 distribution (``--distro``, default Humble).

Export: a rosbag2 with MCAP storage, written as **metadata version 8**. Why 8: ``rosbags`` writes 8 or 9;
version 9 (Jazzy) stores QoS policies as strings ("reliable"), which Humble's yaml-cpp reader rejects
("bad conversion"), while version 8 keeps Humble's numeric QoS encoding; the fields that 8 adds over
Humble's own version 5 (``ros_distro``, type hashes, custom data) are ignored by Humble's reader. So a
version-8 MCAP bag opens in ``ros2 bag info/play`` on Humble and on every later distribution.

Frames (REP 105): ``map`` → ``odom`` (identity: the simulator's pose is exact) → ``base_link`` on
``/tf``; ``base_link`` → ``camera_optical_frame`` and ``base_link`` → ``laser`` on ``/tf_static``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from floorline.dataset import Dataset, DatasetWriter, Frame, label_settings
from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera
from floorline.labeling.weak_labels import LabelConfig, weak_label
from floorline.rig import RigConfig

FRAME_MAP = "map"
FRAME_ODOM = "odom"
FRAME_BASE = "base_link"
FRAME_CAMERA = "camera_optical_frame"
FRAME_LASER = "laser"
DISTROS = ("foxy", "galactic", "humble", "iron", "jazzy", "kilted")
#: Exported bags start at this ROS time (s): tools show a plausible date instead of 1970.
EXPORT_EPOCH_S = 1_700_000_000
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
ROSBAG2_METADATA_VERSION = 8


class BagError(InputError):
    """A bag that cannot be read as asked: missing topic, wrong type, undecodable message."""


@dataclass(frozen=True)
class ImportStats:
    """What :func:`import_bag` did."""

    images: int
    frames: int
    skipped_no_scan: int
    skipped_bad_image: int
    undistorted: bool
    pose_source: str


def typestore_for(distro: str) -> Any:
    """The ``rosbags`` typestore of a ROS 2 distribution (``humble``, ``jazzy``, ...)."""
    from rosbags.typesys import Stores, get_typestore

    key = f"ROS2_{distro.upper()}"
    if distro not in DISTROS or key not in Stores.__members__:
        raise InputError(
            f"unknown ROS 2 distribution {distro!r} (valid: {', '.join(DISTROS)})", field="--distro"
        )
    return get_typestore(Stores[key])


# ----------------------------------------------------------------------------------------------
# decoding
# ----------------------------------------------------------------------------------------------
def decode_image(msg: Any, msgtype: str) -> NDArray[np.uint8]:
    """An Image (rgb8, bgr8, mono8) or CompressedImage message → H×W×3 uint8 RGB."""
    if msgtype.endswith("CompressedImage"):
        buf = np.frombuffer(bytes(msg.data), dtype=np.uint8)
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        if bgr is None:
            raise BagError(f"cannot decode a CompressedImage of format {msg.format!r}")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    enc = str(msg.encoding).lower()
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1}.get(enc)
    if channels is None:
        raise BagError(f"unsupported image encoding {msg.encoding!r} (valid: rgb8, bgr8, mono8)")
    if step < w * channels or data.size < h * step:
        raise BagError(f"image data of {data.size} bytes does not fit {w}x{h} {enc} with step {step}")
    rows = data[: h * step].reshape(h, step)[:, : w * channels]
    img = rows.reshape(h, w, channels)
    if enc == "mono8":
        return np.repeat(img, 3, axis=2)
    if enc == "bgr8":
        return np.ascontiguousarray(img[..., ::-1])
    return np.ascontiguousarray(img)


def camera_from_info(msg: Any) -> PinholeCamera:
    """A CameraInfo message (ROS 1 or ROS 2) → intrinsics with OpenCV k1 k2 p1 p2 k3 distortion.

    ROS 1 spells the arrays ``K``/``D``, ROS 2 ``k``/``d``. ``plumb_bob`` is taken as is;
    ``rational_polynomial`` only when its k4..k6 are zero (then it is plumb_bob); other models
    (``equidistant`` fisheye, ...) would be silently wrong with five coefficients, so they are refused.
    """
    k = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=float).reshape(3, 3)
    d_all = np.asarray(msg.d if hasattr(msg, "d") else msg.D, dtype=float)
    model = str(msg.distortion_model)
    extra = d_all[5:]
    if np.any(d_all != 0) and not (
        model == "plumb_bob" or (model == "rational_polynomial" and not np.any(extra != 0))
    ):
        raise BagError(
            f"unsupported distortion_model {model!r} with coefficients {list(d_all)} "
            "(valid: plumb_bob, or rational_polynomial with k4..k6 zero)",
            field="CameraInfo.distortion_model",
        )
    d = [float(x) for x in d_all[:5]] + [0.0] * max(0, 5 - d_all.size)
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise BagError(f"CameraInfo has no calibration (K = {list(k.reshape(-1))})", field="CameraInfo.k")
    # Plain floats: numpy scalars would end up in rig.yaml, which yaml.safe_dump refuses.
    return PinholeCamera(
        int(msg.width),
        int(msg.height),
        float(k[0, 0]),
        float(k[1, 1]),
        float(k[0, 2]),
        float(k[1, 2]),
        tuple(d),
    )


def resample_scan(msg: Any, rig: RigConfig) -> NDArray[np.float32]:
    """A LaserScan message's ranges on the rig's beam angles (nearest beam within half a step; inf elsewhere)."""
    ranges = np.asarray(msg.ranges, dtype=np.float32)
    inc = float(msg.angle_increment)
    if ranges.size == 0 or inc == 0:
        return np.full(rig.lidar.n_beams, np.inf, np.float32)
    idx = np.rint((rig.lidar.angles() - float(msg.angle_min)) / inc).astype(int)
    ok = (idx >= 0) & (idx < ranges.size)
    out = np.full(rig.lidar.n_beams, np.inf, np.float32)
    out[ok] = ranges[idx[ok]]
    bad = ~np.isfinite(out) | (out < max(float(msg.range_min), 0.0)) | (out > float(msg.range_max))
    out[bad] = np.inf
    return out


def yaw_of_quaternion(q: Any) -> float:
    """Yaw (rad) of a geometry_msgs Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _stamp_s(msg: Any, fallback_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None:
        t = header.stamp.sec + header.stamp.nanosec * 1e-9
        if t > 0:
            return float(t)
    return fallback_ns * 1e-9


class _Rosbag2Dir(type(Path())):  # type: ignore[misc]
    """A rosbag2 folder path whose suffix reads empty.

    ``AnyReader`` decides ROS 1 versus ROS 2 by the suffix alone (``.bag`` means ROS 1), so a rosbag2
    folder named ``run.bag`` was opened as a ROS 1 file and failed (issue 12).
    """

    @property
    def suffix(self) -> str:
        return ""


def reader_paths(bag: Path) -> list[Path]:
    """The paths to give ``AnyReader`` for ``bag``: a rosbag2 folder, a ROS 1 file, or a folder of ROS 1 files.

    Raises:
        BagError: a folder that holds neither ``metadata.yaml`` nor ``.bag`` files (a rosbag2 whose
            writing was interrupted has MCAP/db3 files but no ``metadata.yaml``), or a
            ``metadata.yaml`` that is not valid YAML.
    """
    if not bag.is_dir():
        return [bag]
    meta = bag / "metadata.yaml"
    if meta.is_file():
        import yaml

        from floorline.io.yamlerr import yaml_problem

        try:
            data = yaml.safe_load(meta.read_text())
        except UnicodeDecodeError as exc:
            raise BagError("not a text file", path=meta) from exc
        except yaml.YAMLError as exc:
            raise BagError(f"not valid YAML ({yaml_problem(exc)})", path=meta) from exc
        if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
            raise BagError("not rosbag2 metadata (no rosbag2_bagfile_information)", path=meta)
        return [_Rosbag2Dir(bag)]
    ros1 = sorted(bag.glob("*.bag"))
    if ros1:
        return ros1
    stored = sorted(p.name for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    if stored:
        raise BagError(
            f"rosbag2 folder without metadata.yaml (its writing was interrupted?); it holds {', '.join(stored[:3])}",
            path=bag,
        )
    raise BagError("folder holds no metadata.yaml (rosbag2) and no .bag files (ROS 1)", path=bag)


# ----------------------------------------------------------------------------------------------
# import
# ----------------------------------------------------------------------------------------------
def _topic_listing(reader: Any) -> str:
    return ", ".join(f"{c.topic} [{c.msgtype}]" for c in sorted(reader.connections, key=lambda c: c.topic))


def _connections(reader: Any, topic: str, types: Iterable[str], bag: Path, option: str) -> list[Any]:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise BagError(
            f"topic {topic!r} not in the bag; it has: {_topic_listing(reader)}", path=bag, field=option
        )
    types = tuple(types)
    bad = [c for c in conns if c.msgtype not in types]
    if bad:
        raise BagError(
            f"topic {topic!r} has type {bad[0].msgtype}, expected {' or '.join(types)}",
            path=bag,
            field=option,
        )
    return conns


def import_bag(
    bag: str | Path,
    out: str | Path,
    *,
    image_topic: str,
    scan_topic: str,
    rig: RigConfig,
    camera_info_topic: str | None = None,
    camera_info: str | Path | None = None,
    odom_topic: str | None = None,
    tolerance_s: float = 0.05,
    label_config: LabelConfig | None = None,
    distro: str = "humble",
    split: str = "train",
    progress: bool = True,
) -> ImportStats:
    """Turn a bag into a weakly-labelled dataset at ``out`` (DESIGN §4.3); see the module docstring.

    The intrinsics come from ``camera_info`` (a ROS calibration YAML), else the first message on
    ``camera_info_topic``, else ``rig``. Images are undistorted to the same K, and the dataset's rig
    holds that K with zero distortion. Poses come from ``odom_topic`` (nearest message), else are zero.
    """
    from rosbags.highlevel import AnyReader

    bag = Path(bag)
    if not bag.exists():
        raise BagError("bag not found", path=bag)
    if not (tolerance_s > 0):
        raise InputError(f"must be positive, got {tolerance_s}", field="--tolerance")
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        # Checked before the bag is read: reading all scans of a long bag first would waste minutes.
        raise InputError("output dataset exists and is not empty; choose a new folder", path=out)
    from floorline.io.outputs import check_out_folder, staged_folder

    check_out_folder(out)
    typestore = typestore_for(distro)
    paths = reader_paths(bag)
    try:
        reader = AnyReader(paths, default_typestore=typestore)
        reader.open()
    except Exception as exc:  # rosbags raises several unrelated types for unreadable files
        raise BagError(f"cannot open as a ROS 1 or ROS 2 bag ({exc})", path=bag) from exc
    try:
        img_conns = _connections(reader, image_topic, IMAGE_TYPES, bag, "--image-topic")
        scan_conns = _connections(reader, scan_topic, ("sensor_msgs/msg/LaserScan",), bag, "--scan-topic")
        cam = rig.camera.model()
        if camera_info is not None:
            from floorline.geometry.camera_info import read_camera_info

            cam = read_camera_info(camera_info)
        elif camera_info_topic is not None:
            conns = _connections(
                reader, camera_info_topic, ("sensor_msgs/msg/CameraInfo",), bag, "--camera-info-topic"
            )
            first = next(iter(reader.messages(connections=conns)), None)
            if first is None:
                raise BagError(f"no message on {camera_info_topic}", path=bag, field="--camera-info-topic")
            cam = camera_from_info(reader.deserialize(first[2], first[0].msgtype))
        scan_t: list[float] = []
        scans: list[NDArray[np.float32]] = []
        for conn, ts, raw in reader.messages(connections=scan_conns):
            msg = reader.deserialize(raw, conn.msgtype)
            scan_t.append(_stamp_s(msg, ts))
            scans.append(resample_scan(msg, rig))
        odom_t: list[float] = []
        odom_p: list[tuple[float, float, float]] = []
        if odom_topic is not None:
            conns = _connections(reader, odom_topic, ("nav_msgs/msg/Odometry",), bag, "--odom-topic")
            for conn, ts, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                p = msg.pose.pose
                odom_t.append(_stamp_s(msg, ts))
                odom_p.append((float(p.position.x), float(p.position.y), yaw_of_quaternion(p.orientation)))
        st = np.asarray(scan_t)
        order = np.argsort(st)
        st = st[order]
        scans = [scans[i] for i in order]
        ot = np.asarray(odom_t)

        out_rig = replace(
            rig,
            camera=replace(
                rig.camera,
                width=int(cam.width),
                height=int(cam.height),
                fx=float(cam.fx),
                fy=float(cam.fy),
                cx=float(cam.cx),
                cy=float(cam.cy),
                dist=(0.0,) * 5,
            ),
        )
        label_config = label_config or LabelConfig()
        undistort = cam.has_distortion
        maps = None
        if undistort:
            maps = cv2.initUndistortRectifyMap(
                cam.K, np.asarray(cam.dist), None, cam.K, (cam.width, cam.height), cv2.CV_32FC1
            )
        n_images = n_frames = no_scan = bad_image = 0
        t_first: float | None = None
        meta = {
            "label": label_settings(label_config),
            "source": {
                "bag": str(bag),
                "image_topic": image_topic,
                "scan_topic": scan_topic,
                "odom_topic": odom_topic,
            },
        }
        total = sum(c.msgcount for c in img_conns)
        # The dataset is built under a hidden name and renamed into place at the end: a failed or
        # killed import leaves no half dataset at ``out`` that would refuse the retry (issue 12).
        with staged_folder(out) as stage, DatasetWriter(stage, out_rig, meta) as writer:
            for conn, ts, raw in tqdm(
                reader.messages(connections=img_conns),
                total=total,
                desc="import",
                unit="img",
                disable=not progress,
            ):
                n_images += 1
                msg = reader.deserialize(raw, conn.msgtype)
                t = _stamp_s(msg, ts)
                t_first = t if t_first is None else t_first
                if len(st) == 0:
                    no_scan += 1
                    continue
                j = int(np.clip(np.searchsorted(st, t), 1, len(st) - 1)) if len(st) > 1 else 0
                if len(st) > 1 and abs(st[j - 1] - t) < abs(st[j] - t):
                    j -= 1
                if abs(st[j] - t) > tolerance_s:
                    no_scan += 1
                    continue
                try:
                    rgb = decode_image(msg, conn.msgtype)
                except BagError:
                    bad_image += 1
                    continue
                if rgb.shape[:2] != (cam.height, cam.width):
                    raise BagError(
                        f"image of {rgb.shape[1]}x{rgb.shape[0]} disagrees with the calibration's {cam.width}x{cam.height}",
                        path=bag,
                        field=image_topic,
                    )
                if maps is not None:
                    rgb = cv2.remap(rgb, maps[0], maps[1], cv2.INTER_LINEAR)
                pose = (0.0, 0.0, 0.0)
                if len(ot):
                    k = int(np.argmin(np.abs(ot - t)))
                    pose = odom_p[k]
                label = weak_label(scans[j], out_rig, label_config)
                writer.add(
                    Frame(
                        image=rgb,
                        label=label,
                        scan=scans[j],
                        world=bag.stem,
                        pose=pose,
                        stamp=t - t_first,
                        split=split,
                    )
                )
                n_frames += 1
            writer.update_meta(
                imported={
                    "images": n_images,
                    "frames": n_frames,
                    "skipped_no_scan": no_scan,
                    "skipped_bad_image": bad_image,
                }
            )
    finally:
        reader.close()
    return ImportStats(
        n_images, n_frames, no_scan, bad_image, undistort, "odom" if len(ot) else "none (zero poses)"
    )


# ----------------------------------------------------------------------------------------------
# export
# ----------------------------------------------------------------------------------------------
class _MsgFactory:
    """Builds ROS 2 messages from a typestore."""

    def __init__(self, typestore: Any) -> None:
        self.ts = typestore
        self.T = typestore.types

    def time(self, t: float) -> Any:
        sec = math.floor(t)
        return self.T["builtin_interfaces/msg/Time"](
            sec=int(sec), nanosec=round((t - sec) * 1e9) % 1_000_000_000
        )

    def header(self, t: float, frame: str) -> Any:
        return self.T["std_msgs/msg/Header"](stamp=self.time(t), frame_id=frame)

    def quat(self, yaw: float = 0.0, R: NDArray[np.float64] | None = None) -> Any:
        if R is None:
            x, y, z, w = 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        else:
            x, y, z, w = _quat_from_R(R)
        return self.T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def pose(self, x: float, y: float, yaw: float) -> Any:
        P = self.T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
        return self.T["geometry_msgs/msg/Pose"](position=P, orientation=self.quat(yaw))

    def transform(self, t: float, parent: str, child: str, T: NDArray[np.float64]) -> Any:
        V = self.T["geometry_msgs/msg/Vector3"](x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3]))
        tr = self.T["geometry_msgs/msg/Transform"](translation=V, rotation=self.quat(R=T[:3, :3]))
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.header(t, parent), child_frame_id=child, transform=tr
        )

    def tf(self, transforms: list[Any]) -> Any:
        return self.T["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def image(self, t: float, rgb: NDArray[np.uint8]) -> Any:
        h, w = rgb.shape[:2]
        return self.T["sensor_msgs/msg/Image"](
            header=self.header(t, FRAME_CAMERA),
            height=h,
            width=w,
            encoding="rgb8",
            is_bigendian=0,
            step=w * 3,
            data=np.ascontiguousarray(rgb).reshape(-1),
        )

    def camera_info(self, t: float, cam: PinholeCamera) -> Any:
        K = cam.K
        P = np.hstack([K, np.zeros((3, 1))])
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self.T["sensor_msgs/msg/CameraInfo"](
            header=self.header(t, FRAME_CAMERA),
            height=cam.height,
            width=cam.width,
            distortion_model="plumb_bob",
            d=np.asarray(cam.dist, dtype=np.float64),
            k=K.reshape(-1),
            r=np.eye(3).reshape(-1),
            p=P.reshape(-1),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    def scan(self, t: float, ranges: NDArray[np.float32], rig: RigConfig, rate_hz: float) -> Any:
        lid = rig.lidar
        a = lid.angles()
        return self.T["sensor_msgs/msg/LaserScan"](
            header=self.header(t, FRAME_LASER),
            angle_min=float(a[0]),
            angle_max=float(a[-1]),
            angle_increment=float(lid.resolution_rad),
            time_increment=0.0,
            scan_time=float(1.0 / rate_hz),
            range_min=float(lid.range_min_m),
            range_max=float(lid.range_max_m),
            ranges=np.asarray(ranges, dtype=np.float32),
            intensities=np.zeros(0, dtype=np.float32),
        )

    def odom(self, t: float, pose: NDArray[np.float64], v: float = 0.0, w: float = 0.0) -> Any:
        cov = np.zeros(36)
        pwc = self.T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(*pose), covariance=cov)
        tw = self.twist(v, w)
        twc = self.T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov.copy())
        return self.T["nav_msgs/msg/Odometry"](
            header=self.header(t, FRAME_ODOM), child_frame_id=FRAME_BASE, pose=pwc, twist=twc
        )

    def twist(self, v: float, w: float) -> Any:
        V3 = self.T["geometry_msgs/msg/Vector3"]
        return self.T["geometry_msgs/msg/Twist"](
            linear=V3(x=float(v), y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=float(w))
        )

    def path(self, t: float, xy: NDArray[np.float64], yaw: NDArray[np.float64]) -> Any:
        poses = [
            self.T["geometry_msgs/msg/PoseStamped"](
                header=self.header(t, FRAME_MAP), pose=self.pose(x, y, th)
            )
            for (x, y), th in zip(xy, yaw, strict=True)
        ]
        return self.T["nav_msgs/msg/Path"](header=self.header(t, FRAME_MAP), poses=poses)

    def grid(
        self, t: float, data: NDArray[np.int8], resolution: float, origin: tuple[float, float, float]
    ) -> Any:
        h, w = data.shape
        info = self.T["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(t),
            resolution=float(resolution),
            width=w,
            height=h,
            origin=self.pose(*origin),
        )
        return self.T["nav_msgs/msg/OccupancyGrid"](
            header=self.header(t, FRAME_MAP), info=info, data=data.reshape(-1).astype(np.int8)
        )


def _quat_from_R(R: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return float(x), float(y), float(z), float(w)


class _BagOut:
    """A rosbag2 MCAP writer with one connection per topic and Humble-readable metadata."""

    def __init__(self, path: Path, typestore: Any) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        if path.exists():
            raise InputError("output bag exists already; choose a new path", path=path)
        self.ts = typestore
        self.writer = Writer(path, version=ROSBAG2_METADATA_VERSION, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns: dict[str, Any] = {}

    def write(self, topic: str, msgtype: str, t: float, msg: Any, latched: bool = False) -> None:
        if topic not in self.conns:
            qos = _latched_qos() if latched else ()
            self.conns[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.ts, offered_qos_profiles=qos
            )
        self.writer.write(self.conns[topic], round(t * 1e9), self.ts.serialize_cdr(msg, msgtype))

    def close(self) -> None:
        self.writer.close()


def _latched_qos() -> list[Any]:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    inf = QosTime(sec=2147483647, nsec=4294967295)
    return [
        Qos(
            QosHistory.KEEP_LAST,
            1,
            QosReliability.RELIABLE,
            QosDurability.TRANSIENT_LOCAL,
            inf,
            inf,
            QosLiveliness.AUTOMATIC,
            inf,
            False,
        )
    ]


def _static_tf(f: _MsgFactory, t: float, rig: RigConfig) -> Any:
    return f.tf(
        [
            f.transform(t, FRAME_BASE, FRAME_CAMERA, rig.camera.T_base_optical()),
            f.transform(t, FRAME_BASE, FRAME_LASER, rig.lidar.T_base_lidar()),
        ]
    )


def _pose_tf(f: _MsgFactory, t: float, pose: NDArray[np.float64]) -> Any:
    from floorline.geometry.transforms import pose2d_to_T

    return f.tf(
        [
            f.transform(t, FRAME_MAP, FRAME_ODOM, np.eye(4)),
            f.transform(t, FRAME_ODOM, FRAME_BASE, pose2d_to_T(pose)),
        ]
    )


def export_dataset_bag(
    dataset: str | Path, out: str | Path, distro: str = "humble", progress: bool = True
) -> int:
    """A dataset → rosbag2 (MCAP): image_raw, camera_info, scan, odom, tf, tf_static. Returns the frame count."""
    ds = Dataset.open(dataset)
    rig = ds.rig
    ts = typestore_for(distro)
    f = _MsgFactory(ts)
    bag = _BagOut(Path(out), ts)
    rate = rig.camera.rate_hz
    # Dataset images are rectified (DESIGN §4.3): publish the undistorted camera, as camera.yaml does, or
    # a consumer (import_bag among them) would undistort them a second time.
    cam = rig.camera.model().undistorted()
    try:
        t0 = float(EXPORT_EPOCH_S)
        bag.write("/tf_static", "tf2_msgs/msg/TFMessage", t0, _static_tf(f, t0, rig), latched=True)
        for i, rec in enumerate(tqdm(ds.frames, desc="export", unit="frame", disable=not progress)):
            t = t0 + i / rate
            pose = np.asarray(rec.pose, dtype=float)
            bag.write("/camera/image_raw", "sensor_msgs/msg/Image", t, f.image(t, ds.image(rec.id)))
            bag.write("/camera/camera_info", "sensor_msgs/msg/CameraInfo", t, f.camera_info(t, cam))
            bag.write("/scan", "sensor_msgs/msg/LaserScan", t, f.scan(t, ds.scan(rec.id), rig, rate))
            bag.write("/odom", "nav_msgs/msg/Odometry", t, f.odom(t, pose))
            bag.write("/tf", "tf2_msgs/msg/TFMessage", t, _pose_tf(f, t, pose))
    finally:
        bag.close()
    return len(ds.frames)


def export_run_bag(run: str | Path, out: str | Path, distro: str = "humble", progress: bool = True) -> int:
    """A navigation run folder (``floorline navigate --out``) → rosbag2 (MCAP).

    Topics: ``/odom``, ``/tf``, ``/tf_static``, ``/cmd_vel`` at the control rate; ``/plan`` (the local
    plan) per planning cycle; ``/map`` (the occupancy map at the end, latched); ``/camera/image_raw`` and
    ``/camera/camera_info`` for the frames the run recorded. Returns the number of messages.
    """
    run = Path(run)
    npz = run / "run.npz"
    if not npz.is_file():
        raise InputError("not a navigation run folder (run.npz missing)", path=run)
    rig = RigConfig.load(run / "rig.yaml")
    data = np.load(npz, allow_pickle=False)
    ts = typestore_for(distro)
    f = _MsgFactory(ts)
    bag = _BagOut(Path(out), ts)
    n = 0
    try:
        t0 = float(EXPORT_EPOCH_S)
        bag.write("/tf_static", "tf2_msgs/msg/TFMessage", t0, _static_tf(f, t0, rig), latched=True)
        traj_t, traj, cmd = data["traj_t"], data["trajectory"], data["cmd"]
        for k in tqdm(range(len(traj_t)), desc="export", unit="step", disable=not progress):
            t = t0 + float(traj_t[k])
            v, w = (float(cmd[k, 0]), float(cmd[k, 1])) if k < len(cmd) else (0.0, 0.0)
            bag.write("/odom", "nav_msgs/msg/Odometry", t, f.odom(t, traj[k], v, w))
            bag.write("/tf", "tf2_msgs/msg/TFMessage", t, _pose_tf(f, t, traj[k]))
            bag.write("/cmd_vel", "geometry_msgs/msg/Twist", t, f.twist(v, w))
            n += 3
        plan_t, plan_off, plan_xy, plan_yaw = (
            data["plan_t"],
            data["plan_offsets"],
            data["plan_xy"],
            data["plan_yaw"],
        )
        for k in range(len(plan_t)):
            a, b = int(plan_off[k]), int(plan_off[k + 1])
            t = t0 + float(plan_t[k])
            bag.write("/plan", "nav_msgs/msg/Path", t, f.path(t, plan_xy[a:b], plan_yaw[a:b]))
            n += 1
        cam = rig.camera.model().undistorted()  # the simulator renders the undistorted pinhole image
        frames_dir = run / "frames"
        index = (
            json.loads((frames_dir / "index.json").read_text())
            if (frames_dir / "index.json").is_file()
            else []
        )
        for item in index:
            t = t0 + float(item["t"])
            rgb = cv2.cvtColor(
                cv2.imread(str(frames_dir / item["file"]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
            )
            bag.write("/camera/image_raw", "sensor_msgs/msg/Image", t, f.image(t, rgb))
            bag.write("/camera/camera_info", "sensor_msgs/msg/CameraInfo", t, f.camera_info(t, cam))
            n += 2
        t_end = t0 + float(traj_t[-1]) if len(traj_t) else t0
        origin = tuple(float(x) for x in data["map_origin"])
        bag.write(
            "/map",
            "nav_msgs/msg/OccupancyGrid",
            t_end,
            f.grid(t_end, data["map_data"], float(data["map_resolution"]), origin),
            latched=True,
        )
        n += 1
    finally:
        bag.close()
    return n


def export_bag(source: str | Path, out: str | Path, distro: str = "humble", progress: bool = True) -> int:
    """Export a dataset folder or a navigation run folder (see the two functions above).

    The bag is written under a hidden name beside ``out`` and renamed into place once its
    ``metadata.yaml`` is written: a killed export leaves no metadata-less bag at ``out`` (issue 12).
    """
    from floorline.io.outputs import check_out_folder, staged_folder

    source = Path(source)
    out = Path(out)
    if out.exists():
        raise InputError("output bag exists already; choose a new path", path=out)
    if (source / "frames.jsonl").is_file():
        fn = export_dataset_bag
    elif (source / "run.npz").is_file():
        fn = export_run_bag
    else:
        raise InputError("neither a dataset (frames.jsonl) nor a navigation run (run.npz)", path=source)
    check_out_folder(out)
    with staged_folder(out, create=False) as stage:
        return fn(source, stage, distro, progress)


def bag_summary(bag: str | Path) -> dict[str, int]:
    """Message count per topic of a bag (any format ``AnyReader`` opens), sorted by topic."""
    from rosbags.highlevel import AnyReader

    bag = Path(bag)
    paths = reader_paths(bag)
    try:
        with AnyReader(paths) as reader:
            counts: dict[str, int] = {}
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
    except Exception as exc:  # rosbags raises several unrelated types for unreadable files
        raise BagError(f"cannot open as a ROS 1 or ROS 2 bag ({exc})", path=bag) from exc
    return dict(sorted(counts.items()))
