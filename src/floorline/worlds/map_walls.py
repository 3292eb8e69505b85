"""A map_server map's occupied cells as few wall boxes as possible (DESIGN §5.5 "Real maps").

Rendering cost grows with the number of geoms (measured: 2,085 row-run boxes 314 ms a frame, ~500
outline boxes 145 ms), so the occupied cells are not turned into one box each. Instead: drop specks
(8-connected blobs of fewer than ``min_cells`` cells, mostly scan noise), trace each blob's outline
(OpenCV ``findContours``), simplify it (``approxPolyDP``, ε = 1.5 cells) and put one thin box along
every edge of the simplified outline. Occupied structures in real maps are thin (depot: no cell deeper
than 2.3 cells from a blob's edge), so the outlines cover them; a blob thicker than that is a hollow
shell, which looks and collides the same from outside.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from floorline.io.map_server import OccupancyMap

#: One box: centre x, y (m, map frame), yaw (rad), length (m, along yaw), thickness (m).
WallBox = tuple[float, float, float, float, float]


def clean_occupied(occupied: np.ndarray, min_cells: int = 4) -> np.ndarray:
    """Boolean mask without 8-connected blobs smaller than ``min_cells`` cells."""
    occ = np.asarray(occupied, dtype=np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(occ, connectivity=8)
    keep = np.zeros(n, dtype=bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_cells
    return keep[labels]


def outline_segments(mask: np.ndarray, epsilon_cells: float = 1.5) -> list[tuple[float, float, float, float]]:
    """Simplified outline edges of the blobs in ``mask`` as (col0, row0, col1, row1) in cell units
    (cell centres at integer coordinates); each undirected edge once, single-cell blobs as a
    zero-length edge."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    seen: set[tuple[int, int, int, int]] = set()
    out: list[tuple[float, float, float, float]] = []
    for c in contours:
        poly = cv2.approxPolyDP(c, epsilon_cells, True).reshape(-1, 2)
        n = len(poly)
        edges = (
            [(poly[0], poly[0])]
            if n == 1
            else [(poly[i], poly[(i + 1) % n]) for i in range(n if n > 2 else 1)]
        )
        for a, b in edges:
            key = (int(a[0]), int(a[1]), int(b[0]), int(b[1]))
            rkey = (key[2], key[3], key[0], key[1])
            if key in seen or rkey in seen:
                continue
            seen.add(key)
            out.append((float(a[0]), float(a[1]), float(b[0]), float(b[1])))
    return out


def map_walls(
    occ_map: OccupancyMap,
    *,
    min_cells: int = 4,
    epsilon_cells: float = 1.5,
    thickness_cells: float = 2.0,
) -> list[WallBox]:
    """Thin boxes along the outlines of the map's occupied cells, in the map frame.

    Each box runs along one simplified outline edge, lengthened by one thickness (half at each end) so
    neighbouring boxes meet at corners; ``thickness_cells`` (default 2) covers the cells the ε-simplified
    outline cuts off. Returns ``(cx, cy, yaw, length, thickness)`` per box, metres and radians.
    """
    mask = clean_occupied(occ_map.occupied, min_cells)
    res = occ_map.resolution
    thick = thickness_cells * res
    oyaw = occ_map.origin[2]
    boxes: list[WallBox] = []
    for c0, r0, c1, r1 in outline_segments(mask, epsilon_cells):
        x0, y0 = occ_map.cell_to_world(r0, c0)
        x1, y1 = occ_map.cell_to_world(r1, c1)
        dx, dy = float(x1 - x0), float(y1 - y0)
        length = math.hypot(dx, dy)
        yaw = math.atan2(dy, dx) if length > 0 else oyaw
        boxes.append(((float(x0) + float(x1)) / 2, (float(y0) + float(y1)) / 2, yaw, length + thick, thick))
    return boxes


def boxes_cover_distance(occ_map: OccupancyMap, boxes: list[WallBox], points_xy: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (N, 2) to the nearest box (0 inside), for checking coverage."""
    pts = np.asarray(points_xy, dtype=float)
    best = np.full(len(pts), np.inf)
    for cx, cy, yaw, length, thick in boxes:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
        u = np.abs(c * dx + s * dy) - length / 2
        v = np.abs(-s * dx + c * dy) - thick / 2
        d = np.hypot(np.maximum(u, 0), np.maximum(v, 0))
        np.minimum(best, d, out=best)
    return best
