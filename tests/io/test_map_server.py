"""map_server maps: the three shared Nav2 maps (sizes from shared/maps/README.md) and round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from floorline.errors import InputError
from floorline.io.map_server import OccupancyMap, load_map, save_map


def _pgm(maps: Path, name: str) -> np.ndarray:
    return np.asarray(Image.open(maps / f"{name}.pgm"))


@pytest.mark.parametrize(
    ("name", "width", "height", "res", "origin"),
    [
        ("depot", 604, 307, 0.05, (0.0, 0.0, 0.0)),
        ("tb3_sandbox", 384, 384, 0.05, (-10.0, -10.0, 0.0)),
        ("warehouse", 1006, 1674, 0.03, (-15.1, -25.0, 0.0)),
    ],
)
def test_shared_maps_sizes_and_origins(name, width, height, res, origin, nav2_maps):
    m = load_map(nav2_maps / f"{name}.yaml")
    assert m.shape == (height, width)
    assert m.resolution == res
    assert m.origin == origin
    x0, y0, x1, y1 = m.extent()
    assert (x1 - x0, y1 - y0) == pytest.approx((width * res, height * res))


@pytest.mark.parametrize(
    ("name", "unknown_grey_is_unknown"), [("depot", False), ("tb3_sandbox", True), ("warehouse", True)]
)
def test_trinary_thresholds_against_pixels(name, unknown_grey_is_unknown, nav2_maps):
    """Cells follow p = (255 - v)/255 against each YAML's thresholds; grey 205 (p = 0.196) is free
    under depot's free_thresh 0.25, unknown under 0.196 (tb3_sandbox) and 0.1 (warehouse)."""
    m = load_map(nav2_maps / f"{name}.yaml")
    img = np.flipud(_pgm(nav2_maps, name))  # row 0 = bottom
    assert np.array_equal(m.data == 100, img == 0)
    assert np.array_equal(m.data == -1, (img == 205) if unknown_grey_is_unknown else np.zeros_like(img, bool))
    assert np.array_equal(m.data == 0, (img >= 254) | ((img == 205) & (not unknown_grey_is_unknown)))


def test_row_zero_is_the_bottom_of_the_image(nav2_maps):
    m = load_map(nav2_maps / "tb3_sandbox.yaml")
    img = _pgm(nav2_maps, "tb3_sandbox")
    assert np.array_equal(m.data[0] == 100, img[-1] == 0)
    assert np.array_equal(m.data[-1] == 100, img[0] == 0)


def test_world_cell_round_trip(nav2_maps):
    m = load_map(nav2_maps / "warehouse.yaml")
    rows = np.array([0, 10, 1673])
    cols = np.array([0, 500, 1005])
    x, y = m.cell_to_world(rows, cols)
    assert x[0] == pytest.approx(-15.1 + 0.015) and y[0] == pytest.approx(-25.0 + 0.015)
    r2, c2 = m.world_to_cell(x, y)
    assert np.array_equal(r2, rows) and np.array_equal(c2, cols)


def test_rotated_origin_round_trip():
    m = OccupancyMap(np.zeros((20, 30), np.int8), 0.1, (1.0, -2.0, 0.7))
    rr, cc = np.mgrid[0:20, 0:30]
    x, y = m.cell_to_world(rr, cc)
    r2, c2 = m.world_to_cell(x, y)
    assert np.array_equal(r2, rr) and np.array_equal(c2, cc)
    # cell (0, 0) centre is origin + R(yaw)·(res/2, res/2)
    c, s = np.cos(0.7), np.sin(0.7)
    assert (x[0, 0], y[0, 0]) == pytest.approx((1.0 + 0.05 * (c - s), -2.0 + 0.05 * (s + c)))


@pytest.mark.parametrize("name", ["depot", "tb3_sandbox"])
def test_save_load_round_trip(tmp_path, name, nav2_maps):
    m = load_map(nav2_maps / f"{name}.yaml")
    save_map(m, tmp_path / "copy.yaml")
    m2 = load_map(tmp_path / "copy.yaml")
    assert np.array_equal(m.data, m2.data)
    assert m2.resolution == m.resolution and m2.origin == m.origin
    assert (tmp_path / "copy.pgm").is_file()


def test_scale_mode_round_trip_png(tmp_path):
    rng = np.random.default_rng(0)
    data = rng.integers(0, 101, size=(12, 17)).astype(np.int8)
    data[3, 4] = -1
    m = OccupancyMap(data, 0.05, (0.5, 0.25, 0.0))
    save_map(m, tmp_path / "s.yaml", image_format="png")
    m2 = load_map(tmp_path / "s.yaml")
    assert np.array_equal(m2.data, data)


def test_negate_and_raw(tmp_path):
    img = np.array([[0, 128, 255]], dtype=np.uint8)
    Image.fromarray(img).save(tmp_path / "m.pgm")
    (tmp_path / "neg.yaml").write_text(
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 1\noccupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    assert load_map(tmp_path / "neg.yaml").data.tolist() == [[0, -1, 100]]
    (tmp_path / "raw.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: raw\n")
    assert load_map(tmp_path / "raw.yaml").data.tolist() == [[0, -128, -1]]


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", "origin"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", "mode"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\ncolour: 1\n", "colour"),
        ("image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "image"),
        ("resolution: 0.1\norigin: [0, 0, 0]\n", "image"),
    ],
)
def test_bad_map_yaml_names_file_and_key(tmp_path, text, key):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(InputError) as exc:
        load_map(tmp_path / "bad.yaml")
    assert str(exc.value).startswith(f"{tmp_path / 'bad.yaml'}: {key}:")
