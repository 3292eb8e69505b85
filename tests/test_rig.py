"""Rig YAML: defaults, round trip, calibration files, and errors that name the key."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera
from floorline.geometry.camera_info import write_camera_info
from floorline.rig import CameraMount, LidarMount, RigConfig


def test_defaults_match_design():
    rig = RigConfig()
    assert (rig.camera.width, rig.camera.height, rig.camera.height_m) == (640, 480, 0.4)
    assert rig.lidar.n_beams == 1081  # 270° at 0.25°, both ends included
    a = rig.lidar.angles()
    assert a[0] == pytest.approx(-math.radians(135)) and a[-1] == pytest.approx(math.radians(135))
    assert rig.lidar.range_max_m == 8.0 and rig.robot.radius_m == 0.2


def test_full_circle_lidar_has_no_duplicate_beam():
    lid = LidarMount(fov_rad=2 * math.pi, resolution_rad=math.radians(1.0))
    a = lid.angles()
    assert len(a) == 360
    assert np.allclose(np.diff(a), math.radians(1.0))
    assert a[-1] - a[0] < 2 * math.pi - 1e-6


def test_save_load_round_trip(tmp_path):
    rig = RigConfig(camera=CameraMount(tilt_rad=math.radians(33), fx=400.0, dist=(0.1, 0, 0, 0, 0)))
    p = tmp_path / "rig.yaml"
    rig.save(p)
    back = RigConfig.load(p)
    assert back.camera.tilt_rad == pytest.approx(rig.camera.tilt_rad)
    assert back.lidar.resolution_rad == pytest.approx(rig.lidar.resolution_rad)
    assert back.camera.dist == rig.camera.dist
    assert np.allclose(back.camera.T_base_optical(), rig.camera.T_base_optical())


def test_hfov_and_calibration_file(tmp_path):
    rig = RigConfig.from_dict({"camera": {"hfov_deg": 90, "width": 320, "height": 240}})
    assert rig.camera.fx == pytest.approx(160.0)
    cam = PinholeCamera(800, 600, 700.0, 701.0, 399.0, 301.0, (-0.1, 0.01, 0, 0, 0))
    write_camera_info(cam, tmp_path / "camera.yaml")
    (tmp_path / "rig.yaml").write_text(
        yaml.safe_dump({"camera": {"calibration": "camera.yaml", "tilt_deg": 15}})
    )
    rig = RigConfig.load(tmp_path / "rig.yaml")
    assert rig.camera.model() == cam
    assert rig.camera.tilt_rad == pytest.approx(math.radians(15))


def test_T_lidar_optical_chains_the_mounts():
    rig = RigConfig()
    T = rig.T_lidar_optical()
    p_opt = np.array([0.1, -0.2, 2.0, 1.0])
    via_base = np.linalg.inv(rig.lidar.T_base_lidar()) @ rig.camera.T_base_optical() @ p_opt
    assert np.allclose(T @ p_opt, via_base)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"camera": {"focal": 1}}, "camera.focal"),
        ({"lidar": {"fov": 270}}, "lidar.fov"),
        ({"robots": {}}, "robots"),
        ({"camera": {"width": 640.5}}, "camera.width"),
        ({"camera": {"width": "640"}}, "camera.width"),
        ({"camera": {"tilt_deg": "down"}}, "camera.tilt_deg"),
        ({"camera": {"hfov_deg": 80, "width": "wide"}}, "camera.width"),
        ({"camera": {"dist": [0.1, "a"]}}, "camera.dist"),
        ({"lidar": {"range_max_m": True}}, "lidar.range_max_m"),
        ({"robot": {"radius_m": -0.2}}, "robot.radius_m"),
        ({"camera": [1, 2]}, "camera"),
        ({"lidar": 5}, "lidar"),
        ({"lidar": {"range_min_m": 9.0}}, "lidar.range_max_m"),
        ({"camera": {"tilt_deg": 95}}, "camera.tilt_deg"),
    ],
)
def test_bad_rig_names_the_key(tmp_path, data, field):
    p = tmp_path / "rig.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as info:
        RigConfig.load(p)
    assert info.value.field == field
    assert str(p) in str(info.value) and field in str(info.value)


def test_missing_and_invalid_rig_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        RigConfig.load(tmp_path / "none.yaml")
    p = tmp_path / "rig.yaml"
    p.write_text("camera: {width: [\n")
    with pytest.raises(InputError, match="YAML"):
        RigConfig.load(p)
    p.write_text("[1, 2]\n")
    with pytest.raises(InputError, match="mapping"):
        RigConfig.load(p)
    p.write_text("")  # an empty rig file is a mistake, not a request for defaults (issue 12)
    with pytest.raises(InputError, match=r"rig\.yaml: empty rig file"):
        RigConfig.load(p)
    p.write_text("{}\n")  # an explicit empty mapping still means: all defaults
    assert RigConfig.load(p) == RigConfig()
