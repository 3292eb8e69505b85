"""ROS camera calibration YAML read/write."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera
from floorline.geometry.camera_info import check_image_size, read_camera_info, write_camera_info

# Written by ROS camera_calibration (format of its ost.yaml), numbers from a real 640x480 webcam.
ROS_YAML = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [617.201, 0.0, 324.173, 0.0, 617.362, 242.058, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1136, -0.2436, 0.0011, 0.0026, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [627.0, 0.0, 325.1, 0.0, 0.0, 628.4, 242.3, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_reads_ros_calibration(tmp_path):
    p = tmp_path / "ost.yaml"
    p.write_text(ROS_YAML)
    cam = read_camera_info(p)
    assert (cam.width, cam.height) == (640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (617.201, 617.362, 324.173, 242.058)
    assert cam.dist == (0.1136, -0.2436, 0.0011, 0.0026, 0.0)


finite = st.floats(-0.5, 0.5, allow_nan=False)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(16, 4000),
    st.integers(16, 3000),
    st.floats(50, 3000),
    st.floats(50, 3000),
    st.floats(-10, 4000),
    st.floats(-10, 3000),
    st.tuples(finite, finite, finite, finite, finite),
)
def test_round_trip(tmp_path_factory, w, h, fx, fy, cx, cy, dist):
    cam = PinholeCamera(w, h, fx, fy, cx, cy, dist)
    p = tmp_path_factory.mktemp("ci") / "camera.yaml"
    write_camera_info(cam, p, camera_name="front")
    assert read_camera_info(p) == cam  # floats survive YAML exactly (repr round-trips)
    data = yaml.safe_load(p.read_text())
    assert data["camera_name"] == "front"
    assert data["distortion_model"] == "plumb_bob"
    P = np.array(data["projection_matrix"]["data"]).reshape(3, 4)
    assert np.allclose(P[:, :3], cam.K) and np.allclose(P[:, 3], 0.0)
    assert np.allclose(np.array(data["rectification_matrix"]["data"]).reshape(3, 3), np.eye(3))


def test_write_leaves_no_temporary_files(tmp_path):
    write_camera_info(PinholeCamera(64, 48, 50, 50, 31.5, 23.5), tmp_path / "c.yaml")
    assert [f.name for f in tmp_path.iterdir()] == ["c.yaml"]


def _broken(tmp_path, edit):
    data = yaml.safe_load(ROS_YAML)
    edit(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.pop("image_width"), "image_width"),
        (lambda d: d.update(image_height="480"), "image_height"),
        (lambda d: d.update(image_height=True), "image_height"),
        (lambda d: d.update(lens="wide"), "lens"),
        (lambda d: d["camera_matrix"].update(data=[1, 2, 3]), "camera_matrix.data"),
        (lambda d: d["camera_matrix"].update(rows=2), "camera_matrix.rows/cols"),
        (lambda d: d["camera_matrix"]["data"].__setitem__(1, 3.0), "camera_matrix"),
        (lambda d: d["camera_matrix"]["data"].__setitem__(0, -600.0), "camera_matrix"),
        (lambda d: d["camera_matrix"]["data"].__setitem__(4, "x"), "camera_matrix.data"),
        (lambda d: d.update(camera_matrix=[1, 2]), "camera_matrix"),
        (lambda d: d.update(distortion_model="equidistant"), "distortion_model"),
        (lambda d: d["distortion_coefficients"].update(data=[0.1, 0.2, 0.3]), "distortion_coefficients.data"),
        (lambda d: d["rectification_matrix"]["data"].__setitem__(1, 0.2), "rectification_matrix"),
        (lambda d: d["projection_matrix"].update(data=[0.0] * 9), "projection_matrix.data"),
    ],
)
def test_errors_name_file_and_field(tmp_path, edit, field):
    p = _broken(tmp_path, edit)
    with pytest.raises(InputError) as info:
        read_camera_info(p)
    assert str(p) in str(info.value)
    assert info.value.field == field
    assert field in str(info.value)


def test_missing_and_unparsable_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_camera_info(tmp_path / "nope.yaml")
    p = tmp_path / "x.yaml"
    p.write_text("image_width: [1, 2\n")
    with pytest.raises(InputError, match="YAML"):
        read_camera_info(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="mapping"):
        read_camera_info(p)


def test_rational_model_with_zero_extra_terms_and_missing_distortion(tmp_path):
    p = _broken(
        tmp_path,
        lambda d: (
            d.update(distortion_model="rational_polynomial"),
            d["distortion_coefficients"].update(cols=8, data=[0.1, -0.2, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0]),
        ),
    )
    assert read_camera_info(p).dist == (0.1, -0.2, 0.0, 0.0, 0.01)
    p = _broken(tmp_path, lambda d: d.pop("distortion_coefficients"))
    assert read_camera_info(p).dist == (0.0,) * 5
    p = _broken(
        tmp_path,
        lambda d: (
            d.update(distortion_model="rational_polynomial"),
            d["distortion_coefficients"].update(cols=8, data=[0.1, -0.2, 0.0, 0.0, 0.01, 0.3, 0.0, 0.0]),
        ),
    )
    with pytest.raises(InputError, match="k4"):
        read_camera_info(p)


def test_image_size_check():
    cam = PinholeCamera(640, 480, 500, 500, 319.5, 239.5)
    check_image_size(cam, (480, 640, 3))
    with pytest.raises(InputError, match="320x240"):
        check_image_size(cam, (240, 320, 3), source="img.png")
