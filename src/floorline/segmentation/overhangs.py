"""Synthetic rounded objects pasted into training frames, with exact labels (issue 11 item 4).

Why: an object that overhangs its floor contact (a ball, a rock, a lying capsule) hides floor that
the camera still sees, beneath its bulge, and the robot's body meets the bulge before it reaches the
contact. The weak labels get this right (a scan hit on the bulge is dropped to the floor, which lies
*in front of* the outline's lowest pixel), but the training worlds hold few such objects (vases, a
plant's leaves), so the network learns "the boundary is where the object's outline meets the floor".
A pasted ellipsoid's label is known exactly, because it is drawn: the floor it stands over is not
drivable, even where it is seen.

Geometry (optical frame: z forward, x right, y down; a camera ``h`` above a flat floor, pitched down
by θ, x axis level; up ``u = (0, −cos θ, −sin θ)``, level forward ``f = (0, −sin θ, cos θ)``, right
``r = (1, 0, 0)``). An ellipsoid with horizontal semi-axes ``a``, ``b`` (yawed by ψ about the
vertical) and vertical semi-axis ``c`` rests on the floor point ``F``: its centre is ``C = F + c u``.
With ``M`` the matrix whose rows are ``e₁/a, e₂/b, u/c`` (``e₁ = cos ψ r + sin ψ f``,
``e₂ = −sin ψ r + cos ψ f``), a pixel's ray ``t d`` (``d = K⁻¹ (u, v, 1)ᵀ``) meets it where

    |M (t d − C)|² = 1   ⇔   (Md·Md) t² − 2 (Md·MC) t + (MC·MC − 1) = 0,

a quadratic in ``t``; the ray meets the floor at ``t_f = −h / (u·d)``. The floor the body covers is the
ellipse of the widest section, ``((P−F)·e₁/a)² + ((P−F)·e₂/b)² ≤ 1`` (the widest section is at height
``c`` ≤ 0.4 m, inside the robot's 0.45 m band). A pixel is non-drivable where its ray meets the
ellipsoid or that floor; each such column is non-drivable from its lowest such row up (column-wise
free space, the weak labels' convention).

Occlusion: an ellipsoid stands *in front of* whatever the frame shows behind it, so it is pasted only
where, in every column it touches, the frame's own boundary lies farther on the floor than the
ellipsoid's far edge (nothing nearer, and no ignored pixel, in that column). One that finds no such
place is skipped.

The floor it stands over is darkened towards its contact (a soft contact shadow). Pixels are sampled
2×2 inside: the image is blended by coverage, and a pixel is blocked where at least half its samples
meet the body or the floor beneath it. A touched column with no blocked pixel is ignored from its
lowest touched row up, and so are the touched rows below a column's lowest blocked one, so neither
class is taught on a sliver.

Round 24 (BENCHMARKS.md) refreshed the bundled model with ``--overhangs 0.5``: fewer missed and more
false near obstacles on held-out train-split worlds, and it drove worse there (11/24 arrivals
against 15/24, false obstacles 6 against 2). It is off by default and the bundled model is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from floorline.errors import InputError
from floorline.geometry.camera import floor_point_tilted_camera
from floorline.segmentation.poles import IGNORE, FloorGeometry, contact_pixel

_SUB = 2  # sub-samples per pixel along each axis
_MIN_DEPTH_M = 0.1  # the whole ellipsoid must lie this far in front of the camera plane


@dataclass(frozen=True)
class OverhangConfig:
    """What is pasted: per frame, with probability ``prob``, ``count`` ellipsoids (both inclusive).

    ``half_width_m``: the horizontal semi-axes ``a`` and ``b`` [m], each drawn uniform;
    ``aspect``: the vertical semi-axis ``c`` as a fraction of ``min(a, b)``, drawn uniform, then held
    within ``half_height_m`` [m]: at least 0.1 m, because a flatter one looks like a floor decal, which
    the training worlds teach to be floor, and at most 0.4 m, so the widest section stays inside the
    robot's 0.45 m height band;
    ``texture_prob``: chance that the object wears a patch of the frame itself (an object crop: colour
    stops saying "obstacle") instead of a flat colour.
    """

    prob: float = 0.0
    count: tuple[int, int] = (1, 2)
    half_width_m: tuple[float, float] = (0.1, 0.35)
    aspect: tuple[float, float] = (0.6, 1.2)
    half_height_m: tuple[float, float] = (0.1, 0.4)
    texture_prob: float = 0.4

    def validate(self) -> None:
        for name in ("prob", "texture_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"must be a probability in [0, 1], got {v}", field=f"overhangs.{name}")
        for name in ("count", "half_width_m", "aspect", "half_height_m"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi and math.isfinite(hi)) or (name != "count" and lo <= 0):
                raise InputError(f"must be a range 0 < lo ≤ hi, got {(lo, hi)}", field=f"overhangs.{name}")
        if self.half_height_m[1] > 0.45:
            raise InputError(
                f"must stay within the robot's 0.45 m height band, got {self.half_height_m}",
                field="overhangs.half_height_m",
            )


@dataclass(frozen=True)
class Ellipsoid:
    """One object to draw: its floor contact seen at pixel (``u_px``, ``v_px``) of the training frame,
    horizontal semi-axes ``a_m``, ``b_m`` and vertical ``c_m`` [m], yaw ``yaw_rad`` about the vertical
    (0: ``a`` along the camera's right), the light's direction in the optical frame (unit, pointing
    from the surface to the light) and the colours (H×W×3 RGB in [0, 1]: flat or a crop of a frame)."""

    u_px: float
    v_px: float
    a_m: float
    b_m: float
    c_m: float
    yaw_rad: float
    light: tuple[float, float, float]
    rgb: np.ndarray


def _frame(geometry: FloorGeometry, ell: Ellipsoid) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(F, C, M): the contact and centre [m, optical frame] and the 3×3 matrix of the module's
    quadratic; None where the contact is above the horizon."""
    foot = geometry.floor_point(ell.u_px, ell.v_px)
    if foot is None:
        return None
    th = geometry.tilt_rad
    up = np.array(geometry.up())
    fwd = np.array([0.0, -math.sin(th), math.cos(th)])
    right = np.array([1.0, 0.0, 0.0])
    cy, sy = math.cos(ell.yaw_rad), math.sin(ell.yaw_rad)
    e1 = cy * right + sy * fwd
    e2 = -sy * right + cy * fwd
    m = np.stack([e1 / ell.a_m, e2 / ell.b_m, up / ell.c_m])
    f = np.asarray(foot, dtype=np.float64)
    return f, f + ell.c_m * up, m


def draw_ellipsoid(
    image: np.ndarray, label: np.ndarray, ell: Ellipsoid, geometry: FloorGeometry
) -> tuple[np.ndarray, np.ndarray] | None:
    """``ell`` drawn into copies of ``image`` (H×W×3 float in [0, 1]) and ``label`` (H×W uint8, 1
    drivable, 0 not, 255 ignore); None where it cannot stand (contact above the horizon, too near the
    camera, out of view, or hidden: see the module)."""
    h, w = label.shape
    fr = _frame(geometry, ell)
    if fr is None:
        return None
    foot, centre, m = fr
    reach = max(ell.a_m, ell.b_m, ell.c_m)
    if min(centre[2], foot[2]) - reach < _MIN_DEPTH_M:
        return None
    # the image box of two cubes: one about the centre that holds the body, one about the contact that
    # holds the floor beneath it (every corner in front of the camera: checked above)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    corners = np.concatenate([centre[None, :] + reach * signs, foot[None, :] + reach * signs])
    u_all = geometry.cx_px + geometry.fx_px * corners[:, 0] / corners[:, 2]
    v_all = geometry.cy_px + geometry.fy_px * corners[:, 1] / corners[:, 2]
    c0, c1 = max(math.floor(u_all.min()), 0), min(math.ceil(u_all.max()), w - 1)
    r0, r1 = max(math.floor(v_all.min()), 0), min(math.ceil(v_all.max()), h - 1)
    if c1 < c0 or r1 < r0:
        return None
    # sub-sample rays over the box: (rows·S, cols·S)
    offs = (np.arange(_SUB) + 0.5) / _SUB - 0.5
    us = (np.arange(c0, c1 + 1)[:, None] + offs[None, :]).ravel()
    vs = (np.arange(r0, r1 + 1)[:, None] + offs[None, :]).ravel()
    uu, vv = np.meshgrid(us, vs)
    d = np.stack(
        [(uu - geometry.cx_px) / geometry.fx_px, (vv - geometry.cy_px) / geometry.fy_px, np.ones_like(uu)],
        axis=-1,
    )
    md = d @ m.T
    mc = m @ centre
    qa = np.einsum("...i,...i->...", md, md)
    qb = -2.0 * (md @ mc)
    qc = float(mc @ mc) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    hit = disc >= 0.0
    t_hit = np.where(hit, (-qb - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * qa), np.inf)
    hit &= t_hit > 0.0
    # the floor under the body: rays that reach the floor inside the widest section's ellipse
    up = np.array(geometry.up())
    ud = d @ up
    with np.errstate(divide="ignore"):
        t_floor = np.where(ud < 0.0, -geometry.height_m / ud, np.inf)
    rel = d * np.where(np.isfinite(t_floor), t_floor, 0.0)[..., None] - foot
    e = m[:2] * np.array([[ell.a_m], [ell.b_m]])  # e1, e2 (unit)
    q = (rel @ e[0] / ell.a_m) ** 2 + (rel @ e[1] / ell.b_m) ** 2  # ≤ 1 inside the floor ellipse
    under = np.isfinite(t_floor) & (q <= 1.0)
    nr, nc = r1 - r0 + 1, c1 - c0 + 1
    cover = hit.reshape(nr, _SUB, nc, _SUB).mean(axis=(1, 3))  # per pixel, 0..1
    # a pixel is blocked where at least half its samples meet the body or the floor beneath it
    blocked = (cover >= 0.5) | (under.reshape(nr, _SUB, nc, _SUB).mean(axis=(1, 3)) >= 0.5)
    touched = (cover > 0.0) | blocked
    cols = np.flatnonzero(touched.any(axis=0))
    if cols.size == 0:
        return None
    low = r0 + nr - 1 - np.argmax(touched[::-1, cols], axis=0)  # lowest touched row, per column
    if not _in_front(label, geometry, c0 + cols, foot, centre, reach):
        return None

    # shade: Lambertian on the true normal (∝ Mᵀ M (p − C)), ambient 0.35
    p = d * np.where(hit, t_hit, 0.0)[..., None]
    n = (p - centre) @ (m.T @ m)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    lam = 0.35 + 0.65 * np.clip(n @ np.asarray(ell.light), 0.0, 1.0)
    shade = np.where(hit, lam, 0.0).reshape(nr, _SUB, nc, _SUB).sum(axis=(1, 3)) / (_SUB * _SUB)
    shade = shade / np.maximum(cover, 1e-12)
    img = image.astype(np.float32, copy=True)
    # a contact shadow on the floor it stands over (ambient occlusion: darkest at the contact), so the
    # floor beneath the bulge looks like the floor beneath a real object, not like a decal
    dark = np.where(under & ~hit, 0.5 * (1.0 - q), 0.0).reshape(nr, _SUB, nc, _SUB).mean(axis=(1, 3))
    img[r0 : r1 + 1, c0 : c1 + 1] *= (1.0 - dark)[..., None].astype(np.float32)
    a = cover[..., None]
    rgb = ell.rgb[r0 : r1 + 1, c0 : c1 + 1]
    img[r0 : r1 + 1, c0 : c1 + 1] = (1.0 - a) * img[r0 : r1 + 1, c0 : c1 + 1] + a * (shade[..., None] * rgb)
    lab = label.copy()
    for k, j in enumerate(cols.tolist()):
        c, r = c0 + j, int(low[k])
        rows = np.flatnonzero(blocked[:, j])
        rb = r0 + int(rows[-1]) if rows.size else -1  # the lowest blocked row (−1: a sliver only)
        lab[: rb + 1, c] = 0
        # below it, down to the lowest touched row: an edge sliver, taught as neither class
        lab[rb + 1 : r + 1, c] = np.where(lab[rb + 1 : r + 1, c] == 0, 0, IGNORE)
    return np.clip(img, 0.0, 1.0).astype(np.float32), lab


def _in_front(
    label: np.ndarray,
    geometry: FloorGeometry,
    cols: np.ndarray,
    foot: np.ndarray,
    centre: np.ndarray,
    reach: float,
) -> bool:
    """Whether, in every listed column, the frame's own boundary lies farther than the ellipsoid.

    A column's boundary is its lowest pixel that is not drivable (an ignored pixel counts); the floor
    it shows there lies at some range along the floor [m]. The ellipsoid's farthest floor range is the
    contact's plus ``reach``. A column drivable to its top has its boundary beyond the horizon.
    """
    h = label.shape[0]
    sub = label[:, cols] != 1
    has = sub.any(axis=0)
    if not has.any():
        return True
    bottom = h - 1 - np.argmax(sub[::-1], axis=0)
    pts, ok = floor_point_tilted_camera(
        geometry.camera, np.column_stack([cols[has], bottom[has]]).astype(np.float64), geometry.height_m,
        geometry.tilt_rad,
    )  # fmt: skip
    th = geometry.tilt_rad
    fwd = np.array([0.0, -math.sin(th), math.cos(th)])
    right = np.array([1.0, 0.0, 0.0])

    def ground_range(q: np.ndarray) -> np.ndarray:
        return np.hypot(q @ right, q @ fwd)

    far = float(ground_range(foot[None, :])[0]) + reach
    rng_b = np.where(ok, ground_range(np.nan_to_num(pts)), np.inf)
    return bool(np.all(rng_b > far))


def paste_overhangs(
    image: np.ndarray,
    label: np.ndarray,
    rng: np.random.Generator,
    geometry: FloorGeometry,
    config: OverhangConfig,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Paste up to ``config.count`` ellipsoids resting on the frame's floor, drawn from ``rng``.

    Args:
        image: H×W×3 float RGB in [0, 1] at the training size.
        label: H×W uint8 (1 drivable, 0 not, 255 ignore), column-wise free space.
        rng: every draw comes from it.
        geometry: the camera over the floor, at this image's size.
        config: what to paste (``prob`` is the caller's to apply).

    Returns:
        (image, label, pasted): copies with the ellipsoids drawn and labelled (:func:`draw_ellipsoid`),
        and how many were pasted. Each contact is drawn on a drivable pixel of a random column.
    """
    h, w = label.shape
    img = image.astype(np.float32, copy=True)
    lab = label.copy()
    n = int(rng.integers(config.count[0], config.count[1] + 1))
    pasted = 0
    for _ in range(n):
        # every draw for this object up front, so a rejected place costs the same draws as a pasted one
        u_foot, v_u = rng.uniform(0.0, 1.0, size=2)
        a, b = rng.uniform(*config.half_width_m, size=2)
        c = float(np.clip(rng.uniform(*config.aspect) * min(a, b), *config.half_height_m))
        yaw = float(rng.uniform(-math.pi, math.pi))
        # a light from above, in front or behind, left or right (optical frame: −y is up)
        lv = np.array([rng.uniform(-1.0, 1.0), -rng.uniform(0.3, 1.0), -rng.uniform(-0.5, 1.0)])
        lv /= np.linalg.norm(lv)
        if rng.uniform() < config.texture_prob:
            r0, c0 = int(rng.integers(0, h)), int(rng.integers(0, w))
            rgb = np.roll(image.astype(np.float64), (-r0, -c0), axis=(0, 1))
        else:
            rgb = np.broadcast_to(rng.uniform(0.0, 1.0, size=3), (h, w, 3)).astype(np.float64)
        at = contact_pixel(lab, u_foot, v_u)
        if at is None:
            continue
        ell = Ellipsoid(*at, float(a), float(b), c, yaw, (float(lv[0]), float(lv[1]), float(lv[2])), rgb)
        out = draw_ellipsoid(img, lab, ell, geometry)
        if out is not None:
            img, lab = out
            pasted += 1
    return img, lab, pasted
