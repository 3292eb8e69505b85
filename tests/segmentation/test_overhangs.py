"""Pasted ellipsoids: drawn where the camera sees them, the floor beneath their bulge labelled, never
hidden. The truth is the geometry module's own projection of sampled surface and floor points, not the
ray casting under test."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st
from seg_synthetic import CAM, GEOM, H, W, floor_frame, scene
from seg_synthetic import project_base as _project

from floorline.errors import InputError
from floorline.segmentation.data import AugmentConfig, augment
from floorline.segmentation.overhangs import Ellipsoid, OverhangConfig, draw_ellipsoid, paste_overhangs

RED = np.array([1.0, 0.0, 0.0])


def _ellipsoid(x: float, y: float, a: float, b: float, c: float, yaw: float = 0.0) -> Ellipsoid:
    """An ellipsoid resting on base_link (x, y), red, lit from above the camera. ``yaw`` turns ``a``
    from the camera's right towards forward (base_link: from −y towards +x)."""
    (u, v) = _project(np.array([[x, y, 0.0]]))[0]
    return Ellipsoid(u, v, a, b, c, yaw, (0.0, -0.8, -0.6), np.broadcast_to(RED, (H, W, 3)))


def _surface(x, y, a, b, c, yaw, n=300_000, seed=0) -> np.ndarray:
    """Points on the ellipsoid's surface in base_link (a along the camera's right turned by yaw)."""
    g = np.random.default_rng(seed).normal(size=(n, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    # the camera's right is base_link −y, its level forward +x
    right, fwd = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    e1 = math.cos(yaw) * right + math.sin(yaw) * fwd
    e2 = -math.sin(yaw) * right + math.cos(yaw) * fwd
    return (
        np.array([x, y, c]) + a * g[:, :1] * e1 + b * g[:, 1:2] * e2 + c * g[:, 2:3] * np.array([0, 0, 1.0])
    )


def _outline(x, y, a, b, yaw, n=40_000) -> np.ndarray:
    """Points on the outline of the floor ellipse beneath the widest section (base_link, z = 0). The
    floor ellipse projects to a convex region, so a column's lowest row inside it lies on this outline;
    sampling the outline densely (not the filled ellipse, whose points thin out at the near edge, where
    perspective magnifies the floor) gives that row to a small fraction of a pixel."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    right, fwd = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    e1 = math.cos(yaw) * right + math.sin(yaw) * fwd
    e2 = -math.sin(yaw) * right + math.cos(yaw) * fwd
    return np.array([x, y, 0.0]) + (a * np.cos(t))[:, None] * e1 + (b * np.sin(t))[:, None] * e2


@pytest.mark.parametrize("x, r", [(1.0, 0.15), (1.5, 0.2), (2.5, 0.3)])
def test_a_balls_label_reaches_the_floor_seen_beneath_its_bulge(x, r):
    image, label = floor_frame()
    out = draw_ellipsoid(image, label, _ellipsoid(x, 0.0, r, r, r), GEOM)
    assert out is not None
    img, lab = out
    c = round(CAM.cx)
    # the ball's lowest pixel in this column, from projected surface points
    uv = _project(_surface(x, 0.0, r, r, r, 0.0))
    in_col = np.abs(uv[:, 0] - c) < 0.5
    v_bottom = uv[in_col, 1].max()
    red = np.flatnonzero(img[:, c, 0] - img[:, c, 1] > 0.2)
    assert abs(red.max() - v_bottom) <= 1.5  # a row half covered and dimly lit may not read red
    # the label: non-drivable down to the floor under the ball's near edge (x − r), which lies in front
    (_, v_near) = _project(np.array([[x - r, 0.0, 0.0]]))[0]
    boundary = np.flatnonzero(lab[:, c] == 0).max()
    assert abs(boundary - v_near) <= 1.0
    assert boundary >= red.max() + 3  # floor that is seen, and labelled as not drivable
    seen = img[red.max() + 2 : boundary, c]  # past the edge row, which is partly the ball
    assert np.allclose(seen[:, 0], seen[:, 1]) and np.allclose(seen[:, 1], seen[:, 2])  # grey: floor
    assert np.all(lab[boundary + 1 :, c] == 1)


# no shrinking: each example projects 300 k points, and a failure's own values are printed
@settings(max_examples=25, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(
    x=st.floats(0.9, 3.0),
    y=st.floats(-0.8, 0.8),
    a=st.floats(0.1, 0.35),
    b=st.floats(0.1, 0.35),
    c=st.floats(0.1, 0.35),
    yaw=st.floats(-math.pi, math.pi),
)
# found by CI: near, flat floor edge; the filled-ellipse truth read it 2.9 px short
@example(x=0.91, y=0.0777, a=0.3255, b=0.3467, c=0.1558, yaw=0.93)
def test_the_silhouette_and_the_blocked_floor_match_projected_points(x, y, a, b, c, yaw):
    image, label = floor_frame()
    out = draw_ellipsoid(image, label, _ellipsoid(x, y, a, b, c, yaw), GEOM)
    uv_s = _project(_surface(x, y, a, b, c, yaw))
    if out is None:
        # refused only when it does not fit in view
        assert uv_s[:, 0].min() < 0 or uv_s[:, 0].max() > W - 1 or uv_s[:, 1].max() > H - 1
        return
    img, lab = out
    uv_f = _project(_outline(x, y, a, b, yaw))
    # the grey floor keeps R = G (its contact shadow too), so R − G = coverage × shading (≥ 0.35):
    # any pixel with one of its four samples on the body reads above 0.05
    red = (img[..., 0] - img[..., 1]) > 0.05
    # the sides: the drawn columns span the projected points' columns
    drawn = np.flatnonzero(red.any(axis=0))
    assert abs(drawn.min() - max(uv_s[:, 0].min(), 0)) <= 1.5
    assert abs(drawn.max() - min(uv_s[:, 0].max(), W - 1)) <= 1.5
    # top and bottom, per column, away from the sides (where the outline runs steeply, a column's
    # rows move fast with its position inside the pixel): the samples at that column's centre
    spans = {}
    for col in drawn.tolist():
        s = np.abs(uv_s[:, 0] - col) < 0.1
        if s.sum() >= 20:
            spans[col] = (uv_s[s, 1].min(), uv_s[s, 1].max())
    widest = max(hi - lo for lo, hi in spans.values())
    for col, (lo, hi) in spans.items():
        if hi - lo < 0.6 * widest:
            continue
        rows = np.flatnonzero(red[:, col])
        assert abs(rows.max() - min(hi, H - 1)) <= 1.5
        assert abs(rows.min() - max(lo, 0)) <= 1.5
        # lowest non-drivable row: the nearer of the silhouette's bottom and the floor beneath it. A
        # column at the floor ellipse's side tip is skipped too: the label's half-a-pixel rule and the
        # truth's column centre disagree there on a sliver of floor
        near = [np.abs(uv_f[:, 0] - k) < 0.1 for k in (col - 1, col, col + 1)]
        if len({bool(n.any()) for n in near}) > 1:
            continue
        f = near[1]
        truth = max(hi, uv_f[f, 1].max() if f.any() else -1)
        blocked = np.flatnonzero(lab[:, col] == 0).max()
        # the label blocks a pixel when 2 of its 4 samples (±¼ px) are inside, the truth reads the
        # column's centre on the outline (400 random cases off-line, a third of them within 1.1 m:
        # at most 1.09 px)
        assert abs(blocked - min(truth, H - 1)) <= 1.5
    # every column stays top-down: nothing drivable above a non-drivable pixel
    for col in range(W):
        zeros = np.flatnonzero(lab[:, col] == 0)
        assert zeros.size == 0 or np.all(lab[: zeros.max() + 1, col] != 1)


def test_an_ellipsoid_behind_a_nearer_obstacle_is_not_drawn_and_one_in_front_is():
    image, label = floor_frame()
    (u, v) = _project(np.array([[2.0, 0.0, 0.0]]))[0]
    nearer = label.copy()
    nearer[: int(v) + 10, int(u) - 10 : int(u) + 10] = 0  # an object whose contact is nearer than 2 m
    assert draw_ellipsoid(image, nearer, _ellipsoid(2.0, 0.0, 0.2, 0.2, 0.2), GEOM) is None
    (_, v_far) = _project(np.array([[3.0, 0.0, 0.0]]))[0]
    farther = label.copy()
    farther[: int(v_far), :] = 0  # a wall at 3 m: the ball (far edge 2.2 m) stands in front of it
    assert draw_ellipsoid(image, farther, _ellipsoid(2.0, 0.0, 0.2, 0.2, 0.2), GEOM) is not None
    ignored = label.copy()
    ignored[v_far.astype(int) :, int(u)] = 255  # an unknown column: it might hide something nearer
    assert draw_ellipsoid(image, ignored, _ellipsoid(2.0, 0.0, 0.2, 0.2, 0.2), GEOM) is None


def test_a_contact_above_the_horizon_or_too_near_is_refused():
    image, label = floor_frame()
    sky = Ellipsoid(100.0, 2.0, 0.2, 0.2, 0.2, 0.0, (0.0, -1.0, 0.0), np.zeros((H, W, 3)))
    assert draw_ellipsoid(image, label, sky, GEOM) is None
    # a body that would reach within 0.1 m of the camera plane
    assert draw_ellipsoid(image, label, _ellipsoid(0.45, 0.0, 0.4, 0.4, 0.4), GEOM) is None
    assert draw_ellipsoid(image, label, _ellipsoid(1.5, 0.0, 0.4, 0.4, 0.4), GEOM) is not None


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_pasting_keeps_every_column_top_down_and_only_adds_obstacles(seed):
    rng = np.random.default_rng(seed)
    img8, mask = scene(rng, width=W, height=H, n_blocks=3)
    image = img8.astype(np.float32) / 255.0
    out, lab, n = paste_overhangs(image, mask, rng, GEOM, OverhangConfig(prob=1.0, count=(2, 2)))
    assert 0 <= n <= 2
    for c in range(W):
        zeros = np.flatnonzero(lab[:, c] == 0)
        if zeros.size:
            assert np.all(lab[: zeros.max() + 1, c] != 1)
        assert np.all(lab[mask[:, c] == 0, c] == 0)  # the frame's own obstacles stay
    untouched = np.flatnonzero(np.abs(out - image).sum(axis=(0, 2)) <= 1e-6)
    assert np.array_equal(lab[:, untouched], mask[:, untouched])


def test_pasting_adds_objects_on_an_open_floor():
    image, label = floor_frame()
    total = 0
    for seed in range(10):
        _, lab, n = paste_overhangs(image, label, np.random.default_rng(seed), GEOM, OverhangConfig(prob=1.0))
        total += n
        assert (n > 0) == bool((lab != label).any())
    assert total >= 8


def test_augment_with_overhangs_keeps_the_other_steps_draws():
    img8, mask = scene(np.random.default_rng(3), width=W, height=H)
    image = img8.astype(np.float32) / 255.0
    blocked = np.zeros_like(mask)  # nowhere to stand: the draws happen, nothing is pasted
    plain = augment(image, blocked, np.random.default_rng(7), AugmentConfig())
    cfg = AugmentConfig(overhangs=OverhangConfig(prob=1.0))
    with_over = augment(image, blocked, np.random.default_rng(7), cfg, GEOM)
    assert np.array_equal(plain[0], with_over[0]) and np.array_equal(plain[1], with_over[1])
    pasted = augment(image, mask, np.random.default_rng(7), cfg, GEOM)
    unpasted = augment(image, mask, np.random.default_rng(7), AugmentConfig())
    assert (pasted[1] == 0).sum() > (unpasted[1] == 0).sum()


def test_augment_config_round_trips_overhangs_through_a_stored_dict():
    cfg = AugmentConfig(overhangs=OverhangConfig(prob=0.5, count=(1, 3)))
    stored = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()}
    for key in ("poles", "overhangs"):
        stored[key] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in stored[key].items()}
    assert AugmentConfig.from_dict(stored) == cfg


@pytest.mark.parametrize(
    "field, value",
    [
        ("prob", 1.5),
        ("texture_prob", -0.1),
        ("half_width_m", (0.0, 0.2)),
        ("aspect", (1.2, 0.5)),
        ("half_height_m", (0.1, 0.6)),
    ],
)
def test_bad_overhang_settings_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        AugmentConfig(overhangs=OverhangConfig(**{field: value})).validate()
