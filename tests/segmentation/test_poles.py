"""Pasted thin poles: drawn where the camera would see them, labelled exactly, never hidden."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from seg_synthetic import CAM, GEOM, H, W, floor_frame, scene
from seg_synthetic import project_base as _project

from floorline.errors import InputError
from floorline.segmentation.data import AugmentConfig, augment
from floorline.segmentation.poles import Pole, PoleConfig, draw_pole, paste_poles


def _pole(x: float, y: float, d: float, height: float = 1.5, base_r: float = 0.0) -> Pole:
    """A pole standing at base_link (x, y) on the floor, coloured pure red."""
    (u, v) = _project(np.array([[x, y, 0.0]]))[0]
    return Pole(
        u, v, d, height, base_r, 0.03, 0.0, np.tile([1.0, 0.0, 0.0], (H, 1)), np.array([0.0, 0.0, 1.0])
    )


@pytest.mark.parametrize("x, d", [(1.0, 0.024), (2.0, 0.024), (1.5, 0.05), (3.0, 0.012)])
def test_a_pole_is_as_wide_as_its_projection_and_labelled_from_its_contact_up(x, d):
    image, label = floor_frame()
    out = draw_pole(image, label, _pole(x, 0.0, d), GEOM)
    assert out is not None
    img, lab = out
    # truth from the camera model: the pole's two edges at 0.5 m height, seen straight ahead
    (ul, _), (ur, _) = _project(np.array([[x, d / 2, 0.5], [x, -d / 2, 0.5]]))
    width_px = abs(ur - ul)
    row = round(float(_project(np.array([[x, 0.0, 0.5]]))[0][1]))
    # over grey 0.5, green is (1 − coverage)·0.5 whatever the shading: the coverage sums to the width
    coverage = (0.5 - img[row, :, 1]) / 0.5
    assert coverage.sum() == pytest.approx(width_px, rel=0.05)
    # labelled columns: those covered at least half, non-drivable from the contact row up
    (_, v_foot) = _project(np.array([[x, 0.0, 0.0]]))[0]
    blocked = np.flatnonzero(lab[int(v_foot) - 1] == 0)
    # exactly the columns the drawn pole covers at least half in some row (it widens as it nears the
    # camera's image plane, towards its top, so that is more than the width at 0.5 m)
    drawn = (0.5 - img[..., 1]) / 0.5
    assert np.array_equal(blocked, np.flatnonzero(drawn.max(axis=0) >= 0.5 - 1e-5))
    assert blocked.size >= math.floor(width_px)
    for c in blocked:
        assert np.all(lab[: int(v_foot), c] == 0)
        assert np.all(lab[math.floor(v_foot + 0.5) + 1 :, c] == 1)
    # nothing changes outside the pole's columns
    others = np.setdiff1d(np.arange(W), np.flatnonzero(np.abs(img - image).sum(axis=(0, 2)) > 0))
    assert np.array_equal(lab[:, others], label[:, others])


def test_a_poles_top_is_where_the_camera_sees_it():
    image, label = floor_frame()
    # a short pole 2 m ahead, 0.6 m tall: its top lies inside the frame
    img, _ = draw_pole(image, label, _pole(2.0, 0.3, 0.05, height=0.6), GEOM)
    (u_top, v_top), (_, v_foot) = _project(np.array([[2.0, 0.3, 0.6], [2.0, 0.3, 0.0]]))
    red_rows = np.flatnonzero((img[..., 0] - img[..., 1]).max(axis=1) > 0.05)
    assert abs(red_rows.min() - v_top) <= 1.0
    assert abs(red_rows.max() - v_foot) <= 1.0
    # the axis leans as the camera's pitch makes it: its column at the top is the projected one
    top_cols = np.flatnonzero(img[red_rows.min() + 1, :, 0] - img[red_rows.min() + 1, :, 1] > 0.05)
    assert abs(top_cols.mean() - u_top) <= 1.0


# (0.8, 0.25): the rim's forward direction must be level; one tilted with the camera (round 24's
# mend) put this near rim 23 rows too far
@pytest.mark.parametrize("x, base_r", [(1.2, 0.15), (0.8, 0.15), (0.8, 0.25), (2.0, 0.22)])
def test_a_base_is_labelled_from_its_near_rim_and_drawn_in_its_own_colour(x, base_r):
    image, label = floor_frame()
    img, lab = draw_pole(image, label, _pole(x, 0.0, 0.024, base_r=base_r), GEOM)
    (_, v_near) = _project(np.array([[x - base_r, 0.0, 0.0]]))[0]
    # the silhouette's side columns: the widest of both rims' projected points (near points look wider)
    ang = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    rims = np.concatenate(
        [
            np.column_stack([x + base_r * np.cos(ang), base_r * np.sin(ang), np.full(ang.size, z)])
            for z in (0.0, 0.03)
        ]
    )
    u_rim = _project(rims)[:, 0]
    u_l, u_r = u_rim.min(), u_rim.max()
    c = round(CAM.cx)
    lowest_blocked = np.flatnonzero(lab[:, c] == 0).max()
    assert abs(lowest_blocked - v_near) <= 1.0
    blue = np.flatnonzero((img[..., 2] - img[..., 1]).max(axis=0) > 0.05)
    assert abs(blue.min() - min(u_l, u_r)) <= 1.5 and abs(blue.max() - max(u_l, u_r)) <= 1.5
    # every labelled column stays top-down
    for col in range(W):
        zeros = np.flatnonzero(lab[:, col] == 0)
        assert zeros.size == 0 or np.all(lab[: zeros.max() + 1, col] == 0)


def test_a_pole_behind_a_nearer_obstacle_is_not_drawn():
    image, label = floor_frame()
    (u, v) = _project(np.array([[2.0, 0.0, 0.0]]))[0]
    label[int(v) + 20 :, int(u) - 10 : int(u) + 10] = 0  # something nearer, below the contact row
    assert draw_pole(image, label, _pole(2.0, 0.0, 0.03), GEOM) is None


def test_a_contact_above_the_horizon_is_refused():
    image, label = floor_frame()
    pole = Pole(100.0, 2.0, 0.03, 1.0, 0.0, 0.03, 0.0, np.zeros((H, 3)), np.zeros(3))
    assert draw_pole(image, label, pole, GEOM) is None


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_pasting_keeps_every_column_top_down_and_never_hides_a_nearer_obstacle(seed):
    rng = np.random.default_rng(seed)
    img8, mask = scene(rng, width=W, height=H, n_blocks=3)
    image = img8.astype(np.float32) / 255.0
    config = PoleConfig(prob=1.0, count=(3, 3), base_prob=0.5)
    out, lab, n = paste_poles(image, mask, rng, GEOM, config)
    assert 0 <= n <= 3
    for c in range(W):
        zeros = np.flatnonzero(lab[:, c] == 0)
        if zeros.size:
            assert np.all(lab[: zeros.max() + 1, c] != 1)  # nothing drivable above an obstacle
        # the original boundary never moves up: pasting only adds obstacles (or ignores slivers)
        assert np.all(lab[mask[:, c] == 0, c] == 0)
    changed_cols = np.flatnonzero(np.abs(out - image).sum(axis=(0, 2)) > 1e-6)
    assert np.array_equal(
        lab[:, np.setdiff1d(np.arange(W), changed_cols)], mask[:, np.setdiff1d(np.arange(W), changed_cols)]
    )


def test_augment_with_poles_keeps_the_other_steps_draws():
    rng_img = np.random.default_rng(3)
    img8, mask = scene(rng_img, width=W, height=H)
    image = img8.astype(np.float32) / 255.0
    blocked = np.zeros_like(mask)  # nowhere to stand: the poles draw but paste nothing
    plain = augment(image, blocked, np.random.default_rng(7), AugmentConfig())
    with_poles = augment(
        image, blocked, np.random.default_rng(7), AugmentConfig(poles=PoleConfig(prob=1.0)), GEOM
    )
    assert np.array_equal(plain[0], with_poles[0]) and np.array_equal(plain[1], with_poles[1])
    # where poles can stand, they change the frame (with every other step the same)
    pasted = augment(
        image, mask, np.random.default_rng(7), AugmentConfig(poles=PoleConfig(prob=1.0, count=(3, 3))), GEOM
    )
    assert (pasted[1] == 0).sum() > (
        augment(image, mask, np.random.default_rng(7), AugmentConfig())[1] == 0
    ).sum()


def test_augment_config_round_trips_through_a_stored_dict():
    cfg = AugmentConfig(poles=PoleConfig(prob=0.5, count=(2, 4)))
    stored = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()}
    stored["poles"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in stored["poles"].items()}
    assert AugmentConfig.from_dict(stored) == cfg
    assert AugmentConfig.from_dict({"brightness": 0.1}) == AugmentConfig(brightness=0.1)


@pytest.mark.parametrize(
    "field, value",
    [("prob", 1.5), ("base_prob", -0.1), ("diameter_m", (0.0, 0.02)), ("height_m", (2.0, 1.0))],
)
def test_bad_pole_settings_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        AugmentConfig(poles=PoleConfig(**{field: value})).validate()


class _RigDataset:
    """Full-size frames of the default rig (640×480), as a collected dataset holds them."""

    def __init__(self, n: int = 4):
        from floorline.rig import RigConfig

        rng = np.random.default_rng(1)
        self.rig = RigConfig()
        self._data = [scene(rng, 640, 480, n_blocks=1) for _ in range(n)]

    def image(self, i):
        return self._data[i][0]

    def label(self, i):
        return self._data[i][1]


def test_training_frames_take_the_floor_geometry_from_the_datasets_rig_and_paste_poles():
    from floorline.segmentation.data import SegmentationFrames

    ds = _RigDataset()
    cfg = AugmentConfig(poles=PoleConfig(prob=1.0, count=(3, 3)))
    frames = SegmentationFrames(ds, range(4), (W, H), cfg, seed=0)

    # the rig's 640×480 intrinsics halved, pixel-centre convention: the test's own 320×240 camera
    def facts(g):
        return (g.fx_px, g.fy_px, g.cx_px, g.cy_px, g.height_m, g.tilt_rad)

    assert facts(frames.floor) == pytest.approx(facts(GEOM), rel=1e-4)
    plain = SegmentationFrames(ds, range(4), (W, H), AugmentConfig(), seed=0)
    more = sum(int((frames[i][1] == 0).sum() - (plain[i][1] == 0).sum()) for i in range(4))
    assert more > 0
    # a dataset without a rig trains as before: nothing pasted
    bare = SegmentationFrames(
        object.__new__(type("NoRig", (), {"image": ds.image, "label": ds.label})), range(4), (W, H), cfg
    )
    assert bare.floor is None
