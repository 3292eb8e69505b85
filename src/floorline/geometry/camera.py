"""Pinhole camera with OpenCV (plumb_bob) distortion, projection and floor back-projection.

Pixel coordinates ``(u, v)``: u to the right, v down, origin at the top-left pixel's *centre*
(OpenCV's convention). Camera coordinates are in the *optical* frame: z forward, x right, y down.
Distortion coefficients are OpenCV's order ``(k1, k2, p1, p2, k3)``.

Paper correspondence: Eq. 1 is :meth:`PinholeCamera.project`; Eq. 3 is
:func:`floor_point_tilted_camera` (camera at height h pitched down by θ, the ray intersected with the
floor), and Eq. 4 is the same with θ = 0. :func:`backproject_to_floor` does the general case for any
camera pose ``T_world_optical``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.errors import InputError

FloatArray = NDArray[np.float64]

_EPS = 1e-9


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of a pinhole camera.

    Attributes:
        width, height: image size in pixels.
        fx, fy: focal lengths in pixels.
        cx, cy: principal point in pixels.
        dist: OpenCV distortion ``(k1, k2, p1, p2, k3)``; all zero for an undistorted (rectified) image.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise InputError(f"image size must be positive, got {self.width}x{self.height}", field="camera")
        if not (self.fx > 0 and self.fy > 0):
            raise InputError(
                f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}", field="camera"
            )
        d = tuple(float(x) for x in self.dist)
        if len(d) < 5:
            d = d + (0.0,) * (5 - len(d))
        if len(d) != 5:
            raise InputError(f"distortion needs 5 coefficients (k1 k2 p1 p2 k3), got {len(d)}", field="dist")
        object.__setattr__(self, "dist", d)

    @classmethod
    def from_fov(
        cls, width: int, height: int, hfov_rad: float, dist: ArrayLike | None = None
    ) -> PinholeCamera:
        """Square pixels, principal point at the image centre, horizontal field of view ``hfov_rad``."""
        f = (width / 2.0) / np.tan(hfov_rad / 2.0)
        return cls(
            width,
            height,
            f,
            f,
            (width - 1) / 2.0,
            (height - 1) / 2.0,
            tuple(dist) if dist is not None else (0,) * 5,
        )

    @property
    def K(self) -> FloatArray:
        """3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        return any(abs(c) > 0.0 for c in self.dist)

    @property
    def vfov_rad(self) -> float:
        """Vertical field of view (rad) of the undistorted image, from the top edge to the bottom edge.

        Pixel centres are integers, so the image spans rows -0.5 .. height-0.5 (the same edge-to-edge
        convention as :meth:`from_fov`; measuring between the outer pixel centres lost a pixel).
        """
        return float(
            np.arctan((self.cy + 0.5) / self.fy) + np.arctan((self.height - 0.5 - self.cy) / self.fy)
        )

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view (rad) of the undistorted image, edge to edge (inverse of :meth:`from_fov`)."""
        return float(np.arctan((self.cx + 0.5) / self.fx) + np.arctan((self.width - 0.5 - self.cx) / self.fx))

    def undistorted(self) -> PinholeCamera:
        """The same intrinsics with zero distortion: the camera of a rectified image."""
        return PinholeCamera(self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    def scaled(self, width: int, height: int) -> PinholeCamera:
        """Intrinsics of the image resized to ``width``×``height`` (pixel-centre convention kept)."""
        sx, sy = width / self.width, height / self.height
        return PinholeCamera(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            self.dist,
        )

    # --- distortion on normalised coordinates -------------------------------------------------
    def distort_normalized(self, xy: ArrayLike) -> FloatArray:
        """Apply OpenCV's plumb_bob model to (N, 2) normalised coordinates ``(X/Z, Y/Z)``."""
        k1, k2, p1, p2, k3 = self.dist
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.column_stack([xd, yd])

    def undistort_normalized(self, xy_d: ArrayLike, iterations: int = 50) -> FloatArray:
        """Invert :meth:`distort_normalized` by fixed-point iteration (OpenCV's method, run to convergence)."""
        k1, k2, p1, p2, k3 = self.dist
        xy_d = np.asarray(xy_d, dtype=float).reshape(-1, 2)
        if not self.has_distortion:
            return xy_d.copy()
        x, y = xy_d[:, 0].copy(), xy_d[:, 1].copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x_new = (xy_d[:, 0] - dx) * icdist
            y_new = (xy_d[:, 1] - dy) * icdist
            if (
                np.max(np.abs(x_new - x), initial=0.0) < 1e-14
                and np.max(np.abs(y_new - y), initial=0.0) < 1e-14
            ):
                x, y = x_new, y_new
                break
            x, y = x_new, y_new
        return np.column_stack([x, y])

    # --- pixels <-> rays ------------------------------------------------------------------------
    def pixels_to_normalized(self, uv: ArrayLike, undistort: bool = True) -> FloatArray:
        """(N, 2) pixels to normalised coordinates, removing distortion when ``undistort``."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        xy = np.column_stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy])
        return self.undistort_normalized(xy) if undistort else xy

    def normalized_to_pixels(self, xy: ArrayLike, distort: bool = True) -> FloatArray:
        """(N, 2) normalised coordinates to pixels, applying distortion when ``distort``."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if distort and self.has_distortion:
            xy = self.distort_normalized(xy)
        return np.column_stack([self.fx * xy[:, 0] + self.cx, self.fy * xy[:, 1] + self.cy])

    def undistort_pixels(self, uv: ArrayLike) -> FloatArray:
        """Distorted pixels to the pixels of the undistorted image with the same K (like cv2.undistortPoints with P=K)."""
        return self.normalized_to_pixels(self.pixels_to_normalized(uv, undistort=True), distort=False)

    def pixel_rays(self, uv: ArrayLike, undistort: bool = True) -> FloatArray:
        """(N, 3) ray directions ``(x, y, 1)`` in the optical frame through (N, 2) pixels (not unit length)."""
        xy = self.pixels_to_normalized(uv, undistort=undistort)
        return np.column_stack([xy, np.ones(len(xy))])

    def project(self, points_cam: ArrayLike, distort: bool = False) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Paper Eq. 1: (N, 3) optical-frame points to (N, 2) pixels ``K P / Z``.

        Returns the pixels and a mask of points in front of the camera (Z > 0); pixels of points
        behind it are NaN. ``distort`` applies the lens model (for a raw, unrectified image).
        """
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        valid = p[:, 2] > _EPS
        z = np.where(valid, p[:, 2], np.nan)
        xy = p[:, :2] / z[:, None]
        return self.normalized_to_pixels(xy, distort=distort), valid

    def in_image(self, uv: ArrayLike, margin: float = 0.5) -> NDArray[np.bool_]:
        """Pixels that fall inside the image (pixel centres from 0 to size-1, ± ``margin``)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= -margin)
                & (uv[:, 0] <= self.width - 1 + margin)
                & (uv[:, 1] >= -margin)
                & (uv[:, 1] <= self.height - 1 + margin)
            )


def project_world(
    camera: PinholeCamera, T_world_optical: ArrayLike, points_world: ArrayLike, distort: bool = False
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Project (N, 3) world points into pixels for a camera at ``T_world_optical``; see :meth:`PinholeCamera.project`."""
    T = np.asarray(T_world_optical, dtype=float)
    R, t = T[:3, :3], T[:3, 3]
    p_cam = (np.asarray(points_world, dtype=float).reshape(-1, 3) - t) @ R
    return camera.project(p_cam, distort=distort)


def backproject_to_floor(
    camera: PinholeCamera,
    T_world_optical: ArrayLike,
    uv: ArrayLike,
    undistort: bool = False,
    floor_z: float = 0.0,
    max_range_m: float = np.inf,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Intersect the rays through (N, 2) pixels with the floor plane ``z = floor_z`` (world frame).

    Args:
        camera: intrinsics.
        T_world_optical: pose of the optical frame in the world (4×4).
        uv: pixels; of the undistorted image unless ``undistort`` (then they are raw pixels).
        max_range_m: points farther than this (horizontal distance from the camera) are invalid.

    Returns:
        (N, 3) world points (NaN where invalid) and the validity mask: the ray must point down and
        hit the floor in front of the camera.
    """
    T = np.asarray(T_world_optical, dtype=float)
    d = camera.pixel_rays(uv, undistort=undistort) @ T[:3, :3].T
    o = T[:3, 3]
    dz = d[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (floor_z - o[2]) / dz
    valid = (dz < -_EPS) & (t > 0)
    pts = o + t[:, None] * d
    horiz = np.hypot(pts[:, 0] - o[0], pts[:, 1] - o[1])
    valid &= horiz <= max_range_m
    pts[~valid] = np.nan
    return pts, valid


def floor_point_tilted_camera(
    camera: PinholeCamera, uv: ArrayLike, height_m: float, tilt_rad: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Paper Eq. 3 (Eq. 4 when ``tilt_rad`` = 0): the floor point seen at undistorted pixel (u, v).

    For a camera ``height_m`` above the floor whose optical axis is pitched down by ``tilt_rad`` and
    whose x axis is parallel to the floor, the point in the **optical frame** is

        Z_c = f_y h / (cos θ (v − c_y) + sin θ f_y),  X_c = (u − c_x)/f_x · Z_c,  Y_c = (v − c_y)/f_y · Z_c.

    The paper then applies ``R⁻¹(·) + C``; here that is left to the caller's ``T_world_optical``.
    Pixels whose denominator is ≤ 0 look at or above the horizon: invalid (NaN).
    """
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    denom = np.cos(tilt_rad) * (uv[:, 1] - camera.cy) + np.sin(tilt_rad) * camera.fy
    valid = denom > _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        zc = np.where(valid, camera.fy * height_m / denom, np.nan)
    xc = (uv[:, 0] - camera.cx) / camera.fx * zc
    yc = (uv[:, 1] - camera.cy) / camera.fy * zc
    return np.column_stack([xc, yc, zc]), valid


def horizon_row(camera: PinholeCamera, tilt_rad: float) -> float:
    """Image row (undistorted, may lie outside the image) where the floor meets the horizon."""
    return float(camera.cy - camera.fy * np.tan(tilt_rad))
