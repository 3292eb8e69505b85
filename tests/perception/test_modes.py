"""SegmenterPerception's floor threshold: which pixels count as floor, and how sure each obstacle ray is."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from floorline.geometry.camera import backproject_to_floor, horizon_row
from floorline.perception.errors import PerceptionInputError
from floorline.perception.modes import SegmenterPerception
from floorline.rig import RigConfig

LEG_P = 0.7  # P(drivable) the fake network gives a half-recognised leg
LEG_COLS = slice(300, 341)
LEG_FOOT = 380  # image row of the leg's floor contact (the leg spans rows above it)


class FakeSegmenter:
    """P(drivable): 0.99 on the floor below the horizon, 0.01 above it, LEG_P on a vertical stripe."""

    def __init__(self, rig: RigConfig) -> None:
        cam = rig.camera.model()
        self.h, self.w = cam.height, cam.width
        self.horizon = int(np.ceil(horizon_row(cam, rig.camera.tilt_rad)))

    def predict_with_confidence(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        prob = np.full((self.h, self.w), 0.99, np.float32)
        prob[: self.horizon + 5] = 0.01
        prob[self.horizon + 5 : LEG_FOOT, LEG_COLS] = LEG_P
        return (prob >= 0.5).astype(np.uint8), prob


class FrameSource:
    def __init__(self, h: int, w: int) -> None:
        self.rgb = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)

    def render(self, floor: bool = True) -> SimpleNamespace:
        return SimpleNamespace(rgb=self.rgb, floor=None)


def _observe(tau: float | None):
    rig = RigConfig()
    seg = FakeSegmenter(rig)
    perception = SegmenterPerception(rig, seg, name="model", floor_threshold=tau, column_step=1)
    pose = np.zeros(3)
    return rig, perception.observe(FrameSource(seg.h, seg.w), pose)


def test_argmax_threshold_lets_a_half_recognised_leg_pass_as_floor() -> None:
    _, obs = _observe(None)
    leg = obs.rays.columns[(obs.rays.columns >= 300) & (obs.rays.columns <= 340)]
    # the leg's columns see floor up to the horizon band: their rays end far beyond the leg's foot
    assert obs.rays.dist[leg].min() > 2.0 * _foot_distance(RigConfig())


def _foot_distance(rig: RigConfig) -> float:
    """Horizontal distance (m) from the camera's floor point to the floor seen at (u=320, LEG_FOOT−1),
    the last row the leg covers."""
    cam = rig.camera.model()
    T_wo = rig.camera.T_base_optical()
    pts, ok = backproject_to_floor(cam, T_wo, [[320.0, LEG_FOOT - 1.0]])
    assert ok.all()
    cam_xy = T_wo[:2, 3]  # the robot at the origin: base_link is the world frame
    return float(np.hypot(*(pts[0, :2] - cam_xy)))


def test_stricter_threshold_ends_the_ray_at_the_leg_with_a_weight_from_the_margin() -> None:
    rig, obs = _observe(0.8)
    cols = obs.rays.columns
    leg = (cols >= 302) & (cols <= 338)
    assert obs.rays.is_obstacle[leg].all()
    # the ray ends where the leg meets the floor: the floor point of the last floor row (closed form
    # of the back-projection), to within a row's footprint on the floor
    np.testing.assert_allclose(obs.rays.dist[leg], _foot_distance(rig), atol=0.02)
    # the confidence weight over the leg's rows: (τ − P) / τ, lifted by the floor f: f + (1 − f)·w
    f = SegmenterPerception.confidence_floor
    np.testing.assert_allclose(obs.weights[leg], f + (1 - f) * (0.8 - LEG_P) / 0.8, atol=1e-6)


def test_threshold_one_half_keeps_the_original_weight_formula() -> None:
    """At τ = 0.5, (τ − P)/τ = 1 − 2P = 2(1 − P) − 1: the weight the map got before the threshold."""
    _, default = _observe(None)
    _, half = _observe(0.5)
    np.testing.assert_array_equal(default.rays.dist, half.rays.dist)
    np.testing.assert_array_equal(default.weights, half.weights)
    wall = default.rays.is_obstacle
    f = SegmenterPerception.confidence_floor
    np.testing.assert_allclose(
        default.weights[wall], f + (1 - f) * np.clip(2 * (1 - 0.01) - 1, 0, 1), atol=1e-6
    )


@pytest.mark.parametrize("floor", [0.0, 0.5, 0.9])
def test_the_weight_floor_lifts_every_obstacle_ray_and_leaves_free_rays_at_one(floor: float) -> None:
    rig = RigConfig()
    seg = FakeSegmenter(rig)
    plain = SegmenterPerception(rig, seg, name="model", floor_threshold=0.8, column_step=1)
    plain.confidence_floor = 0.0
    lifted = SegmenterPerception(rig, seg, name="model", floor_threshold=0.8, column_step=1)
    lifted.confidence_floor = floor
    src = FrameSource(seg.h, seg.w)
    a, b = plain.observe(src, np.zeros(3)), lifted.observe(src, np.zeros(3))
    obstacle = a.rays.is_obstacle
    assert obstacle.any() and (~obstacle).any()
    np.testing.assert_allclose(b.weights[obstacle], floor + (1 - floor) * a.weights[obstacle], atol=1e-12)
    assert np.all(b.weights[~obstacle] == 1.0)
    assert np.all(b.weights[obstacle] >= floor)


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_a_weight_floor_outside_zero_to_one_is_refused(bad: float) -> None:
    rig = RigConfig()
    seg = FakeSegmenter(rig)
    p = SegmenterPerception(rig, seg, name="model", floor_threshold=0.8, column_step=1)
    p.confidence_floor = bad
    with pytest.raises(PerceptionInputError, match="confidence_floor"):
        p.observe(FrameSource(seg.h, seg.w), np.zeros(3))


@pytest.mark.parametrize("tau", [0.0, 1.0, -0.2, 1.5, float("nan")])
def test_threshold_outside_the_open_unit_interval_is_refused(tau: float) -> None:
    with pytest.raises(PerceptionInputError, match="floor_threshold"):
        SegmenterPerception(RigConfig(), FakeSegmenter(RigConfig()), name="model", floor_threshold=tau)


def test_threshold_without_confidence_weighting_still_thresholds() -> None:
    rig = RigConfig()
    seg = FakeSegmenter(rig)
    perception = SegmenterPerception(
        rig, seg, name="model", floor_threshold=0.8, confidence_weighting=False, column_step=1
    )
    obs = perception.observe(FrameSource(seg.h, seg.w), np.zeros(3))
    leg = (obs.rays.columns >= 302) & (obs.rays.columns <= 338)
    assert obs.weights is None and obs.rays.is_obstacle[leg].all()


def test_threshold_needs_a_segmenter_that_reports_its_confidence() -> None:
    class MaskOnly:
        def predict(self, rgb: np.ndarray) -> np.ndarray:
            return np.ones(rgb.shape[:2], np.uint8)

    with pytest.raises(PerceptionInputError, match=r"floor_threshold.*MaskOnly"):
        SegmenterPerception(RigConfig(), MaskOnly(), name="classic", floor_threshold=0.8)
    SegmenterPerception(RigConfig(), MaskOnly(), name="classic", floor_threshold=0.5)  # the argmax: fine


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_a_weight_floor_outside_zero_to_one_is_refused_at_construction(bad: float) -> None:
    with pytest.raises(PerceptionInputError, match="confidence_floor"):
        SegmenterPerception(RigConfig(), FakeSegmenter(RigConfig()), name="model", confidence_floor=bad)
    ok = SegmenterPerception(RigConfig(), FakeSegmenter(RigConfig()), name="model", confidence_floor=0.25)
    assert ok.confidence_floor == 0.25
