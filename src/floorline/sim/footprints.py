"""2D footprints of the world's solids and fast point-to-footprint distances (numpy).

Only the parts of a solid inside the robot's height band matter: a table top at 0.75 m is no
obstacle for a 0.45 m tall robot, its legs are. Footprints are in the world frame (m):

- oriented rectangles (boxes: centre, yaw, half extents);
- circles (vertical cylinders; spheres and capsules with the radius of their widest cross-section
  inside the band, so a ball resting on a shelf above the robot is not counted);
- convex polygons (meshes: the convex hull of the vertices, a conservative outline).

Each footprint carries a group id (the obstacle's index in ``World.obstacles``, -1 for walls) so
obstacles that have not appeared yet can be switched off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from floorline.worlds.schema import Primitive, mesh_vertices

#: The robot's height band (m above the floor) that collision and clearance consider.
ROBOT_HEIGHT_BAND_M: tuple[float, float] = (0.0, 0.45)


def _interval_gap(a0: float, a1: float, b0: float, b1: float) -> float:
    """Distance between the intervals [a0, a1] and [b0, b1] (0 when they overlap)."""
    return max(0.0, b0 - a1, a0 - b1)


@dataclass(frozen=True)
class Footprints:
    """All footprints as arrays; ``group`` arrays hold each footprint's obstacle index (-1 = wall)."""

    rects: NDArray[np.float64]  # (R, 5): cx, cy, yaw, hx, hy
    rect_group: NDArray[np.int64]
    circles: NDArray[np.float64]  # (C, 3): cx, cy, r
    circle_group: NDArray[np.int64]
    polygons: tuple[NDArray[np.float64], ...]  # each (N, 2), counter-clockwise
    polygon_group: NDArray[np.int64]

    @classmethod
    def from_primitives(
        cls, prims: Sequence[Primitive], band: tuple[float, float] = ROBOT_HEIGHT_BAND_M
    ) -> Footprints:
        """Footprints of the primitives whose vertical extent overlaps ``band`` (strictly)."""
        b0, b1 = band
        rects, rg, circles, cg, polys, pg = [], [], [], [], [], []
        for p in prims:
            z0, z1 = p.z_range()
            if not (z0 < b1 and z1 > b0):
                continue
            if p.kind == "box":
                assert p.half_size is not None
                rects.append((p.pos[0], p.pos[1], p.yaw, p.half_size[0], p.half_size[1]))
                rg.append(p.source_index)
            elif p.kind == "cylinder":
                assert p.radius is not None
                circles.append((p.pos[0], p.pos[1], p.radius))
                cg.append(p.source_index)
            elif p.kind in ("sphere", "capsule"):
                assert p.radius is not None
                hh = (p.half_height or 0.0) if p.kind == "capsule" else 0.0
                # Widest horizontal cross-section of the solid within the band: the core segment
                # [z - hh, z + hh] swept by the radius, cut at its nearest approach to the band.
                dz = _interval_gap(p.pos[2] - hh, p.pos[2] + hh, b0, b1)
                if dz >= p.radius:
                    continue
                circles.append((p.pos[0], p.pos[1], math.sqrt(p.radius**2 - dz**2)))
                cg.append(p.source_index)
            elif p.kind == "mesh":
                v = mesh_vertices(p.file or "")[:, :2] * p.scale
                c, s = math.cos(p.yaw), math.sin(p.yaw)
                polys.append(_hull(v @ np.array([[c, s], [-s, c]]) + np.asarray(p.pos[:2])))
                pg.append(p.source_index)
        return cls(
            np.asarray(rects, dtype=float).reshape(-1, 5),
            np.asarray(rg, dtype=np.int64),
            np.asarray(circles, dtype=float).reshape(-1, 3),
            np.asarray(cg, dtype=np.int64),
            tuple(polys),
            np.asarray(pg, dtype=np.int64),
        )

    def nearest_group(self, xy: ArrayLike, hidden: ArrayLike = ()) -> tuple[float, int]:
        """Distance (m) from one world point to the nearest footprint and that footprint's obstacle
        index (-1: a wall; -2: nothing at all). For the referee's report of what a collision touched."""
        p = np.asarray(xy, dtype=float).reshape(1, 2)
        d = [_rect_distances(p, self.rects)[0], _circle_distances(p, self.circles)[0],
             np.array([_convex_polygon_distance(p, poly)[0] for poly in self.polygons], dtype=float)]  # fmt: skip
        dist = np.concatenate(d)
        groups = np.concatenate([self.rect_group, self.circle_group, self.polygon_group]).astype(np.int64)
        dist = np.where(np.isin(groups, np.asarray(list(hidden), dtype=np.int64)), np.inf, dist)
        if len(dist) == 0 or not np.isfinite(dist.min()):
            return math.inf, -2
        k = int(np.argmin(dist))
        return float(dist[k]), int(groups[k])

    def distance(self, xy: ArrayLike, hidden: ArrayLike = ()) -> NDArray[np.float64]:
        """(N,) distances (m) from (N, 2) world points to the nearest footprint (0 inside; inf if none).

        ``hidden``: obstacle indices whose footprints are ignored (not yet appeared).
        """
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        hidden_ids = np.asarray(list(hidden), dtype=np.int64)
        # Points × footprints temporaries: chunk the points so memory stays bounded (a map_server map
        # has thousands of wall boxes, and the shortest-path grid has 10^5–10^6 points).
        m = max(1, len(self.rects) + len(self.circles))
        chunk = max(256, int(2_000_000 // m))
        if len(p) > chunk:
            return np.concatenate([self.distance(p[i : i + chunk], hidden) for i in range(0, len(p), chunk)])
        best = np.full(len(p), np.inf)
        if len(self.rects):
            r = self.rects[~np.isin(self.rect_group, hidden_ids)]
            if len(r):
                best = np.minimum(best, _rect_distances(p, r).min(axis=1))
        if len(self.circles):
            ci = self.circles[~np.isin(self.circle_group, hidden_ids)]
            if len(ci):
                best = np.minimum(best, _circle_distances(p, ci).min(axis=1))
        for poly, g in zip(self.polygons, self.polygon_group):
            if g in hidden_ids:
                continue
            best = np.minimum(best, _convex_polygon_distance(p, poly))
        return best

    def covers(self, xy: ArrayLike, hidden: ArrayLike = (), walls: bool = True) -> NDArray[np.bool_]:
        """(N,) True where a world point (N, 2) lies inside (or on) a footprint.

        ``hidden``: obstacle indices ignored (not yet appeared); ``walls=False`` skips the walls (group
        −1), whose vertical faces hide nothing beneath them. Each footprint tests only the points inside
        its bounding box, so a frame's worth of points (10^5) costs milliseconds, not a points × shapes
        array.
        """
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.zeros(len(p), dtype=bool)
        if len(p) == 0:
            return out
        hidden_ids = set(int(h) for h in np.asarray(list(hidden), dtype=np.int64).ravel())
        lo, hi = p.min(axis=0), p.max(axis=0)

        def skip(g: int) -> bool:
            return g in hidden_ids or (not walls and g < 0)

        def near(cx: float, cy: float, rx: float, ry: float) -> NDArray[np.int64] | None:
            # indices of the points inside the axis-aligned box [cx ± rx] × [cy ± ry], or None
            if cx + rx < lo[0] or cx - rx > hi[0] or cy + ry < lo[1] or cy - ry > hi[1]:
                return None
            idx = np.flatnonzero((np.abs(p[:, 0] - cx) <= rx) & (np.abs(p[:, 1] - cy) <= ry) & ~out)
            return idx if len(idx) else None

        for (cx, cy, yaw, hx, hy), g in zip(self.rects, self.rect_group):
            if skip(int(g)):
                continue
            c, s = math.cos(yaw), math.sin(yaw)
            # the rotated rectangle's axis-aligned half extents
            idx = near(cx, cy, abs(c) * hx + abs(s) * hy, abs(s) * hx + abs(c) * hy)
            if idx is None:
                continue
            dx, dy = p[idx, 0] - cx, p[idx, 1] - cy
            out[idx] = (np.abs(c * dx + s * dy) <= hx) & (np.abs(-s * dx + c * dy) <= hy)
        for (cx, cy, r), g in zip(self.circles, self.circle_group):
            if skip(int(g)):
                continue
            idx = near(cx, cy, r, r)
            if idx is not None:
                out[idx] = (p[idx, 0] - cx) ** 2 + (p[idx, 1] - cy) ** 2 <= r * r
        for poly, g in zip(self.polygons, self.polygon_group):
            if skip(int(g)) or len(poly) < 3:
                continue  # a degenerate hull (a point or a segment) covers no area
            c0, c1 = poly.min(axis=0), poly.max(axis=0)
            idx = near(*((c0 + c1) / 2), *((c1 - c0) / 2))
            if idx is None:
                continue
            e = np.roll(poly, -1, axis=0) - poly
            ap = p[idx, None, :] - poly[None, :, :]
            # counter-clockwise hull: inside where every edge has the point on its left
            out[idx] = ((e[None, :, 0] * ap[..., 1] - e[None, :, 1] * ap[..., 0]) >= 0).all(axis=1)
        return out


def _rect_distances(p: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, R) distances (m) from points (N, 2) to rectangles (R, 5: cx, cy, yaw, hx, hy); 0 inside."""
    dx = p[:, None, 0] - r[None, :, 0]
    dy = p[:, None, 1] - r[None, :, 1]
    c, s = np.cos(r[:, 2]), np.sin(r[:, 2])
    # Into each rectangle's frame, then the distance to an axis-aligned box.
    lx = np.abs(c * dx + s * dy) - r[:, 3]
    ly = np.abs(-s * dx + c * dy) - r[:, 4]
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def _circle_distances(p: NDArray[np.float64], ci: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, C) distances (m) from points (N, 2) to discs (C, 3: cx, cy, r); 0 inside."""
    d = np.hypot(p[:, None, 0] - ci[None, :, 0], p[:, None, 1] - ci[None, :, 1]) - ci[:, 2]
    return np.maximum(d, 0.0)


def _hull(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Counter-clockwise convex hull of (N, 2) points; degenerate sets (a segment) keep their extremes."""
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        d = pts - pts.mean(axis=0)
        axis = np.linalg.svd(d, full_matrices=False)[2][0]
        proj = d @ axis
        return pts[[int(np.argmin(proj)), int(np.argmax(proj))]]


def _convex_polygon_distance(p: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N,) distances from points to a counter-clockwise convex polygon (0 inside)."""
    if len(poly) == 1:
        return np.hypot(p[:, 0] - poly[0, 0], p[:, 1] - poly[0, 1])
    a = poly
    b = np.roll(poly, -1, axis=0)
    e = b - a  # (E, 2)
    ap = p[:, None, :] - a[None, :, :]  # (N, E, 2)
    L2 = np.maximum((e * e).sum(axis=1), 1e-300)
    t = np.clip((ap * e[None]).sum(axis=2) / L2, 0.0, 1.0)
    diff = ap - t[..., None] * e[None]
    d = np.hypot(diff[..., 0], diff[..., 1]).min(axis=1)
    if len(poly) >= 3:
        cross = e[None, :, 0] * ap[..., 1] - e[None, :, 1] * ap[..., 0]
        d = np.where((cross >= 0).all(axis=1), 0.0, d)
    return d
