"""Occupied map cells -> thin wall boxes along their outlines."""

from __future__ import annotations

import numpy as np

from floorline.io.map_server import OccupancyMap, load_map
from floorline.worlds.map_walls import boxes_cover_distance, clean_occupied, map_walls


def test_depot_box_count_and_coverage(nav2_maps):
    m = load_map(nav2_maps / "depot.yaml")
    boxes = map_walls(m)
    assert 300 <= len(boxes) <= 700  # DESIGN §5.5: ~500 outline boxes
    mask = clean_occupied(m.occupied)
    assert mask.sum() > 0.95 * m.occupied.sum()  # only specks dropped
    r, c = np.nonzero(mask)
    x, y = m.cell_to_world(r, c)
    d = boxes_cover_distance(m, boxes, np.c_[x, y])
    assert d.max() <= 2 * m.resolution


def test_boxes_do_not_invade_free_space_much(nav2_maps):
    """Independent check from the other side: a fine sample of free cells far from walls stays clear."""
    m = load_map(nav2_maps / "depot.yaml")
    boxes = map_walls(m)
    from scipy import ndimage

    far = ndimage.distance_transform_edt(~m.occupied) > 3  # cells more than 3 cells from any occupied one
    r, c = np.nonzero(far)
    x, y = m.cell_to_world(r[::7], c[::7])
    assert boxes_cover_distance(m, boxes, np.c_[x, y]).min() > 0


def test_rectangle_gives_four_boxes_and_specks_vanish():
    data = np.zeros((40, 60), np.int8)
    data[10:30, 10] = 100
    data[10:30, 49] = 100
    data[10, 10:50] = 100
    data[29, 10:50] = 100
    data[35, 55] = 100  # a speck
    m = OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))
    boxes = map_walls(m)
    # a one-cell-wide ring has an outer and an inner outline: 2 × 4 edges, no box for the speck
    assert len(boxes) == 8
    lengths = sorted(round(b[3], 2) for b in boxes)
    assert lengths[-1] == 3.9 + 0.2  # outer long side 39 cells between centres plus one thickness
    assert all(np.hypot(b[0] - 5.55, b[1] - 3.55) > 0.5 for b in boxes)
