"""ROS bags in and out (issue 5): round trip, ROS 1, rosbag2 sqlite3, errors, run export, CLI."""

from __future__ import annotations

import json
import math
import sqlite3
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from floorline.cli import cli
from floorline.dataset import Dataset, DatasetWriter, Frame
from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera, backproject_to_floor
from floorline.geometry.camera_info import write_camera_info
from floorline.io.rosbag import BagError, export_bag, import_bag, yaw_of_quaternion
from floorline.labeling import weak_label
from floorline.rig import RigConfig

W, H = 160, 120
WALL_M = (1.6, 2.0, 2.5, 3.0)  # distance of the wall ahead of base_link per frame
POSES = ((0.0, 0.0, 0.0), (0.5, -0.2, 0.3), (1.1, 0.4, -1.2), (2.0, 1.0, 3.0))


def small_rig() -> RigConfig:
    base = RigConfig()
    cam = PinholeCamera.from_fov(W, H, math.radians(80.0))
    return replace(
        base,
        camera=replace(
            base.camera,
            width=W,
            height=H,
            fx=float(cam.fx),
            fy=float(cam.fy),
            cx=float(cam.cx),
            cy=float(cam.cy),
        ),
        lidar=replace(base.lidar, resolution_rad=math.radians(1.0), range_noise_m=0.0),
    )


def wall_scan(rig: RigConfig, wall_m: float) -> np.ndarray:
    """Ranges to a wall perpendicular to x at ``wall_m`` ahead of base_link (inf where no return)."""
    a = rig.lidar.angles()
    with np.errstate(divide="ignore"):
        r = (wall_m - rig.lidar.forward_m) / np.cos(a)
    r[(np.cos(a) <= 1e-6) | (r > rig.lidar.range_max_m)] = np.inf
    return r.astype(np.float32)


def floor_image(rig: RigConfig, wall_m: float, seed: int) -> np.ndarray:
    """A checkered floor up to a grey wall at ``wall_m``, plus a little noise (so PNG bytes are non-trivial)."""
    cam = rig.camera.model()
    v, u = np.mgrid[0:H, 0:W]
    uv = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    pts, ok = backproject_to_floor(cam, rig.camera.T_base_optical(), uv)
    floor = ok & (pts[:, 0] < wall_m)
    img = np.empty((H * W, 3), np.uint8)
    img[:] = (150, 150, 160)
    tile = (np.floor(pts[floor, 0] / 0.2) + np.floor(pts[floor, 1] / 0.2)).astype(int) % 2
    img[floor] = np.where(tile[:, None] == 1, [200, 170, 120], [90, 60, 40])
    noise = np.random.default_rng(seed).integers(0, 8, size=img.shape, dtype=np.uint8)
    return (img + noise).reshape(H, W, 3)


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    rig = small_rig()
    out = tmp_path / "sim_ds"
    with DatasetWriter(out, rig, {"worlds": ["synthetic"]}) as w:
        for i, (d, pose) in enumerate(zip(WALL_M, POSES)):
            scan = wall_scan(rig, d)
            w.add(
                Frame(
                    image=floor_image(rig, d, i),
                    label=weak_label(scan, rig),
                    scan=scan,
                    world="synthetic",
                    pose=pose,
                    stamp=0.1 * i,
                    gt=(weak_label(scan, rig) == 1).astype(np.uint8),
                )
            )
    return out


def test_wall_labels_are_informative(dataset: Path) -> None:
    # The round trip below compares labels; make sure they are not all-ignore (which would compare trivially).
    ds = Dataset.open(dataset)
    lab = ds.label(0)
    assert (lab == 1).mean() > 0.1 and (lab == 0).mean() > 0.1


def test_round_trip_same_bytes_labels_poses(dataset: Path, tmp_path: Path) -> None:
    bag = tmp_path / "out_bag"
    assert export_bag(dataset, bag, progress=False) == len(POSES)
    ds = Dataset.open(dataset)
    back = tmp_path / "back"
    stats = import_bag(
        bag,
        back,
        image_topic="/camera/image_raw",
        scan_topic="/scan",
        camera_info_topic="/camera/camera_info",
        odom_topic="/odom",
        rig=ds.rig,
        progress=False,
    )
    assert (stats.images, stats.frames, stats.skipped_no_scan, stats.undistorted) == (4, 4, 0, False)
    assert stats.pose_source == "odom"
    got = Dataset.open(back)
    assert len(got) == len(ds)
    for a, b in zip(ds.frames, got.frames):
        assert np.array_equal(ds.image(a.id), got.image(b.id))
        assert (ds.path / "images" / f"{a.id:06d}.png").read_bytes() == (
            got.path / "images" / f"{b.id:06d}.png"
        ).read_bytes()
        assert np.array_equal(ds.label(a.id), got.label(b.id))
        assert np.array_equal(ds.scan(a.id), got.scan(b.id))
        np.testing.assert_allclose(b.pose, a.pose, atol=1e-9)
        assert got.gt(b.id) is None  # a bag carries no ground truth
    np.testing.assert_allclose([f.stamp for f in got.frames], [0.0, 0.1, 0.2, 0.3], atol=1e-6)
    assert got.rig.camera.model().K.tolist() == ds.rig.camera.model().K.tolist()
    assert got.meta["imported"]["frames"] == 4


def test_exported_dataset_bag_topics_and_tf(dataset: Path, tmp_path: Path) -> None:
    bag = tmp_path / "b"
    export_bag(dataset, bag, progress=False)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 8 and meta["storage_identifier"] == "mcap"
    rig = Dataset.open(dataset).rig
    with AnyReader([bag]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == {
            "/tf_static": 1,
            "/camera/image_raw": 4,
            "/camera/camera_info": 4,
            "/scan": 4,
            "/odom": 4,
            "/tf": 4,
        }
        conn = next(c for c in r.connections if c.topic == "/tf_static")
        _, _, raw = next(iter(r.messages(connections=[conn])))
        tfs = {t.child_frame_id: t for t in r.deserialize(raw, conn.msgtype).transforms}
    cam = tfs["camera_optical_frame"].transform
    T = rig.camera.T_base_optical()
    assert (cam.translation.x, cam.translation.z) == pytest.approx((T[0, 3], T[2, 3]))
    # The optical z axis (column 2 of R) is the quaternion's rotation of (0, 0, 1): check it points ahead and down.
    q = cam.rotation
    z_axis = np.array(
        [2 * (q.x * q.z + q.w * q.y), 2 * (q.y * q.z - q.w * q.x), 1 - 2 * (q.x * q.x + q.y * q.y)]
    )
    np.testing.assert_allclose(z_axis, T[:3, 2], atol=1e-12)
    assert tfs["laser"].transform.translation.z == pytest.approx(rig.lidar.height_m)


# ---------------------------------------------------------------------------------------------
# ROS 1
# ---------------------------------------------------------------------------------------------
def smooth_rgb(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A smooth, channel-distinct test pattern evaluated at (possibly fractional) pixel coordinates."""
    r = 128 + 100 * np.sin(u / 9.0) * np.cos(v / 11.0)
    g = 60 + 0.8 * v
    b = 220 - 1.0 * u
    return np.clip(np.stack([r, g, b], axis=-1), 0, 255)


def _header(ts, t: float, frame: str, ros1: bool):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9))
    if ros1:
        return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def _scan_msg(ts, t: float, rig: RigConfig, ranges: np.ndarray, ros1: bool):
    a = rig.lidar.angles()
    return ts.types["sensor_msgs/msg/LaserScan"](
        header=_header(ts, t, "laser", ros1),
        angle_min=float(a[0]),
        angle_max=float(a[-1]),
        angle_increment=float(rig.lidar.resolution_rad),
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.05,
        range_max=8.0,
        ranges=ranges.astype(np.float32),
        intensities=np.zeros(0, np.float32),
    )


def _image_msg(ts, t: float, img: np.ndarray, encoding: str, ros1: bool):
    h, w = img.shape[:2]
    ch = 1 if img.ndim == 2 else img.shape[2]
    return ts.types["sensor_msgs/msg/Image"](
        header=_header(ts, t, "camera", ros1),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * ch,
        data=np.ascontiguousarray(img).reshape(-1),
    )


def _camera_info_ros1(ts, t: float, cam: PinholeCamera):
    T = ts.types
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return T["sensor_msgs/msg/CameraInfo"](
        header=_header(ts, t, "camera", True),
        height=cam.height,
        width=cam.width,
        distortion_model="plumb_bob",
        D=np.asarray(cam.dist, float),
        K=cam.K.reshape(-1),
        R=np.eye(3).reshape(-1),
        P=np.hstack([cam.K, np.zeros((3, 1))]).reshape(-1),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


DIST = (-0.25, 0.06, 0.001, -0.001, 0.0)


def write_ros1_bag(path: Path, rig: RigConfig) -> tuple[np.ndarray, np.ndarray]:
    """A ROS 1 bag: 3 bgr8 images of a distorted lens, scans, camera info. Returns (raw RGB, ideal RGB)."""
    from rosbags.rosbag1 import Writer

    ts = get_typestore(Stores.ROS1_NOETIC)
    cam = replace(rig.camera.model(), dist=DIST)
    v, u = np.mgrid[0:H, 0:W].astype(float)
    ideal = smooth_rgb(u, v)
    # Raw pixel p shows the scene point whose ideal (undistorted) pixel is undistort(p).
    und = cam.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
    raw = np.rint(smooth_rgb(und[:, 0], und[:, 1])).astype(np.uint8).reshape(H, W, 3)
    with Writer(path) as w:
        ci = w.add_connection("/camera/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts)
        im = w.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        sc = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        for i in range(3):
            t = 100.0 + 0.1 * i
            ns = round(t * 1e9)
            msgs = (
                (ci, _camera_info_ros1(ts, t, cam), "sensor_msgs/msg/CameraInfo"),
                (im, _image_msg(ts, t, raw[..., ::-1], "bgr8", True), "sensor_msgs/msg/Image"),
                (sc, _scan_msg(ts, t + 0.01, rig, wall_scan(rig, 2.0), True), "sensor_msgs/msg/LaserScan"),
            )
            for conn, msg, mt in msgs:
                w.write(conn, ns, ts.serialize_ros1(msg, mt))
    return raw, np.rint(ideal).astype(np.uint8)


def test_ros1_bag_imports_and_undistorts(tmp_path: Path) -> None:
    rig = small_rig()
    bag = tmp_path / "robot.bag"
    raw, ideal = write_ros1_bag(bag, rig)
    stats = import_bag(
        bag,
        tmp_path / "ds",
        image_topic="/camera/image_raw",
        scan_topic="/scan",
        camera_info_topic="/camera/camera_info",
        rig=rig,
        progress=False,
    )
    assert (stats.frames, stats.undistorted, stats.pose_source) == (3, True, "none (zero poses)")
    ds = Dataset.open(tmp_path / "ds")
    assert ds.rig.camera.dist == (0.0,) * 5
    assert ds.rig.camera.fx == pytest.approx(rig.camera.fx)
    img = ds.image(0).astype(float)
    # Compare away from the border, where the remap samples outside the raw image.
    inner = (slice(12, H - 12), slice(12, W - 12))
    err_imported = np.abs(img[inner] - ideal[inner]).mean()
    err_raw = np.abs(raw[inner].astype(float) - ideal[inner]).mean()
    assert err_raw > 5.0  # the lens visibly bends the pattern
    assert err_imported < 0.5  # undistortion undoes it (measured 0.13: bilinear resampling and rounding)
    assert not np.array_equal(ds.image(0), raw)
    # bgr8 → RGB: the blue ramp falls with u, the green one rises with v.
    assert img[60, 20, 2] > img[60, 140, 2] and img[100, 80, 1] > img[20, 80, 1]
    np.testing.assert_array_equal(ds.scan(0), wall_scan(rig, 2.0))
    assert ds.meta["source"]["bag"] == str(bag)


# ---------------------------------------------------------------------------------------------
# rosbag2 sqlite3
# ---------------------------------------------------------------------------------------------
def write_ros2_sqlite_bag(path: Path, rig: RigConfig, scan_times: list[float]) -> dict[str, np.ndarray]:
    """Images at t = 10.0, 10.1, 10.2 on a JPEG CompressedImage topic and a mono8 topic; scans at ``scan_times``."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = get_typestore(Stores.ROS2_HUMBLE)
    rng = np.random.default_rng(3)
    out: dict[str, np.ndarray] = {}
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        cim = w.add_connection("/cam/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts)
        mono = w.add_connection("/cam/mono", "sensor_msgs/msg/Image", typestore=ts)
        sc = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        od = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for t in scan_times:
            msg = _scan_msg(ts, t, rig, wall_scan(rig, 2.5), False)
            w.write(sc, round(t * 1e9), ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
        for i in range(3):
            t = 10.0 + 0.1 * i
            rgb = floor_image(rig, 2.5, i)
            ok, jpg = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
            assert ok
            out[f"jpeg{i}"] = cv2.imdecode(jpg, cv2.IMREAD_COLOR)[..., ::-1]
            gray = rng.integers(0, 256, size=(H, W), dtype=np.uint8)
            out[f"mono{i}"] = gray
            cmsg = ts.types["sensor_msgs/msg/CompressedImage"](
                header=_header(ts, t, "camera", False), format="jpeg", data=jpg.reshape(-1)
            )
            w.write(cim, round(t * 1e9), ts.serialize_cdr(cmsg, "sensor_msgs/msg/CompressedImage"))
            mmsg = _image_msg(ts, t, gray, "mono8", False)
            w.write(mono, round(t * 1e9), ts.serialize_cdr(mmsg, "sensor_msgs/msg/Image"))
            T = ts.types
            yaw = 0.4 * i
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(i), y=-float(i), z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
                ),
            )
            V = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            om = T["nav_msgs/msg/Odometry"](
                header=_header(ts, t, "odom", False),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=V, angular=V), covariance=np.zeros(36)
                ),
            )
            w.write(od, round(t * 1e9), ts.serialize_cdr(om, "nav_msgs/msg/Odometry"))
    return out


def test_rosbag2_sqlite_compressed_and_mono(tmp_path: Path) -> None:
    rig = small_rig()
    bag = tmp_path / "r2"
    truth = write_ros2_sqlite_bag(bag, rig, [10.0, 10.1, 10.2])
    # A Humble-era bag stores no message definitions: drop them so the --distro fallback is exercised.
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DELETE FROM message_definitions")
    calib = tmp_path / "camera.yaml"
    write_camera_info(rig.camera.model(), calib)
    s1 = import_bag(
        bag,
        tmp_path / "jpeg",
        image_topic="/cam/compressed",
        scan_topic="/scan",
        camera_info=calib,
        odom_topic="/odom",
        rig=rig,
        distro="humble",
        progress=False,
    )
    s2 = import_bag(
        bag, tmp_path / "mono", image_topic="/cam/mono", scan_topic="/scan", rig=rig, progress=False
    )
    assert (s1.frames, s2.frames) == (3, 3)
    dj, dm = Dataset.open(tmp_path / "jpeg"), Dataset.open(tmp_path / "mono")
    for i in range(3):
        assert np.array_equal(dj.image(i), truth[f"jpeg{i}"])
        m = dm.image(i)
        assert np.array_equal(m[..., 0], truth[f"mono{i}"])
        assert np.array_equal(m[..., 0], m[..., 2])
        np.testing.assert_allclose(dj.frames[i].pose, (i, -i, 0.4 * i), atol=1e-12)
        assert np.array_equal(dj.label(i), weak_label(wall_scan(rig, 2.5), rig))


def test_missing_topic_lists_topics_and_types(tmp_path: Path) -> None:
    rig = small_rig()
    bag = tmp_path / "r2"
    write_ros2_sqlite_bag(bag, rig, [10.0])
    with pytest.raises(BagError) as e:
        import_bag(bag, tmp_path / "x", image_topic="/nope", scan_topic="/scan", rig=rig, progress=False)
    msg = str(e.value)
    assert "'/nope'" in msg and "--image-topic" in msg
    for part in (
        "/cam/compressed [sensor_msgs/msg/CompressedImage]",
        "/cam/mono [sensor_msgs/msg/Image]",
        "/scan [sensor_msgs/msg/LaserScan]",
        "/odom [nav_msgs/msg/Odometry]",
    ):
        assert part in msg
    with pytest.raises(BagError, match="expected sensor_msgs/msg/LaserScan"):
        import_bag(bag, tmp_path / "y", image_topic="/cam/mono", scan_topic="/odom", rig=rig, progress=False)


def test_images_without_scan_within_tolerance_are_skipped(tmp_path: Path) -> None:
    rig = small_rig()
    bag = tmp_path / "r2"
    # Scans near the first image only (8 ms after) and 0.3 s after the last one.
    write_ros2_sqlite_bag(bag, rig, [10.008, 10.5])
    st = import_bag(
        bag,
        tmp_path / "ds",
        image_topic="/cam/mono",
        scan_topic="/scan",
        rig=rig,
        tolerance_s=0.02,
        progress=False,
    )
    assert (st.images, st.frames, st.skipped_no_scan) == (3, 1, 2)
    ds = Dataset.open(tmp_path / "ds")
    assert len(ds) == 1 and ds.meta["imported"]["skipped_no_scan"] == 2
    # A loose tolerance pairs each image with its nearest scan: the middle one (10.1) takes 10.008.
    st = import_bag(
        bag,
        tmp_path / "ds2",
        image_topic="/cam/mono",
        scan_topic="/scan",
        rig=rig,
        tolerance_s=1.0,
        progress=False,
    )
    assert (st.frames, st.skipped_no_scan) == (3, 0)


def test_bad_inputs(tmp_path: Path) -> None:
    rig = small_rig()
    with pytest.raises(InputError, match="bag not found"):
        import_bag(tmp_path / "none", tmp_path / "o", image_topic="/a", scan_topic="/b", rig=rig)
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag")
    with pytest.raises(BagError, match="cannot open"):
        import_bag(junk, tmp_path / "o", image_topic="/a", scan_topic="/b", rig=rig)
    bag = tmp_path / "r2"
    write_ros2_sqlite_bag(bag, rig, [10.0])
    with pytest.raises(InputError, match="unknown ROS 2 distribution"):
        import_bag(
            bag, tmp_path / "o", image_topic="/cam/mono", scan_topic="/scan", rig=rig, distro="rolling"
        )
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(InputError, match="exists and is not empty"):
        import_bag(bag, tmp_path / "full", image_topic="/cam/mono", scan_topic="/scan", rig=rig)
    wrong = replace(rig, camera=replace(rig.camera, width=320, height=240))
    with pytest.raises(BagError, match="disagrees with the calibration"):
        import_bag(
            bag, tmp_path / "o2", image_topic="/cam/mono", scan_topic="/scan", rig=wrong, progress=False
        )


# ---------------------------------------------------------------------------------------------
# navigation run export
# ---------------------------------------------------------------------------------------------
def make_run(path: Path, rig: RigConfig) -> dict[str, int]:
    path.mkdir()
    rig.save(path / "rig.yaml")
    n = 25
    traj_t = np.arange(n) * 0.05
    traj = np.column_stack([np.linspace(0, 1.2, n), np.zeros(n), np.linspace(0, 0.5, n)])
    cmd = np.column_stack([np.full(n, 0.5), np.full(n, 0.2)])
    plan_t = np.array([0.0, 0.1, 0.2])
    sizes = [5, 7, 6]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    plan_xy = np.column_stack([np.linspace(0, 2, offsets[-1]), np.zeros(offsets[-1])])
    plan_yaw = np.zeros(offsets[-1])
    grid = np.full((20, 30), -1, np.int8)
    grid[5:15, 5:25] = 0
    grid[10, 10:20] = 100
    np.savez(
        path / "run.npz",
        traj_t=traj_t,
        trajectory=traj,
        cmd=cmd,
        plan_t=plan_t,
        plan_offsets=offsets,
        plan_xy=plan_xy,
        plan_yaw=plan_yaw,
        map_data=grid,
        map_resolution=np.float64(0.05),
        map_origin=np.array([-0.5, -0.5, 0.0]),
    )
    (path / "frames").mkdir()
    index = []
    for i in range(2):
        name = f"{i:06d}.png"
        cv2.imwrite(str(path / "frames" / name), floor_image(rig, 2.0, i)[..., ::-1])
        index.append({"t": 0.1 * i, "file": name})
    (path / "frames" / "index.json").write_text(json.dumps(index))
    return {"n": n, "plans": len(sizes), "frames": 2}


def test_run_export_topics_counts_and_humble_metadata(tmp_path: Path) -> None:
    rig = small_rig()
    run = tmp_path / "run"
    info = make_run(run, rig)
    bag = tmp_path / "run_bag"
    n_msgs = export_bag(run, bag, progress=False)
    with AnyReader([bag]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == {
            "/tf_static": 1,
            "/odom": info["n"],
            "/tf": info["n"],
            "/cmd_vel": info["n"],
            "/plan": info["plans"],
            "/camera/image_raw": info["frames"],
            "/camera/camera_info": info["frames"],
            "/map": 1,
        }
        assert n_msgs == sum(counts.values()) - 1  # the count excludes /tf_static
        by_topic = {c.topic: c for c in r.connections}
        maps = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[by_topic["/map"]])]
        plans = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[by_topic["/plan"]])]
        odoms = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[by_topic["/odom"]])]
        cmds = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[by_topic["/cmd_vel"]])]
    m = maps[0]
    assert (m.info.width, m.info.height, m.info.resolution) == (30, 20, pytest.approx(0.05))
    assert m.info.origin.position.x == pytest.approx(-0.5)
    assert np.array_equal(np.asarray(m.data).reshape(20, 30), np.load(run / "run.npz")["map_data"])
    assert [len(p.poses) for p in plans] == [5, 7, 6]
    assert yaw_of_quaternion(odoms[-1].pose.pose.orientation) == pytest.approx(0.5)
    assert odoms[-1].pose.pose.position.x == pytest.approx(1.2)
    assert (cmds[0].linear.x, cmds[0].angular.z) == (0.5, 0.2)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 8
    assert meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == n_msgs + 1
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    # Humble parses offered_qos_profiles as a YAML string of numeric enums (v9's strings break it).
    qos = yaml.safe_load(topics["/map"]["offered_qos_profiles"])
    assert isinstance(topics["/map"]["offered_qos_profiles"], str)
    assert qos[0]["durability"] == 1 and qos[0]["reliability"] == 1 and qos[0]["history"] == 1
    assert all(isinstance(v, int) for k, v in qos[0].items() if k in ("history", "depth", "durability"))
    assert topics["/map"]["type"] == "nav_msgs/msg/OccupancyGrid"


def test_export_refuses_existing_output_and_unknown_source(dataset: Path, tmp_path: Path) -> None:
    (tmp_path / "exists").mkdir()
    with pytest.raises(InputError, match="exists already"):
        export_bag(dataset, tmp_path / "exists", progress=False)
    with pytest.raises(InputError, match="neither a dataset"):
        export_bag(tmp_path, tmp_path / "nb", progress=False)


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------
def run_cli(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_cli_export_then_import(dataset: Path, tmp_path: Path) -> None:
    bag = tmp_path / "cli_bag"
    res = run_cli("export-bag", dataset, "--out", bag, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["source"] == "dataset" and out["count"] == 4 and out["metadata_version"] == 8
    assert out["topics"]["/scan"] == 4
    rig_file = dataset / "rig.yaml"
    res = run_cli(
        "import-bag",
        bag,
        "--out",
        tmp_path / "cli_ds",
        "--image-topic",
        "/camera/image_raw",
        "--scan-topic",
        "/scan",
        "--camera-info-topic",
        "/camera/camera_info",
        "--odom-topic",
        "/odom",
        "--rig",
        rig_file,
        "--tolerance",
        "0.01",
        "--project-at",
        "lidar-height",
        "--json",
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert (out["frames"], out["skipped"], out["undistorted"]) == (4, 0, False)
    assert out["label"]["project_at"] == "lidar-height"
    assert Dataset.open(tmp_path / "cli_ds").meta["label"]["project_at"] == "lidar-height"
    # Plain text summary.
    res = run_cli(
        "import-bag", bag, "--out", tmp_path / "cli_ds2", "--image-topic", "/camera/image_raw",
        "--scan-topic", "/scan", "--rig", rig_file,
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "4 frames from 4 images" in res.stdout and "skipped 0" in res.stdout


def test_cli_bad_input_is_one_line_exit_2(dataset: Path, tmp_path: Path) -> None:
    bag = tmp_path / "cli_bag"
    assert run_cli("export-bag", dataset, "--out", bag).exit_code == 0
    res = run_cli(
        "import-bag", bag, "--out", tmp_path / "d", "--image-topic", "/camera/image_raw",
        "--scan-topic", "/lidar", "--rig", dataset / "rig.yaml",
    )  # fmt: skip
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and "'/lidar' not in the bag" in lines[0]
        and "/scan [sensor_msgs/msg/LaserScan]" in lines[0]
    )
    res = run_cli(
        "import-bag", bag, "--out", tmp_path / "d", "--image-topic", "/camera/image_raw",
        "--scan-topic", "/scan", "--rig", dataset / "rig.yaml",
        "--camera-info-topic", "/camera/camera_info", "--camera-info", dataset / "camera.yaml",
    )  # fmt: skip
    assert res.exit_code == 2 and "not both" in res.stderr
    res = run_cli("export-bag", tmp_path / "missing", "--out", tmp_path / "b2")
    assert res.exit_code == 2 and "not found" in res.stderr


def test_export_publishes_the_rectified_camera(tmp_path: Path) -> None:
    # A rig with a lens model: the dataset's images are already rectified, so the bag's CameraInfo must
    # carry zero distortion, and importing it again must not undistort a second time.
    rig = small_rig()
    rig = replace(rig, camera=replace(rig.camera, dist=DIST))
    ds_path = tmp_path / "ds"
    scan = wall_scan(rig, 2.0)
    img = floor_image(rig, 2.0, 0)
    with DatasetWriter(ds_path, rig) as w:
        w.add(Frame(image=img, label=weak_label(scan, rig), scan=scan, world="w", pose=(0.0, 0.0, 0.0)))
    bag = tmp_path / "b"
    export_bag(ds_path, bag, progress=False)
    with AnyReader([bag]) as r:
        conn = next(c for c in r.connections if c.topic == "/camera/camera_info")
        _, _, raw = next(iter(r.messages(connections=[conn])))
        info = r.deserialize(raw, conn.msgtype)
    assert not np.any(info.d)
    # A bare .mcap file (without its metadata.yaml folder) opens too.
    st = import_bag(
        next(bag.glob("*.mcap")),
        tmp_path / "back",
        image_topic="/camera/image_raw",
        scan_topic="/scan",
        camera_info_topic="/camera/camera_info",
        rig=rig,
        progress=False,
    )
    assert st.undistorted is False
    assert np.array_equal(Dataset.open(tmp_path / "back").image(0), img)
