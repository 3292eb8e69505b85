"""Weak drivable-area labels from a 2D lidar scan (paper §III-A, DESIGN §5.1).

Pipeline for one scan, all beams at once:

1. A finite return within ``[range_min_m, range_max_m]`` is a hit; NaN, ±inf, negative, too-short and
   too-long ranges are not (a return beyond the range is not an obstacle).
2. The hit point in the lidar frame goes to ``base_link``; with ``project_at="contact"`` it is dropped to
   the floor (same x, y, z = 0: where the obstacle meets the floor, the junction the network has to
   learn); with ``"lidar-height"`` (the paper's literal reading) it keeps the lidar's height.
3. Into the camera optical frame (``rig.camera.T_base_optical()``) and through K to pixels of the
   *undistorted* image (labels are made for rectified images).
4. Beams are spread over columns: a single beam hits a single pixel column, but at 0.25° resolution
   and f ≈ 380 px a beam step is ≈ 1.7 columns, so two consecutive returns of similar range are joined
   by the floor segment between their points, whose image is a straight segment (perspective keeps
   lines), and that segment is rasterised into every column it spans. Consecutive returns whose ranges
   differ (an object edge in front of a wall) are not joined.
5. Per column the obstacle row is the lowest projected hit (largest v: the nearest obstacle).
6. Continuity (paper: a sliding window scanned twice left to right): single-column holes of the
   patterns 1101 and 1011 are filled, twice; then any hole of up to ``max_gap`` columns between two hit
   columns of similar depth is filled. Filled rows are interpolated linearly between the hole's ends,
   which is exact when both ends lie on the same straight floor line.
7. Mask: rows at and above the obstacle row are 0 (non-drivable), rows below are 1 (drivable);
   columns without a hit (no return, or outside the lidar's field of view) are 255 (ignore).

Frames: ROS REP 103 (base_link x forward, y left, z up on the floor; optical z forward, x right, y down).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.geometry.transforms import invert_T
from floorline.labeling.errors import LabelError
from floorline.rig import RigConfig

PROJECTIONS = ("contact", "lidar-height")
_Z_MIN = 1e-6  # m: points closer to the image plane than this are treated as behind the camera


@dataclass(frozen=True)
class LabelConfig:
    """Settings of the weak labeller.

    Attributes:
        project_at: ``"contact"`` (hit dropped to the floor, the default) or ``"lidar-height"``.
        max_gap: widest hole (columns) between two hit columns of similar depth that is filled.
        depth_ratio: two depths d1, d2 (m) are "similar" when ``|d1 − d2| <= depth_ratio·min + depth_abs_m``;
            used to join consecutive beams and to allow a gap fill. 0.1 joins beams along a wall seen
            down to a ~2.5° grazing angle at 0.25° resolution and separates a chair leg from the wall
            behind it.
        depth_abs_m: absolute slack (m) of the similarity test, for range noise at short range.
        connect_beams: join consecutive similar returns by their floor segment (step 4).
        max_beam_gap: returns this many lost beams apart (no return, NaN) still count as consecutive;
            one lost beam at 0.25° hides ~1.7 cm at 2 m, far less than any opening the robot fits through,
            while near the image edges it leaves a hole wider than ``max_gap`` columns.
        pattern_passes: how many times the 1101/1011 sliding window runs (the paper: twice).
    """

    project_at: str = "contact"
    max_gap: int = 4
    depth_ratio: float = 0.1
    depth_abs_m: float = 0.05
    connect_beams: bool = True
    max_beam_gap: int = 1
    pattern_passes: int = 2

    def __post_init__(self) -> None:
        if self.project_at not in PROJECTIONS:
            raise LabelError(
                f"must be one of {', '.join(PROJECTIONS)}, got {self.project_at!r}", field="project_at"
            )
        if (
            isinstance(self.max_gap, bool)
            or not isinstance(self.max_gap, int | np.integer)
            or self.max_gap < 0
        ):
            raise LabelError(f"must be an integer >= 0, got {self.max_gap!r}", field="max_gap")
        if not (self.depth_ratio >= 0 and self.depth_abs_m >= 0):
            raise LabelError(
                f"must be >= 0, got depth_ratio={self.depth_ratio}, depth_abs_m={self.depth_abs_m}",
                field="depth_ratio",
            )
        if self.max_beam_gap < 0:
            raise LabelError(f"must be >= 0, got {self.max_beam_gap}", field="max_beam_gap")
        if self.pattern_passes < 0:
            raise LabelError(f"must be >= 0, got {self.pattern_passes}", field="pattern_passes")


class WeakLabeler:
    """Precomputes the per-beam geometry of a rig so each scan costs a few vectorised passes.

    Each beam's point in the optical frame is affine in its range r: ``p = A + r·B`` (A, B per beam),
    so projecting a scan is three multiply-adds per beam.
    """

    def __init__(self, rig: RigConfig, config: LabelConfig | None = None) -> None:
        self.rig = rig
        self.config = config or LabelConfig()
        cam = rig.camera
        self.width, self.height = int(cam.width), int(cam.height)
        self.fx, self.fy, self.cx, self.cy = float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy)
        lid = rig.lidar
        self.range_min, self.range_max = float(lid.range_min_m), float(lid.range_max_m)
        angles = lid.angles()
        self.n_beams = len(angles)
        T_bl = lid.T_base_lidar()
        dirs_base = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)]) @ T_bl[:3, :3].T
        origin_base = np.broadcast_to(T_bl[:3, 3], dirs_base.shape).copy()
        if self.config.project_at == "contact":
            # Same x, y on the floor: zero the base-frame z of both the origin and the direction.
            origin_base[:, 2] = 0.0
            dirs_base[:, 2] = 0.0
            plane_z = 0.0
        else:
            plane_z = float(T_bl[2, 3])
        T_ob = invert_T(cam.T_base_optical())
        R, t = T_ob[:3, :3], T_ob[:3, 3]
        self._A = np.ascontiguousarray((origin_base @ R.T + t).T)  # (3, N)
        self._B = np.ascontiguousarray((dirs_base @ R.T).T)  # (3, N)
        # The plane the projected points lie on (z = plane_z in base), in optical coordinates n·p = d:
        # it turns an (interpolated) obstacle pixel back into a depth for the similarity test.
        n_opt = R @ np.array([0.0, 0.0, 1.0])
        self._plane_n = n_opt
        self._plane_d = float(plane_z + n_opt @ t)  # n·(R p_b + t) = p_b,z + n·t
        self._cols = np.arange(self.width, dtype=np.float64)
        self._xn = (self._cols - self.cx) / self.fx
        self._rows = np.arange(self.height, dtype=np.int32)[:, None]

    # --- public --------------------------------------------------------------------------------
    def __call__(self, ranges: ArrayLike) -> NDArray[np.uint8]:
        return self.mask_from_rows(self.obstacle_rows(ranges))

    def obstacle_rows(self, ranges: ArrayLike) -> NDArray[np.float64]:
        """(W,) obstacle row per column (float, may lie outside the image), NaN where the column has no hit."""
        r = np.asarray(ranges, dtype=np.float64).reshape(-1)
        if r.shape[0] != self.n_beams:
            raise LabelError(
                f"scan has {r.shape[0]} ranges but the rig's lidar has {self.n_beams} beams", field="ranges"
            )
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)
        rr = np.where(hit, r, 0.0)
        X = self._A[0] + rr * self._B[0]
        Y = self._A[1] + rr * self._B[1]
        Z = self._A[2] + rr * self._B[2]
        front = hit & (Z > _Z_MIN)
        Zs = np.where(front, Z, 1.0)
        u = self.fx * X / Zs + self.cx
        v = self.fy * Y / Zs + self.cy

        rows = self._rasterise(u, v, rr, front)
        return self._continuity(rows)

    def mask_from_rows(self, rows: NDArray[np.float64]) -> NDArray[np.uint8]:
        """H×W mask from per-column obstacle rows (NaN → ignore column)."""
        has = ~np.isnan(rows)
        # Round half up to the pixel whose centre is nearest; clamp so the int cast is safe.
        thr = np.floor(np.clip(np.where(has, rows, -1.0), -2.0, self.height + 1.0) + 0.5).astype(np.int32)
        mask = (self._rows > thr[None, :]).view(np.uint8)
        if not has.all():
            mask[:, ~has] = 255
        return mask

    # --- steps ---------------------------------------------------------------------------------
    def _rasterise(self, u: np.ndarray, v: np.ndarray, r: np.ndarray, front: np.ndarray) -> np.ndarray:
        cfg = self.config
        idx = np.flatnonzero(front)
        a, b = idx, idx  # without joining, every hit is a degenerate segment: its own column
        if cfg.connect_beams and len(idx) > 1:
            # Consecutive hits, at most max_beam_gap lost beams apart, of similar range.
            ia, ib = idx[:-1], idx[1:]
            ra, rb = r[ia], r[ib]
            join = (ib - ia <= 1 + cfg.max_beam_gap) & (
                np.abs(ra - rb) <= cfg.depth_ratio * np.minimum(ra, rb) + cfg.depth_abs_m
            )
            ia, ib = ia[join], ib[join]
            # A joined hit is covered by its segments (evaluated at column centres); only isolated hits
            # keep a column of their own, else their off-centre v would compete with the segment's.
            joined = np.zeros(len(r), dtype=bool)
            joined[ia] = True
            joined[ib] = True
            lone = idx[~joined[idx]]
            a, b = np.concatenate([ia, lone]), np.concatenate([ib, lone])
        rows = np.full(self.width, -np.inf)
        if a.size == 0:
            return np.full(self.width, np.nan)
        ua, ub, va, vb = u[a], u[b], v[a], v[b]
        umin, umax = np.minimum(ua, ub), np.maximum(ua, ub)
        w = self.width
        # Columns whose centre lies in [umin, umax] (rounded), clipped to the image.
        c_lo = np.floor(np.clip(umin, -1.0, w) + 0.5).astype(np.int64)
        c_hi = np.floor(np.clip(umax, -1.0, w) + 0.5).astype(np.int64)
        c_lo = np.maximum(c_lo, 0)
        c_hi = np.minimum(c_hi, w - 1)
        keep = c_hi >= c_lo
        if not keep.any():
            return np.full(self.width, np.nan)
        ua, ub, va, vb, c_lo, c_hi = (x[keep] for x in (ua, ub, va, vb, c_lo, c_hi))
        n = c_hi - c_lo + 1
        seg = np.repeat(np.arange(len(n)), n)
        starts = np.cumsum(n) - n
        cols = c_lo[seg] + (np.arange(int(n.sum())) - starts[seg])
        # v at the column centre on the segment's image line. At the two end columns the centre may lie
        # up to half a pixel beyond the endpoint: extrapolate along the line rather than clamp, so a
        # column shared by two segments of one straight wall gets the same (exact) row from both.
        du = ub - ua
        degenerate = np.abs(du) <= 1e-12
        slope = np.where(degenerate, 0.0, (vb - va) / np.where(degenerate, 1.0, du))
        vv = va[seg] + slope[seg] * np.where(degenerate[seg], 0.0, cols - ua[seg])
        np.maximum.at(rows, cols, vv)
        rows[np.isneginf(rows)] = np.nan
        return rows

    def _depth(self, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Optical depth Z (m) of the projection plane's point seen at (col, row)."""
        ray_dot = (
            self._plane_n[0] * self._xn[cols]
            + self._plane_n[1] * (rows - self.cy) / self.fy
            + self._plane_n[2]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            z = self._plane_d / ray_dot
        return np.where(z > 0, z, np.inf)

    def _continuity(self, rows: np.ndarray) -> np.ndarray:
        cfg = self.config
        rows = rows.copy()
        # Sliding window of four columns, patterns 1101 and 1011: a one-column hole next to a pair.
        for _ in range(cfg.pattern_passes):
            f = ~np.isnan(rows)
            if f.all() or not f.any():
                break
            fp = np.pad(f, 2, constant_values=False)
            c = np.arange(self.width) + 2
            hole = ~fp[c] & fp[c - 1] & fp[c + 1] & (fp[c - 2] | fp[c + 2])
            g = np.flatnonzero(hole)
            if g.size == 0:
                break
            rows[g] = 0.5 * (rows[g - 1] + rows[g + 1])
        # Holes up to max_gap columns wide between hit columns of similar depth.
        if cfg.max_gap > 0:
            hit = np.flatnonzero(~np.isnan(rows))
            if hit.size > 1:
                left, right = hit[:-1], hit[1:]
                gap = right - left - 1
                sel = (gap >= 1) & (gap <= cfg.max_gap)
                left, right, gap = left[sel], right[sel], gap[sel]
                if left.size:
                    zl, zr = self._depth(left, rows[left]), self._depth(right, rows[right])
                    with np.errstate(invalid="ignore"):
                        ok = np.abs(zl - zr) <= cfg.depth_ratio * np.minimum(zl, zr) + cfg.depth_abs_m
                    left, right, gap = left[ok], right[ok], gap[ok]
                    if left.size:
                        k = np.repeat(np.arange(len(gap)), gap)
                        starts = np.cumsum(gap) - gap
                        step = np.arange(int(gap.sum())) - starts[k] + 1
                        cols = left[k] + step
                        frac = step / (gap[k] + 1.0)
                        rows[cols] = rows[left[k]] + frac * (rows[right[k]] - rows[left[k]])
        return rows


@lru_cache(maxsize=16)
def _labeler(rig: RigConfig, config: LabelConfig) -> WeakLabeler:
    return WeakLabeler(rig, config)


def weak_label(ranges: ArrayLike, rig: RigConfig, config: LabelConfig | None = None) -> NDArray[np.uint8]:
    """H×W uint8 weak label (1 drivable, 0 non-drivable, 255 ignore) of the undistorted image.

    Args:
        ranges: lidar ranges (m), in the order of ``rig.lidar.angles()``; NaN/inf/negative are no return.
        rig: the rig the scan and image were taken with.
        config: labeller settings (default :class:`LabelConfig`).
    """
    return _labeler(rig, config or LabelConfig())(ranges)
