"""The floor guard: near-obstacle floor that does not look like floor is ignored, nothing else moves.

Scenes are drawn on the default rig's camera at 320×240 over a flat floor, so every floor distance
the guard uses has a closed form (a pixel's ray meets the floor ``h / tan(θ + atan((v − c_y)/f_y))``
ahead, level, in its own column's direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.geometry.camera import PinholeCamera
from floorline.labeling.errors import LabelError
from floorline.labeling.floor_guard import (
    IGNORE,
    FloorGuardConfig,
    _floor_xy,
    guard_floor_labels,
    junction_rows,
)
from floorline.rig import RigConfig

W, H = 320, 240


@dataclass(frozen=True)
class Floor:
    camera: PinholeCamera
    height_m: float
    tilt_rad: float


def _floor() -> Floor:
    cam = RigConfig().camera
    return Floor(cam.model().scaled(W, H), float(cam.height_m), float(cam.tilt_rad))


FLOOR = _floor()


def _forward_m(v: float) -> float:
    """Level distance ahead of the camera at which the centre column's row ``v`` meets the floor."""
    c = FLOOR.camera
    return FLOOR.height_m / math.tan(FLOOR.tilt_rad + math.atan((v - c.cy) / c.fy))


def _row_at(forward_m: float) -> int:
    """The centre column's row nearest the floor point ``forward_m`` ahead."""
    c = FLOOR.camera
    return round(c.cy + c.fy * math.tan(math.atan(FLOOR.height_m / forward_m) - FLOOR.tilt_rad))


def _label(boundary: np.ndarray) -> np.ndarray:
    """Column-wise free space: rows ≤ boundary[u] non-drivable, rows below drivable."""
    rows = np.arange(H)[:, None]
    return np.where(rows <= boundary[None, :], 0, 1).astype(np.uint8)


def _grey_floor(seed: int = 0) -> np.ndarray:
    """A mid-grey image with ±6 levels of noise: shading the guard must read as floor."""
    rng = np.random.default_rng(seed)
    return np.clip(128 + rng.integers(-6, 7, size=(H, W, 3)), 0, 255).astype(np.uint8)


@given(v=st.integers(min_value=int(FLOOR.camera.cy - FLOOR.camera.fy * math.tan(FLOOR.tilt_rad)) + 2,
                     max_value=H - 1))  # fmt: skip
def test_floor_coordinates_match_the_closed_form(v: int) -> None:
    x, y = _floor_xy(FLOOR.camera, FLOOR.height_m, FLOOR.tilt_rad)
    u0 = int(FLOOR.camera.cx - 0.5)  # the column whose centre is nearest the principal point
    assert y[v, u0] == pytest.approx(_forward_m(v), rel=1e-9)
    assert abs(x[v, u0]) < 0.01 * y[v, u0]
    # a column to the right sees the floor to the right, at the same level distance ahead
    assert x[v, W - 1] > 0 and y[v, W - 1] == pytest.approx(y[v, u0], rel=1e-9)


def test_rows_at_and_above_the_horizon_have_no_floor_point() -> None:
    _x, y = _floor_xy(FLOOR.camera, FLOOR.height_m, FLOOR.tilt_rad)
    horizon = FLOOR.camera.cy - FLOOR.camera.fy * math.tan(FLOOR.tilt_rad)
    assert np.isnan(y[: math.floor(horizon) + 1]).all() and np.isfinite(y[int(horizon) + 2 :]).all()


def test_junction_rows_are_each_columns_lowest_obstacle_pixel_above_floor() -> None:
    label = _label(np.full(W, 50))
    label[:, 10] = IGNORE  # an unlabelled column
    label[:, 11] = 0  # an obstacle to the bottom: no floor beneath
    label[:, 12] = 1  # floor to the top: nothing seen
    label[120:, 13] = IGNORE  # an ignored run below the junction leaves it the junction
    rows = junction_rows(label)
    assert rows[0] == 50 and rows[13] == 50
    assert rows[10] == -1 and rows[11] == -1 and rows[12] == -1


def _lamp_scene() -> tuple[np.ndarray, np.ndarray, dict]:
    """A wall 4 m ahead; a pole 1.5 m ahead in columns 158–161 (the lidar's hit); a red base disc
    around it, 0.12 m in radius, below the scan plane, so the weak label calls it floor; a blue decal
    0.7 m from every junction. Returns image, weak label and the regions."""
    wall, pole = _row_at(4.0), _row_at(1.5)
    boundary = np.full(W, wall)
    boundary[158:162] = pole
    label = _label(boundary)
    image = _grey_floor()
    x, y = _floor_xy(FLOOR.camera, FLOOR.height_m, FLOOR.tilt_rad)
    centre_y = 1.5 + 0.02  # the pole's axis, just behind its front
    disc = (x**2 + (y - centre_y) ** 2 <= 0.12**2) & (label == 1)
    decal = ((x - 0.3) ** 2 + (y - 0.8) ** 2 <= 0.08**2) & (label == 1)
    image[disc] = (200, 30, 30)
    image[decal] = (30, 30, 200)
    return image, label, {"disc": disc, "decal": decal, "pole": pole, "wall": wall}


def test_a_base_unlike_the_floor_is_ignored_from_its_lowest_pixel_up_to_the_junction() -> None:
    image, label, r = _lamp_scene()
    out = guard_floor_labels(image, label, FLOOR)
    disc = r["disc"]
    assert disc.sum() > 50
    assert (out[disc] == IGNORE).all()
    # above the disc, in its columns, up to each column's junction (the pole's, or the wall's beside
    # the pole): a drivable label there would put the boundary above the disc, i.e. call it floor
    for u in np.flatnonzero(disc.any(axis=0)):
        lowest = np.flatnonzero(disc[:, u]).max()
        j = r["pole"] if 158 <= u < 162 else r["wall"]
        assert (out[j + 1 : lowest + 1, u] == IGNORE).all()
        assert (out[lowest + 1 :, u] == label[lowest + 1 :, u]).all()
    # the decal is as unlike the grey floor, but far from every junction: still taught as floor
    assert (out[r["decal"]] == 1).all()
    # columns without the disc keep their weak label
    others = ~disc.any(axis=0)
    np.testing.assert_array_equal(out[:, others], label[:, others])


def test_a_colour_the_floor_shows_elsewhere_is_floor() -> None:
    """A decal of the base's colour far from any obstacle makes that colour part of this floor."""
    image, label, r = _lamp_scene()
    image[r["decal"]] = (200, 30, 30)
    np.testing.assert_array_equal(guard_floor_labels(image, label, FLOOR), label)


def test_a_base_the_colour_of_the_floor_stays_floor() -> None:
    image, label, r = _lamp_scene()
    image[r["disc"]] = _grey_floor(1)[r["disc"]]
    np.testing.assert_array_equal(guard_floor_labels(image, label, FLOOR), label)


def test_a_single_odd_pixel_is_not_a_base() -> None:
    wall = _row_at(2.0)
    label = _label(np.full(W, wall))
    image = _grey_floor()
    v = wall + 2  # about 0.1 m in front of the wall
    assert _forward_m(v) > 2.0 - 0.3
    image[v, 100] = (255, 0, 255)  # one speck
    np.testing.assert_array_equal(guard_floor_labels(image, label, FLOOR), label)
    image[v, 100:104] = (255, 0, 255)  # four pixels wide: a base
    out = guard_floor_labels(image, label, FLOOR)
    assert (out[wall + 1 : v + 1, 100:104] == IGNORE).all()
    assert (out[:, :100] == label[:, :100]).all() and (out[:, 104:] == label[:, 104:]).all()


def test_without_enough_reference_floor_the_label_is_kept() -> None:
    image, label, _ = _lamp_scene()
    strict = FloorGuardConfig(min_reference_px=H * W)
    np.testing.assert_array_equal(guard_floor_labels(image, label, FLOOR, strict), label)
    empty = np.full((H, W), IGNORE, np.uint8)
    np.testing.assert_array_equal(guard_floor_labels(image, empty, FLOOR), empty)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_only_floor_labels_change_and_only_to_ignore_in_one_run_below_the_junction(seed: int) -> None:
    rng = np.random.default_rng(seed)
    horizon = int(FLOOR.camera.cy - FLOOR.camera.fy * math.tan(FLOOR.tilt_rad)) + 2
    boundary = rng.integers(horizon, H - 2, size=W)
    label = _label(boundary)
    label[:, rng.random(W) < 0.1] = IGNORE
    # blotches of random colour on the floor, anywhere
    image = _grey_floor(seed % 1000)
    for _ in range(6):
        u, v = int(rng.integers(0, W - 12)), int(rng.integers(horizon, H - 4))
        image[v : v + 4, u : u + 12] = rng.integers(0, 256, size=3)
    out = guard_floor_labels(image, label, FLOOR)
    changed = out != label
    assert (label[changed] == 1).all() and (out[changed] == IGNORE).all()
    rows = junction_rows(label)
    for u in np.flatnonzero(changed.any(axis=0)):
        run = np.flatnonzero(changed[:, u])
        assert run[0] == rows[u] + 1 and (np.diff(run) == 1).all()


def test_bad_input_is_refused_with_the_field() -> None:
    image, label, _ = _lamp_scene()
    with pytest.raises(LabelError, match="image"):
        guard_floor_labels(image[:, :-1], label, FLOOR)
    with pytest.raises(LabelError, match="camera"):
        guard_floor_labels(image[:-2], label[:-2], FLOOR)
    for field, value in (("radius_m", 0.0), ("bins", 1), ("min_share", 1.0), ("open_px", 0),
                         ("radius_m", math.inf)):  # fmt: skip
        with pytest.raises(LabelError, match=field):
            FloorGuardConfig(**{field: value})
