"""Synthetic thin poles pasted into training frames, with exact labels (issue 11, thin obstacles).

Why: the camera's collisions are mostly thin supports (a lamp's 2.4 cm pole, a coat stand's pole,
table legs). The weak labels mark a pole only where the 0.2 m scan plane meets it, and the training
worlds' poles are no thinner than 3.6 cm. A planar lidar can never label a base that lies below its
scan plane. A pasted pole's label is known exactly, because it is drawn: the columns it covers are
non-drivable from its floor contact up (the weak labels' own convention, column-wise free space),
whatever its width, colour or base.

Geometry (optical frame: z forward, x right, y down; a camera ``h`` above a flat floor, pitched down
by θ, x axis level). The floor seen at row ``v`` lies at depth

    Z_c = f_y h / (cos θ (v − c_y) + sin θ f_y)        (paper Eq. 3, ``geometry.camera``)

and the world's up direction is ``(0, −cos θ, −sin θ)`` in that frame. A pole of diameter ``d`` on
the floor at ``(X_c, Y_c, Z_c)`` is drawn as the image of its axis from the floor to its top, with
half-width ``f_x d / (2 Z)`` at each end. A base disc of radius ``R`` and thickness ``t`` is drawn as
its silhouette: per column, from the far rim of its top face to the near rim on the floor.

Occlusion: a pole stands *in front of* whatever the frame shows behind it, so it is pasted only where
every column it covers is drivable from its contact row down (nothing nearer in that column), and
never on an ignored pixel. A pole that finds no such place is skipped.

Round 19 (BENCHMARKS.md, the model card) trained the bundled model with ``--poles 0.5`` and no bases:
bases made floor decals read as obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera, floor_point_tilted_camera

IGNORE = 255


@dataclass(frozen=True)
class FloorGeometry:
    """A level-mounted, downward-pitched camera over a flat floor, at the training image's size.

    ``camera``: the undistorted intrinsics of the resized training frame (``PinholeCamera.scaled``);
    ``height_m``: camera above the floor [m]; ``tilt_rad``: pitch below horizontal [rad].
    """

    camera: PinholeCamera
    height_m: float
    tilt_rad: float

    @property
    def fx_px(self) -> float:
        return self.camera.fx

    @property
    def fy_px(self) -> float:
        return self.camera.fy

    @property
    def cx_px(self) -> float:
        return self.camera.cx

    @property
    def cy_px(self) -> float:
        return self.camera.cy

    def floor_point(self, u: float, v: float) -> tuple[float, float, float] | None:
        """The floor point ``(X, Y, Z)`` [m, optical frame] seen at pixel (u, v); None above the horizon
        (paper Eq. 3, :func:`floorline.geometry.camera.floor_point_tilted_camera`)."""
        p, valid = floor_point_tilted_camera(self.camera, [(u, v)], self.height_m, self.tilt_rad)
        if not valid[0]:
            return None
        return float(p[0, 0]), float(p[0, 1]), float(p[0, 2])

    def project(self, p: tuple[float, float, float]) -> tuple[float, float] | None:
        """Pixel (u, v) of an optical-frame point; None nearer than 5 cm to the camera plane (a pole
        drawn that close would be wider than the frame)."""
        if p[2] <= 0.05:
            return None
        uv, _ = self.camera.project([p])
        return float(uv[0, 0]), float(uv[0, 1])

    def up(self) -> tuple[float, float, float]:
        """The world's up direction in the optical frame (unit)."""
        return 0.0, -math.cos(self.tilt_rad), -math.sin(self.tilt_rad)


@dataclass(frozen=True)
class PoleConfig:
    """What is pasted: per frame, with probability ``prob``, ``count`` poles (both inclusive).

    ``diameter_m``: pole diameter [m], drawn log-uniform; ``height_m``: its height above the floor [m];
    ``base_prob``: chance of a flat base disc under it, of radius ``base_radius_m`` [m] and thickness
    ``base_thickness_m`` [m]; ``texture_prob``: chance that the pole wears a patch of the frame itself
    (an object crop: colour stops saying "obstacle") instead of a flat colour.
    """

    prob: float = 0.0
    count: tuple[int, int] = (1, 3)
    diameter_m: tuple[float, float] = (0.012, 0.06)
    height_m: tuple[float, float] = (0.3, 1.9)
    # off: measured in round 19 (BENCHMARKS.md) on held-out train-split worlds, pasted bases at 0.5 cut
    # the thin columns missed further (23 % against 28 % without bases, 31 % for the bundled model) but
    # raised false near obstacles by 43 % (floor decals read as bases), and drove 12/24 against 14/24
    base_prob: float = 0.0
    base_radius_m: tuple[float, float] = (0.06, 0.22)
    base_thickness_m: tuple[float, float] = (0.01, 0.05)
    texture_prob: float = 0.4

    def validate(self) -> None:
        for name in ("prob", "base_prob", "texture_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"must be a probability in [0, 1], got {v}", field=f"poles.{name}")
        for name in ("count", "diameter_m", "height_m", "base_radius_m", "base_thickness_m"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi and math.isfinite(hi)) or (name != "count" and lo <= 0):
                raise InputError(f"must be a range 0 < lo ≤ hi, got {(lo, hi)}", field=f"poles.{name}")


def _coverage(centre: np.ndarray, half: np.ndarray, width: int) -> np.ndarray:
    """Fraction of each pixel column [0, width) covered by the intervals centre ± half (rows × width).

    Pixel ``j`` spans ``[j − ½, j + ½]``; so a pole 0.3 px wide still darkens its column by 0.3.
    """
    j = np.arange(width, dtype=np.float64)[None, :]
    lo = (centre - half)[:, None]
    hi = (centre + half)[:, None]
    return np.clip(np.minimum(j + 0.5, hi) - np.maximum(j - 0.5, lo), 0.0, 1.0)


def _shade(alpha: np.ndarray, centre: np.ndarray, half: np.ndarray, light: float) -> np.ndarray:
    """Lambertian shading across a cylinder [0.35, 1]: lit from ``light`` (−1 left .. 1 right)."""
    j = np.arange(alpha.shape[1], dtype=np.float64)[None, :]
    s = np.clip((j - centre[:, None]) / np.maximum(half[:, None], 0.5), -1.0, 1.0)
    # the surface normal's x component is s, its z component √(1 − s²); the light is in the x–z plane
    nz = np.sqrt(1.0 - s * s)
    lx, lz = light, math.sqrt(max(1.0 - light * light, 0.0))
    return 0.35 + 0.65 * np.clip(s * lx + nz * lz, 0.0, 1.0)


def _appearance(
    rng: np.random.Generator, image: np.ndarray, rows: int, cols: int, p_tex: float
) -> np.ndarray:
    """rows × cols × 3 colours: a patch of ``image`` (an object crop) or a flat random colour."""
    h, w = image.shape[:2]
    if rng.uniform() < p_tex and h >= rows and w >= cols:
        r0 = int(rng.integers(0, h - rows + 1))
        c0 = int(rng.integers(0, w - cols + 1))
        return image[r0 : r0 + rows, c0 : c0 + cols].astype(np.float64)
    return np.broadcast_to(rng.uniform(0.0, 1.0, size=3), (rows, cols, 3)).astype(np.float64)


def contact_pixel(label: np.ndarray, u_frac: float, v_frac: float) -> tuple[float, float] | None:
    """A floor contact for a pasted object: column ``u_frac`` of the width, and ``v_frac`` of the way
    from that column's first drivable row down to the bottom row; None where the column has no
    drivable pixel. Both fractions in [0, 1] (drawn by the caller, so a refused place costs the same
    draws as a pasted one)."""
    h, w = label.shape
    u = u_frac * (w - 1)
    free = np.flatnonzero(label[:, round(u)] == 1)
    if free.size == 0:
        return None
    return u, float(free[0] + v_frac * (h - 1 - free[0]))


def _free_at(label: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> bool:
    """Whether every listed column is drivable at its listed row and at every row below it.

    Below the pole's contact, an obstacle pixel would be *nearer* than the pole: the pole would be hidden.
    """
    h = label.shape[0]
    for c, r in zip(cols.tolist(), rows.tolist()):
        if not 0 <= r < h or np.any(label[r:, c] != 1):
            return False
    return True


@dataclass(frozen=True)
class Pole:
    """One pole to draw: its floor contact seen at pixel (``u_px``, ``v_px``) of the training frame,
    ``diameter_m`` and ``height_m`` [m], an optional base disc (``base_radius_m`` 0: none;
    ``base_thickness_m`` [m]), the light's side (−1 left .. 1 right), a colour per image row
    (H×3, RGB in [0, 1]: a flat colour or a strip of some frame) and the base's colour (3,)."""

    u_px: float
    v_px: float
    diameter_m: float
    height_m: float
    base_radius_m: float
    base_thickness_m: float
    light: float
    rgb_rows: np.ndarray
    base_rgb: np.ndarray


def paste_poles(
    image: np.ndarray,
    label: np.ndarray,
    rng: np.random.Generator,
    geometry: FloorGeometry,
    config: PoleConfig,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Paste up to ``config.count`` thin poles standing on the frame's floor, drawn from ``rng``.

    Args:
        image: H×W×3 float RGB in [0, 1] at the training size.
        label: H×W uint8 (1 drivable, 0 not, 255 ignore), column-wise free space.
        rng: every draw comes from it.
        geometry: the camera over the floor, at this image's size.
        config: what to paste (``prob`` is the caller's to apply).

    Returns:
        (image, label, pasted): copies with the poles drawn and labelled (:func:`draw_pole`), and how
        many were pasted. A pole's contact is drawn on a drivable pixel of a random column.
    """
    h = label.shape[0]
    img = image.astype(np.float32, copy=True)
    lab = label.copy()
    n = int(rng.integers(config.count[0], config.count[1] + 1))
    pasted = 0
    for _ in range(n):
        # every draw for this pole up front, so a rejected place costs the same draws as a pasted one
        u_foot, v_u = rng.uniform(0.0, 1.0, size=2)
        d = math.exp(rng.uniform(math.log(config.diameter_m[0]), math.log(config.diameter_m[1])))
        height = float(rng.uniform(*config.height_m))
        with_base = rng.uniform() < config.base_prob
        base_r = max(float(rng.uniform(*config.base_radius_m)), 1.5 * d)
        base_t = float(rng.uniform(*config.base_thickness_m))
        light = float(rng.uniform(-1.0, 1.0))
        rgb_rows = _appearance(rng, image, h, 1, config.texture_prob)[:, 0]
        base_rgb = _appearance(rng, image, 1, 1, 0.0)[0, 0]
        at = contact_pixel(lab, u_foot, v_u)
        if at is None:
            continue
        pole = Pole(*at, d, height, base_r if with_base else 0.0, base_t, light, rgb_rows, base_rgb)
        out = draw_pole(img, lab, pole, geometry)
        if out is not None:
            img, lab = out
            pasted += 1
    return img, lab, pasted


def draw_pole(
    image: np.ndarray, label: np.ndarray, pole: Pole, geometry: FloorGeometry
) -> tuple[np.ndarray, np.ndarray] | None:
    """``pole`` drawn into copies of ``image`` (H×W×3 float in [0, 1]) and ``label``; None where it
    cannot stand (contact above the horizon, less than 2 rows in view, or hidden: see the module).

    Each covered column (coverage ≥ ½ in some row) is non-drivable from its lowest covered row up;
    columns covered less than ½ are ignored from there up, so neither class is taught on a sliver.
    """
    h, w = label.shape
    up = geometry.up()
    foot = geometry.floor_point(pole.u_px, pole.v_px)
    if foot is None:
        return None
    s_top = _visible_height(geometry, foot, pole.height_m)
    with_base = pole.base_radius_m > 0.0
    # on a base, the pole rises from the base's top face
    s_min = pole.base_thickness_m if with_base else 0.0
    if s_top is None or s_top <= s_min:
        return None
    r0 = max(math.floor(_row_at(geometry, foot, s_top) + 0.5), 0)
    r1 = min(math.floor(_row_at(geometry, foot, s_min) + 0.5), h - 1)
    if r1 - r0 < 2:
        return None
    rows = np.arange(r0, r1 + 1, dtype=np.float64)
    # the axis point seen at each row (exact perspective): height s above the foot, depth z, column
    dv = rows - geometry.cy_px
    s_row = np.clip(
        (dv * foot[2] - geometry.fy_px * foot[1]) / (geometry.fy_px * up[1] - dv * up[2]), s_min, s_top
    )
    z = foot[2] + s_row * up[2]
    centre = geometry.cx_px + geometry.fx_px * foot[0] / z
    half = 0.5 * geometry.fx_px * pole.diameter_m / z
    alpha = _coverage(centre, half, w)  # (rows, w)
    covered = alpha.max(axis=0)
    any_rows = alpha > 0.0
    cols = np.flatnonzero(any_rows.any(axis=0))
    if cols.size == 0:
        return None
    # lowest row with any coverage, per column
    low = np.full(w, -1, dtype=np.int64)
    low[cols] = r0 + (any_rows.shape[0] - 1 - np.argmax(any_rows[::-1, cols], axis=0))
    b_alpha = None
    if with_base:
        b_alpha, b_low = _base_silhouette(geometry, foot, pole.base_radius_m, pole.base_thickness_m, h, w)
        covered = np.maximum(covered, b_alpha.max(axis=0))
        low = np.maximum(low, b_low)
        cols = np.flatnonzero(low >= 0)
    # visible where the frame shows nothing nearer: each covered column is drivable from the pole's own
    # contact row down (a leaning pole's upper part may cover a column above that column's boundary:
    # it stands in front of what that column shows, and the label there is non-drivable already)
    contact = math.floor(pole.v_px + 0.5)
    if not _free_at(label, cols, np.maximum(low[cols], min(contact, h - 1))):
        return None

    img = image.astype(np.float32, copy=True)
    if b_alpha is not None:
        # the base first: the pole, rising from its centre, hides the far half of its top face
        ba = b_alpha[..., None]
        img = ((1.0 - ba) * img + ba * (0.8 * pole.base_rgb)[None, None, :]).astype(np.float32)
    shade = _shade(alpha, centre, half, pole.light)[..., None]
    a = alpha[..., None]
    img[r0 : r1 + 1] = (1.0 - a) * img[r0 : r1 + 1] + a * (shade * pole.rgb_rows[r0 : r1 + 1, None, :])
    lab = label.copy()
    for c in cols.tolist():
        r = int(low[c])
        lab[: r + 1, c] = 0 if covered[c] >= 0.5 else np.where(lab[: r + 1, c] == 0, 0, IGNORE)
    return np.clip(img, 0.0, 1.0).astype(np.float32), lab


def _row_at(geometry: FloorGeometry, foot: tuple[float, float, float], s: float) -> float:
    """Image row of the point ``s`` [m] above ``foot`` (in view: the caller checked its depth)."""
    up = geometry.up()
    y, z = foot[1] + s * up[1], foot[2] + s * up[2]
    return geometry.cy_px + geometry.fy_px * y / z


def _visible_height(geometry: FloorGeometry, foot: tuple[float, float, float], height: float) -> float | None:
    """How much of a pole of ``height`` [m] on ``foot`` lies in view: up to the image's top edge (row
    −½) or to 5 cm before the camera plane, whichever comes first; None if less than 1 cm does."""
    up = geometry.up()
    s_top = height
    if up[2] < 0.0:
        s_top = min(s_top, (foot[2] - 0.05) / -up[2])
    dv = -0.5 - geometry.cy_px
    denom = geometry.fy_px * up[1] - dv * up[2]
    if abs(denom) > 1e-12:
        s_img = (dv * foot[2] - geometry.fy_px * foot[1]) / denom
        if s_img > 0.0:
            s_top = min(s_top, s_img)
    return s_top if s_top >= 0.01 else None


def _base_silhouette(
    geometry: FloorGeometry, foot: tuple[float, float, float], radius: float, thickness: float, h: int, w: int
) -> tuple[np.ndarray, np.ndarray]:
    """Coverage (H×W, 0/1) of a disc of ``radius`` and ``thickness`` [m] centred on ``foot``, and the
    lowest covered row per column (−1 where none).

    The disc is convex, so its silhouette is the convex hull of its two rims (at the floor and at its
    top), projected; the hull is filled with sub-pixel vertices (``cv2.fillConvexPoly``, 4 fraction bits).
    """
    up = np.array(geometry.up())
    # the floor's forward direction in the optical frame: level, perpendicular to x
    fwd = np.array([0.0, -math.sin(geometry.tilt_rad), math.cos(geometry.tilt_rad)])
    ang = np.linspace(0.0, 2.0 * math.pi, 180, endpoint=False)
    rim = np.asarray(foot)[None, :] + radius * (
        np.cos(ang)[:, None] * np.array([1.0, 0.0, 0.0])[None, :] + np.sin(ang)[:, None] * fwd[None, :]
    )
    pts = np.concatenate([rim, rim + thickness * up[None, :]])
    cov = np.zeros((h, w), dtype=np.float64)
    lowest = np.full(w, -1, dtype=np.int64)
    if np.any(pts[:, 2] <= 0.05):
        return cov, lowest  # reaches behind the camera: not drawn
    uv = np.column_stack(
        [
            geometry.cx_px + geometry.fx_px * pts[:, 0] / pts[:, 2],
            geometry.cy_px + geometry.fy_px * pts[:, 1] / pts[:, 2],
        ]
    )
    hull = cv2.convexHull(np.round(uv * 16.0).astype(np.int32))
    mask = np.zeros((h, w), dtype=np.uint8)
    cv2.fillConvexPoly(mask, hull, 1, lineType=cv2.LINE_8, shift=4)
    cov[:] = mask
    any_row = mask.any(axis=0)
    lowest[any_row] = h - 1 - np.argmax(mask[::-1, any_row], axis=0)
    return cov, lowest
