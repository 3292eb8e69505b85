"""ROS camera calibration YAML (``camera_info``) read and write.

The format is the one ``camera_calibration`` and ``camera_info_manager`` write::

    image_width: 640
    image_height: 480
    camera_name: camera
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
    projection_matrix: {rows: 3, cols: 4, data: [fx', 0, cx', 0, 0, fy', cy', 0, 0, 0, 1, 0]}

ROS and OpenCV share the pixel convention (integer coordinates at pixel centres), so ``camera_matrix``
maps straight onto :class:`PinholeCamera`. Only monocular calibrations are accepted: the rectification
matrix must be the identity (a stereo pair's rectified camera is not a pinhole with ``camera_matrix``).
``projection_matrix`` is checked for shape and finiteness but not used: floorline undistorts with the
same K (``PinholeCamera.undistort_pixels``), and writes ``P = [K | 0]``.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from floorline.geometry.camera import PinholeCamera
from floorline.geometry.errors import CalibrationError

_KNOWN_KEYS = {
    "image_width",
    "image_height",
    "camera_name",
    "camera_matrix",
    "distortion_model",
    "distortion_coefficients",
    "rectification_matrix",
    "projection_matrix",
}
# rational_polynomial has k1 k2 p1 p2 k3 k4 k5 k6; it is plumb_bob when k4..k6 are zero.
_DIST_MODELS = {"plumb_bob", "rational_polynomial"}


def read_camera_info(path: str | Path) -> PinholeCamera:
    """Load a ROS camera calibration YAML file into a :class:`PinholeCamera`.

    Raises:
        CalibrationError: the file is missing or unreadable, a field is missing, has the wrong type or
            shape, or describes a camera this model cannot represent (skew, stereo rectification,
            a non-plumb_bob distortion model). The message names the file and the field.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationError("camera calibration file not found", path=path)
    from floorline.io.yamlerr import yaml_problem

    try:
        data = yaml.safe_load(path.read_text())
    except UnicodeDecodeError as exc:
        raise CalibrationError("not a text file (binary data)", path=path) from exc
    except yaml.YAMLError as exc:
        raise CalibrationError(f"not valid YAML ({yaml_problem(exc)})", path=path) from exc
    return camera_from_info_dict(data, source=path)


def camera_from_info_dict(data: Any, source: str | Path = "<camera_info>") -> PinholeCamera:
    """Build a :class:`PinholeCamera` from an already parsed camera_info mapping (see :func:`read_camera_info`)."""
    if not isinstance(data, dict):
        raise CalibrationError("a camera calibration must be a mapping", path=source)
    for key in data:
        if key not in _KNOWN_KEYS:
            raise CalibrationError(
                f"unknown key (valid: {', '.join(sorted(_KNOWN_KEYS))})", path=source, field=str(key)
            )
    width = _positive_int(data, "image_width", source)
    height = _positive_int(data, "image_height", source)
    if "camera_name" in data and not isinstance(data["camera_name"], str | int | float):
        raise CalibrationError(
            f"expected a string, got {data['camera_name']!r}", path=source, field="camera_name"
        )

    K = _matrix(data, "camera_matrix", 3, 3, source)
    if abs(K[0, 1]) > 1e-9 * max(1.0, abs(K[0, 0])):
        raise CalibrationError(
            f"skew K[0][1] = {K[0, 1]} is not supported", path=source, field="camera_matrix"
        )
    if not (np.allclose(K[1, 0], 0.0) and np.allclose(K[2], [0.0, 0.0, 1.0])):
        raise CalibrationError(
            f"must have the form [fx 0 cx; 0 fy cy; 0 0 1], got {K.tolist()}",
            path=source,
            field="camera_matrix",
        )
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise CalibrationError(
            f"focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}",
            path=source,
            field="camera_matrix",
        )

    model = data.get("distortion_model", "plumb_bob")
    if model not in _DIST_MODELS:
        raise CalibrationError(
            f"distortion model {model!r} is not supported (plumb_bob, or rational_polynomial with k4..k6 = 0)",
            path=source,
            field="distortion_model",
        )
    dist = _coefficients(data, source)
    if len(dist) > 5:
        if any(abs(c) > 0.0 for c in dist[5:]):
            raise CalibrationError(
                f"coefficients k4..k6 = {dist[5:]} of the rational model are not supported",
                path=source,
                field="distortion_coefficients",
            )
        dist = dist[:5]
    if "rectification_matrix" in data:
        R = _matrix(data, "rectification_matrix", 3, 3, source)
        if not np.allclose(R, np.eye(3), atol=1e-6):
            raise CalibrationError(
                "only monocular calibrations (identity rectification) are supported",
                path=source,
                field="rectification_matrix",
            )
    if "projection_matrix" in data:
        _matrix(data, "projection_matrix", 3, 4, source)
    return PinholeCamera(
        width, height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), tuple(dist)
    )


def camera_info_dict(camera: PinholeCamera, camera_name: str = "camera") -> dict[str, Any]:
    """The camera_info mapping of ``camera`` (plumb_bob, identity rectification, ``P = [K | 0]``)."""
    K = camera.K
    P = np.hstack([K, np.zeros((3, 1))])
    return {
        "image_width": int(camera.width),
        "image_height": int(camera.height),
        "camera_name": str(camera_name),
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in K.ravel()]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [float(x) for x in camera.dist]},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in np.eye(3).ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(x) for x in P.ravel()]},
    }


def write_camera_info(camera: PinholeCamera, path: str | Path, camera_name: str = "camera") -> None:
    """Write ``camera`` as a ROS camera calibration YAML file, atomically (temporary file, then rename)."""
    path = Path(path)
    text = yaml.safe_dump(camera_info_dict(camera, camera_name), sort_keys=False, default_flow_style=None)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_image_size(
    camera: PinholeCamera, image_shape: tuple[int, ...], source: str | Path = "<image>"
) -> None:
    """Refuse an image whose size disagrees with the calibration (``image_shape`` is numpy's (H, W[, C]))."""
    h, w = int(image_shape[0]), int(image_shape[1])
    if (w, h) != (camera.width, camera.height):
        raise CalibrationError(
            f"image is {w}x{h} but the calibration is for {camera.width}x{camera.height}",
            path=source,
            field="image size",
        )


# --- field parsers ---------------------------------------------------------------------------------
def _positive_int(data: dict[str, Any], key: str, source: str | Path) -> int:
    if key not in data:
        raise CalibrationError("missing field", path=source, field=key)
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise CalibrationError(f"expected a positive integer, got {v!r}", path=source, field=key)
    return v


def _numbers(values: Any, source: str | Path, field: str) -> list[float]:
    if not isinstance(values, list | tuple):
        raise CalibrationError(f"expected a list of numbers, got {values!r}", path=source, field=field)
    out = []
    for i, x in enumerate(values):
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise CalibrationError(f"element {i} is not a finite number: {x!r}", path=source, field=field)
        out.append(float(x))
    return out


def _matrix(data: dict[str, Any], key: str, rows: int, cols: int, source: str | Path) -> np.ndarray:
    if key not in data:
        raise CalibrationError("missing field", path=source, field=key)
    m = data[key]
    if not isinstance(m, dict) or "data" not in m:
        raise CalibrationError("expected a mapping with rows, cols and data", path=source, field=key)
    for k in m:
        if k not in ("rows", "cols", "data"):
            raise CalibrationError("unknown key (valid: cols, data, rows)", path=source, field=f"{key}.{k}")
    if m.get("rows", rows) != rows or m.get("cols", cols) != cols:
        raise CalibrationError(
            f"expected {rows}x{cols}, got {m.get('rows')}x{m.get('cols')}",
            path=source,
            field=f"{key}.rows/cols",
        )
    vals = _numbers(m["data"], source, f"{key}.data")
    if len(vals) != rows * cols:
        raise CalibrationError(
            f"expected {rows * cols} numbers, got {len(vals)}", path=source, field=f"{key}.data"
        )
    return np.array(vals).reshape(rows, cols)


def _coefficients(data: dict[str, Any], source: str | Path) -> list[float]:
    key = "distortion_coefficients"
    if key not in data:
        return [0.0] * 5
    m = data[key]
    if not isinstance(m, dict) or "data" not in m:
        raise CalibrationError("expected a mapping with rows, cols and data", path=source, field=key)
    vals = _numbers(m["data"], source, f"{key}.data")
    n = (
        m.get("rows", 1) * m.get("cols", len(vals))
        if isinstance(m.get("rows", 1), int) and isinstance(m.get("cols", len(vals)), int)
        else -1
    )
    if n != len(vals):
        raise CalibrationError(
            f"rows x cols = {m.get('rows')}x{m.get('cols')} but data has {len(vals)} numbers",
            path=source,
            field=f"{key}.data",
        )
    if len(vals) not in (0, 4, 5, 8):
        raise CalibrationError(
            f"expected 5 coefficients (k1 k2 p1 p2 k3), got {len(vals)}", path=source, field=f"{key}.data"
        )
    return vals + [0.0] * max(0, 5 - len(vals))
