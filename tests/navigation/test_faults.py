"""Fault models (issue 12 item 1) against closed forms, binomial counts and brute-force oracles."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from floorline.errors import InputError
from floorline.navigation.faults import (
    EVENT_KINDS,
    CameraFaults,
    CommandFaults,
    DelayBuffer,
    FaultInjector,
    FaultSpec,
    LatencyFaults,
    LidarFaults,
    OdometryFaults,
    apply_jpeg,
    apply_motion_blur,
    load_fault_spec,
    motion_blur_kernel,
    preset_names,
)

PRESETS = ["none", "camera", "lidar", "odometry", "latency", "actuation", "all"]


def _image(seed: int = 0, h: int = 60, w: int = 80) -> np.ndarray:
    """A smooth image with edges (JPEG and blur act on it visibly), uint8 RGB."""
    yy, xx = np.mgrid[0:h, 0:w]
    rng = np.random.default_rng(seed)
    img = np.stack([(xx * 3) % 256, (yy * 4) % 256, ((xx // 8 + yy // 8) % 2) * 200], axis=-1)
    return np.clip(img + rng.integers(0, 20, img.shape), 0, 255).astype(np.uint8)


def _binomial_ok(k: int, n: int, p: float, z: float = 5.0) -> bool:
    return abs(k - n * p) <= z * math.sqrt(n * p * (1 - p)) + 1


def _var_in_chi2(sample: np.ndarray, var: float, alpha: float = 1e-4) -> bool:
    """The sample variance (about the known mean 0) is consistent with ``var`` at level ``alpha``."""
    n = sample.size
    s = float(np.sum(sample**2))
    lo, hi = stats.chi2.ppf(alpha / 2, n), stats.chi2.ppf(1 - alpha / 2, n)
    return lo <= s / var <= hi


# ----------------------------------------------------------------------------------------------
# presets and loading
# ----------------------------------------------------------------------------------------------
def test_presets_ship_and_load() -> None:
    assert sorted(preset_names()) == sorted(PRESETS)
    for name in PRESETS:
        spec = load_fault_spec(name)
        assert spec.name == name
        assert spec.active == (name != "none")
    assert replace(load_fault_spec("none"), description="") == FaultSpec()
    # The single-family presets each switch on their family only; `all` is their union.
    families = {
        "camera": "camera",
        "lidar": "lidar",
        "odometry": "odometry",
        "latency": "latency",
        "actuation": "command",
    }
    every = load_fault_spec("all")
    for preset, section in families.items():
        spec = load_fault_spec(preset)
        assert [s for s in families.values() if getattr(spec, s).active] == [section]
        assert getattr(every, section) == getattr(spec, section)


def test_preset_values_are_the_issues() -> None:
    o = load_fault_spec("odometry").odometry
    assert o.translation_std_m_per_sqrt_m == pytest.approx(0.015)
    assert o.heading_std_rad_per_sqrt_m == pytest.approx(math.radians(0.5))  # YAML in degrees
    assert o.correction_period_s > 0
    lat = load_fault_spec("latency").latency
    assert (lat.latency_s, lat.latency_s + lat.jitter_s) == pytest.approx((0.1, 0.2))


def _write(tmp_path: Path, text: str | bytes, name: str = "f.yaml") -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("camera: {drop_prob: -0.1}", "camera.drop_prob"),
        ("camera: {drop_prob: 1.5}", "camera.drop_prob"),
        ("camera: {drop_prob: .nan}", "camera.drop_prob"),
        ("camera: {blur_px: .inf}", "camera.blur_px"),
        ("camera: {drop_prob: yes}", "camera.drop_prob"),
        ("camera: {drop_prob: '0.1'}", "camera.drop_prob"),
        ("camera: {jpeg_quality: 0}", "camera.jpeg_quality"),
        ("camera: {jpeg_quality: 30.5}", "camera.jpeg_quality"),
        ("camera: {overexposure_gain: 0.5}", "camera.overexposure_gain"),
        ("camera: {drop_probability: 0.1}", "camera.drop_probability"),
        ("lidar: {nan_prob: 0.6, inf_prob: 0.3, drop_prob: 0.2}", "lidar.drop_prob"),
        ("lidar: {burst_min_beams: 10, burst_max_beams: 3}", "lidar.burst_max_beams"),
        ("lidar: {burst_kind: zero}", "lidar.burst_kind"),
        ("odometry: {heading_std_deg_per_sqrt_m: -0.5}", "odometry.heading_std_deg_per_sqrt_m"),
        ("odometry: {heading_std_rad_per_sqrt_m: 0.01}", "odometry.heading_std_rad_per_sqrt_m"),
        ("latency: {latency_s: -0.1}", "latency.latency_s"),
        ("command: {slip_fraction_min: 0.9, slip_fraction_max: 0.5}", "command.slip_fraction_max"),
        ("command: {slip_rate_hz: 1.0, slip_duration_s: 0}", "command.slip_duration_s"),
        ("camera: [1, 2]", "camera"),
        ("camera:", "camera"),
        ("cameras: {drop_prob: 0.1}", "cameras"),
        ("name: 3", "name"),
    ],
)
def test_bad_spec_names_file_and_field(tmp_path: Path, text: str, field: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_fault_spec(str(p))
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(p) in msg and field in msg


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("", "empty"),
        ("# only a comment\n", "empty"),
        ("[1, 2]", "mapping"),
        ("camera: {drop_prob: 0.1\nlidar: [", "not valid YAML"),
        (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "UTF-8"),
    ],
)
def test_bad_files_one_line(tmp_path: Path, content: str | bytes, needle: str) -> None:
    p = _write(tmp_path, content)
    with pytest.raises(InputError) as exc:
        load_fault_spec(p)
    assert needle in str(exc.value) and str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="neither a fault preset"):
        load_fault_spec("camra")
    with pytest.raises(InputError, match="directory"):
        load_fault_spec(tmp_path)
    with pytest.raises(InputError, match="empty"):
        load_fault_spec("")


def test_spec_file_loads_with_units(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        "description: mine\nodometry: {heading_std_deg_per_turn: 2.0, correction_residual_deg: 3}\n"
        "camera: {jpeg_prob: 1, jpeg_quality: 10}\n",
    )
    spec = load_fault_spec(p)
    assert spec.name == str(p) and spec.description == "mine"
    # 2° after a full turn: σ_r·√(2π) = 2°.
    assert spec.odometry.heading_std_rad_per_sqrt_rad * math.sqrt(2 * math.pi) == pytest.approx(
        math.radians(2)
    )
    assert spec.odometry.correction_residual_rad == pytest.approx(math.radians(3))
    assert spec.camera.jpeg_quality == 10 and spec.lidar == LidarFaults()


def test_programmatic_specs_are_validated() -> None:
    with pytest.raises(InputError, match=r"camera\.drop_prob"):
        CameraFaults(drop_prob=-0.1)
    with pytest.raises(InputError, match=r"odometry\.translation_std_m_per_sqrt_m"):
        OdometryFaults(translation_std_m_per_sqrt_m=float("nan"))
    with pytest.raises(InputError, match=r"lidar\.drop_prob"):
        LidarFaults(nan_prob=0.5, drop_prob=0.6)


_prob = st.floats(0.0, 1.0)
_nonneg = st.floats(0.0, 10.0)


@settings(max_examples=60, deadline=None)
@given(
    cam=st.builds(CameraFaults, drop_prob=_prob, blur_px=_nonneg, jpeg_quality=st.integers(1, 100)),
    odo=st.builds(
        OdometryFaults,
        translation_std_m_per_sqrt_m=_nonneg,
        heading_std_rad_per_sqrt_m=_nonneg,
        heading_std_rad_per_sqrt_rad=_nonneg,
        correction_residual_rad=_nonneg,
    ),
    lat=st.builds(LatencyFaults, latency_s=_nonneg, jitter_s=_nonneg),
)
def test_to_dict_round_trip(cam: CameraFaults, odo: OdometryFaults, lat: LatencyFaults) -> None:
    spec = FaultSpec(camera=cam, odometry=odo, latency=lat, name="x")
    back = FaultSpec.from_dict(spec.to_dict())
    assert back.camera == spec.camera and back.latency == spec.latency and back.name == "x"
    for name in ("heading_std_rad_per_sqrt_m", "heading_std_rad_per_sqrt_rad", "correction_residual_rad"):
        assert getattr(back.odometry, name) == pytest.approx(getattr(odo, name), rel=1e-12, abs=1e-300)


# ----------------------------------------------------------------------------------------------
# identity and determinism
# ----------------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32),
    ranges=st.lists(st.floats(0.0, 20.0) | st.just(math.inf), min_size=1, max_size=50),
    poses=st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-3.1, 3.1)), min_size=1, max_size=10
    ),
    cmd=st.tuples(st.floats(-1, 1), st.floats(-2, 2)),
)
def test_none_is_identity(
    seed: int, ranges: list[float], poses: list[tuple[float, float, float]], cmd: tuple[float, float]
) -> None:
    inj = FaultInjector(load_fault_spec("none"), seed)
    img = _image(seed % 7)
    r = np.array(ranges, np.float32)
    for i, pose in enumerate(poses):
        t = 0.1 * i
        assert inj.camera(img, t, *cmd) is img
        assert inj.scan(r, t) is r
        p = np.array(pose)
        assert np.array_equal(inj.odometry_pose(p, t), p)
        assert inj.delay(("frame", i), t) == ("frame", i)
        assert inj.command(*cmd, t) == cmd
    assert inj.events == [] and not any(inj.event_counts().values())


def _run(spec: FaultSpec, seed: int, steps: int = 60) -> tuple[list, list[str]]:
    inj = FaultInjector(spec, seed)
    out: list = []
    img = _image(1)
    ranges = np.linspace(0.5, 6.0, 200).astype(np.float32)
    for i in range(steps):
        t = 0.1 * i
        pose = np.array([0.05 * i, 0.01 * i, 0.02 * i])
        frame = inj.camera(img, t, 0.4, 0.5)
        out.append(None if frame is None else frame.tobytes())
        out.append(inj.scan(ranges, t).tobytes())
        out.append(inj.odometry_pose(pose, t).tobytes())
        out.append(inj.delay(i, t, stream="camera"))
        out.append(inj.command(0.4, 0.5, t))
    return out, [f"{e.t}:{e.kind}:{e.count}" for e in inj.events]


def test_deterministic_per_seed() -> None:
    spec = load_fault_spec("all")
    a, ea = _run(spec, 7)
    b, eb = _run(spec, 7)
    c, _ = _run(spec, 8)
    assert a == b and ea == eb
    assert a != c
    assert {e.split(":")[1] for e in ea} <= set(EVENT_KINDS)


def test_families_draw_from_their_own_streams() -> None:
    # The camera faults of seed s are the same with the `camera` preset as with `all`.
    _, e_cam = _run(load_fault_spec("camera"), 3)
    _, e_all = _run(load_fault_spec("all"), 3)
    assert [e for e in e_all if e.split(":")[1].startswith("camera")] == e_cam


def test_bad_seed_and_time() -> None:
    with pytest.raises(InputError, match="seed"):
        FaultInjector(FaultSpec(), -1)
    inj = FaultInjector(load_fault_spec("all"), 0)
    inj.command(0.1, 0.0, 1.0)
    with pytest.raises(ValueError, match="backwards"):
        inj.command(0.1, 0.0, 0.5)
    with pytest.raises(ValueError, match="finite"):
        inj.scan(np.ones(10, np.float32), float("nan"))


# ----------------------------------------------------------------------------------------------
# camera
# ----------------------------------------------------------------------------------------------
def test_camera_fault_rates_match_probabilities() -> None:
    spec = FaultSpec(
        camera=CameraFaults(drop_prob=0.1, black_prob=0.05, overexposed_prob=0.2, overexposure_gain=2.0)
    )
    inj = FaultInjector(spec, 11)
    img = _image(2, 8, 8)
    n = 4000
    drops = blacks = overs = 0
    for i in range(n):
        out = inj.camera(img, i * 0.1)
        if out is None:
            drops += 1
        elif not out.any():
            blacks += 1
        elif not np.array_equal(out, img):
            overs += 1
            assert np.array_equal(out, np.clip(img.astype(np.float32) * 2.0, 0, 255).astype(np.uint8))
    kept = n - drops
    assert _binomial_ok(drops, n, 0.1)
    assert _binomial_ok(blacks, kept, 0.05)
    assert _binomial_ok(overs, kept - blacks, 0.2)
    counts = inj.event_counts()
    assert (counts["camera_drop"], counts["camera_black"], counts["camera_overexposed"]) == (
        drops,
        blacks,
        overs,
    )


def test_jpeg_low_quality_changes_image_keeps_shape() -> None:
    img = _image(3)
    low = apply_jpeg(img, 5)
    high = apply_jpeg(img, 100)
    assert low.shape == img.shape and low.dtype == np.uint8
    err_low = np.abs(low.astype(int) - img).mean()
    err_high = np.abs(high.astype(int) - img).mean()
    assert err_low > 5.0 and err_low > 2 * err_high
    smooth = np.repeat(np.linspace(0, 255, 80, dtype=np.uint8)[None, :], 60, axis=0)
    assert np.abs(apply_jpeg(smooth, 100).astype(int) - smooth).max() <= 2
    # Channels stay in place: a pure red image stays red.
    red = np.zeros((32, 32, 3), np.uint8)
    red[..., 0] = 200
    out = apply_jpeg(red, 20).astype(int)
    assert out[..., 0].mean() > 150 and out[..., 2].mean() < 30
    grey = apply_jpeg(img[..., 0].copy(), 10)
    assert grey.shape == img.shape[:2]
    inj = FaultInjector(FaultSpec(camera=CameraFaults(jpeg_prob=1.0, jpeg_quality=5)), 0)
    assert np.array_equal(inj.camera(img, 0.0), low)


@pytest.mark.parametrize("length", [1.0, 2.5, 7.0, 15.3])
@pytest.mark.parametrize("angle", [0.0, math.pi / 2, 0.6, -2.0])
def test_blur_kernel_moments(length: float, angle: float) -> None:
    k = motion_blur_kernel(length, angle).astype(np.float64)
    assert k.sum() == pytest.approx(1.0, abs=1e-6)
    r = k.shape[0] // 2
    yy, xx = np.mgrid[0 : k.shape[0], 0 : k.shape[1]] - r
    assert (k * xx).sum() == pytest.approx(0.0, abs=1e-5) and (k * yy).sum() == pytest.approx(0.0, abs=1e-5)
    along = xx * math.cos(angle) + yy * math.sin(angle)
    across = -xx * math.sin(angle) + yy * math.cos(angle)
    # Uniform motion over the segment (L²/12) convolved with the bilinear hat (1/6 per axis).
    assert (k * along**2).sum() == pytest.approx(length**2 / 12 + 1 / 6, abs=0.03)
    assert (k * across**2).sum() <= 1 / 6 + 0.03


def test_blur_of_a_point_is_the_kernel_and_scales_with_speed() -> None:
    spec = FaultSpec(camera=CameraFaults(blur_px_per_rad_s=8.0, blur_px_per_m_s=4.0, blur_max_px=20.0))
    inj = FaultInjector(spec, 0)
    assert inj.blur_length(0.0, 0.0)[0] == 0.0
    assert inj.blur_length(0.0, 1.0) == pytest.approx((8.0, 0.0))
    assert inj.blur_length(0.5, 0.0) == pytest.approx((2.0, math.pi / 2))
    assert inj.blur_length(10.0, 10.0)[0] == 20.0  # capped
    img = np.zeros((41, 41), np.uint8)
    img[20, 20] = 255
    out = apply_motion_blur(img, 9.0, 0.0).astype(np.float64)
    assert out[20].sum() == pytest.approx(255, abs=6) and out[:19].sum() == 0 and out[22:].sum() == 0
    xs = np.nonzero(out[20])[0]
    assert xs.min() >= 20 - 6 and xs.max() <= 20 + 6 and xs.size >= 9
    flat = np.full((30, 30, 3), 77, np.uint8)
    assert np.array_equal(apply_motion_blur(flat, 6.0, 0.3), flat)
    # Standing still: no blur (the fixed length is 0), so the frame is returned as is.
    img3 = _image(4)
    assert inj.camera(img3, 0.0, 0.0, 0.0) is img3
    assert not np.array_equal(inj.camera(img3, 0.1, 0.0, 1.0), img3)


# ----------------------------------------------------------------------------------------------
# lidar
# ----------------------------------------------------------------------------------------------
def test_beam_fractions_match_probabilities() -> None:
    lf = LidarFaults(nan_prob=0.02, inf_prob=0.05, drop_prob=0.1, drop_value=0.0)
    inj = FaultInjector(FaultSpec(lidar=lf), 5)
    ranges = np.linspace(0.5, 7.5, 1081).astype(np.float32)
    before = ranges.copy()
    n_scans = 100
    nan = inf = drop = 0
    for i in range(n_scans):
        out = inj.scan(ranges, 0.1 * i)
        assert out.dtype == np.float32 and out.shape == ranges.shape
        nan += int(np.isnan(out).sum())
        inf += int(np.isinf(out).sum())
        drop += int((out == 0.0).sum())
        kept = np.isfinite(out) & (out != 0.0)
        assert np.array_equal(out[kept], ranges[kept])
    assert np.array_equal(ranges, before)  # the input is not modified
    n = n_scans * ranges.size
    assert _binomial_ok(nan, n, 0.02) and _binomial_ok(inf, n, 0.05) and _binomial_ok(drop, n, 0.1)
    c = inj.event_counts()
    assert (c["lidar_nan"], c["lidar_inf"], c["lidar_drop"]) == (nan, inf, drop)


@pytest.mark.parametrize("kind", ["nan", "inf", "drop"])
def test_bursts_are_adjacent_runs(kind: str) -> None:
    lf = LidarFaults(burst_prob=0.3, burst_min_beams=4, burst_max_beams=12, burst_kind=kind, drop_value=0.0)
    inj = FaultInjector(FaultSpec(lidar=lf), 9)
    ranges = np.full(360, 3.0, np.float64)
    n_scans = 1000
    bursts = 0
    for i in range(n_scans):
        out = inj.scan(ranges, float(i))
        hit = np.nonzero(out != 3.0)[0]
        if hit.size:
            bursts += 1
            assert 4 <= hit.size <= 12 and hit[-1] - hit[0] == hit.size - 1  # one contiguous run
            v = out[hit]
            assert {"nan": np.isnan(v).all(), "inf": np.isposinf(v).all(), "drop": (v == 0).all()}[kind]
    assert _binomial_ok(bursts, n_scans, 0.3)
    assert inj.event_counts()["lidar_burst"] == sum(e.count for e in inj.events)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 1000),
    n=st.integers(1, 40),
    probs=st.tuples(_prob, _prob, _prob).filter(lambda p: sum(p) <= 1),
    burst=_prob,
)
def test_scan_only_ever_writes_fault_values(
    seed: int, n: int, probs: tuple[float, float, float], burst: float
) -> None:
    lf = LidarFaults(
        nan_prob=probs[0],
        inf_prob=probs[1],
        drop_prob=probs[2],
        drop_value=0.01,
        burst_prob=burst,
        burst_min_beams=1,
        burst_max_beams=60,
    )
    inj = FaultInjector(FaultSpec(lidar=lf), seed)
    r = np.random.default_rng(seed).uniform(0.1, 8.0, n).astype(np.float32)
    out = inj.scan(r, 0.0)
    changed = out != r
    v = out[changed]
    assert out.shape == r.shape and (np.isnan(v) | np.isposinf(v) | (v == np.float32(0.01))).all()


# ----------------------------------------------------------------------------------------------
# odometry
# ----------------------------------------------------------------------------------------------
def _straight_errors(
    spec: FaultSpec, seeds: range, distance: float, steps: int, yaw: float = 0.0
) -> np.ndarray:
    """(seeds, 3) believed − true pose in the (along, cross, heading) frame after a straight run."""
    d = np.array([math.cos(yaw), math.sin(yaw)])
    out = []
    for seed in seeds:
        inj = FaultInjector(spec, seed)
        start = np.array([1.0, -2.0, yaw])
        for i in range(steps + 1):
            p = start.copy()
            p[:2] += d * distance * i / steps
            b = inj.odometry_pose(p, 0.1 * i)
        e = b - p
        out.append(
            [
                e[0] * d[0] + e[1] * d[1],
                -e[0] * d[1] + e[1] * d[0],
                (e[2] + math.pi) % (2 * math.pi) - math.pi,
            ]
        )
    return np.array(out)


@pytest.mark.parametrize("steps", [20, 80])
def test_drift_random_walk_closed_form(steps: int) -> None:
    sig_t, sig_h = 0.015, math.radians(0.5)
    spec = FaultSpec(
        odometry=OdometryFaults(translation_std_m_per_sqrt_m=sig_t, heading_std_rad_per_sqrt_m=sig_h)
    )
    D = 10.0
    e = _straight_errors(spec, range(1500), D, steps, yaw=0.7)
    ds = D / steps
    var_along = sig_t**2 * D
    # Cross-track: the translation walk plus the heading walk integrated over the run, step i's
    # heading noise moving the remaining N − i steps: Σ j² ds³ σ_h² → σ_h² D³/3.
    var_cross = sig_t**2 * D + sig_h**2 * ds**3 * (steps - 1) * steps * (2 * steps - 1) / 6
    var_heading = sig_h**2 * D
    assert _var_in_chi2(e[:, 0], var_along)
    assert _var_in_chi2(e[:, 1], var_cross)
    assert _var_in_chi2(e[:, 2], var_heading)
    # The issue's figure: the endpoint error is 1–2 % of the distance travelled.
    assert 0.01 <= math.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)) / D <= 0.02


def test_drift_biases_grow_with_distance() -> None:
    spec = FaultSpec(
        odometry=OdometryFaults(scale_bias_std=0.01, heading_bias_std_rad_per_m=math.radians(0.5))
    )
    for seed in range(5):
        inj = FaultInjector(spec, seed)
        for i in range(51):
            b = inj.odometry_pose(np.array([0.2 * i, 0.0, 0.0]), 0.1 * i)
        # 10 m: along-track ε·D (to second order in the heading), heading κ·D exactly.
        assert b[2] == pytest.approx(inj.heading_bias * 10.0, rel=1e-9, abs=1e-12)
        assert b[0] - 10.0 == pytest.approx(
            inj.scale_bias * 10.0, abs=10 * (inj.heading_bias * 10) ** 2 + 1e-9
        )
    eps = np.array([FaultInjector(spec, s).scale_bias for s in range(2000)])
    assert _var_in_chi2(eps, 0.01**2)


def test_turning_in_place_heading_walk() -> None:
    spec = FaultSpec(
        odometry=OdometryFaults(
            heading_std_rad_per_sqrt_rad=math.radians(1.0) / math.sqrt(2 * math.pi),
            translation_std_m_per_sqrt_m=0.05,
        )
    )
    errs = []
    for seed in range(1500):
        inj = FaultInjector(spec, seed)
        for i in range(33):  # one full turn in 32 steps
            p = np.array([2.0, 3.0, (2 * math.pi * i / 32 + math.pi) % (2 * math.pi) - math.pi])
            b = inj.odometry_pose(p, 0.05 * i)
        assert b[:2] == pytest.approx(p[:2], abs=1e-12)  # no distance, no translation noise
        errs.append((b[2] - p[2] + math.pi) % (2 * math.pi) - math.pi)
    assert _var_in_chi2(np.array(errs), math.radians(1.0) ** 2)


def test_standing_still_does_not_drift() -> None:
    spec = load_fault_spec("odometry")
    inj = FaultInjector(replace(spec, odometry=replace(spec.odometry, correction_period_s=0.0)), 0)
    p = np.array([1.0, 2.0, 0.3])
    for i in range(100):
        assert np.array_equal(inj.odometry_pose(p, 0.1 * i), p)


def test_correction_bounds_the_error() -> None:
    sig_t, sig_h, res_m, res_r = 0.015, math.radians(0.5), 0.05, math.radians(1.0)
    odo = OdometryFaults(
        translation_std_m_per_sqrt_m=sig_t,
        heading_std_rad_per_sqrt_m=sig_h,
        correction_period_s=10.0,
        correction_residual_m=res_m,
        correction_residual_rad=res_r,
    )
    v, dt, T = 0.5, 0.25, 10.0
    n_per = round(T / dt)
    d = v * T  # 5 m between corrections
    steps = 6 * n_per  # 30 m, 6 corrections
    before: dict[int, list[float]] = {2: [], 5: []}  # cross-track error just before the k-th correction
    after, final_free = [], []
    for seed in range(500):
        inj = FaultInjector(FaultSpec(odometry=odo), seed)
        free = FaultInjector(FaultSpec(odometry=replace(odo, correction_period_s=0.0)), seed)
        for i in range(steps + 1):
            p = np.array([v * dt * i, 0.0, 0.0])
            t = dt * i
            b = inj.odometry_pose(p, t)
            bf = free.odometry_pose(p, t)
            k, r = divmod(i, n_per)
            if r == n_per - 1 and k + 1 in before:
                before[k + 1].append(b[1] - p[1])
            if i == 3 * n_per:
                after.append(b - p)
        final_free.append(bf[1] - p[1])
        assert inj.event_counts()["odometry_correction"] == 6
    after_a = np.array(after)
    assert _var_in_chi2(after_a[:, 0], res_m**2) and _var_in_chi2(after_a[:, 2], res_r**2)
    # Just before a correction: the residual, its heading error times the distance, and the drift
    # of one period (distance d − one step, since the fix lands on the step that reaches d).
    dd = d - v * dt
    var_before = res_m**2 + res_r**2 * dd**2 + sig_t**2 * dd + sig_h**2 * dd**3 / 3
    for k in before:
        assert _var_in_chi2(np.array(before[k]), var_before, alpha=1e-3)
    # Without corrections the same 30 m drift much further.
    assert np.std(final_free) > 3 * math.sqrt(var_before)


# ----------------------------------------------------------------------------------------------
# latency
# ----------------------------------------------------------------------------------------------
def test_delay_returns_the_frame_latency_old() -> None:
    inj = FaultInjector(FaultSpec(latency=LatencyFaults(latency_s=0.15)), 0)
    rate = 30.0
    for k in range(100):
        t = k / rate
        out = inj.delay_stamped(k, t, stream="camera")
        # Frame j is ≥ 0.15 s old at t when j ≤ k − 4.5: the newest is k − 5 (150 ms → 4.5 frames).
        if k < 5:
            assert out is None
        else:
            stamp, item = out  # type: ignore[misc]
            assert item == k - 5 and stamp == pytest.approx((k - 5) / rate)
            assert t - stamp >= 0.15


@settings(max_examples=80, deadline=None)
@given(
    gaps=st.lists(st.floats(0.001, 0.3), min_size=1, max_size=60),
    latency=st.floats(0.0, 0.5),
)
def test_delay_matches_brute_force(gaps: list[float], latency: float) -> None:
    inj = FaultInjector(FaultSpec(latency=LatencyFaults(latency_s=latency)), 0)
    times = np.cumsum(gaps).tolist()
    last = -1
    for k, t in enumerate(times):
        out = inj.delay_stamped(k, t)
        ready = [j for j in range(k + 1) if times[j] + latency <= t + 1e-9]
        newest = max(ready) if ready else -1
        if newest > last:
            assert out == (times[newest], newest)
            last = newest
        else:
            assert out is None


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), gaps=st.lists(st.floats(0.01, 0.2), min_size=5, max_size=60))
def test_delay_with_jitter_bounds_age(seed: int, gaps: list[float]) -> None:
    inj = FaultInjector(load_fault_spec("latency"), seed)  # 100–200 ms
    times = np.cumsum(gaps)
    last = -1
    for k, t in enumerate(times):
        out = inj.delay_stamped(k, float(t))
        if out is not None:
            stamp, j = out
            assert j > last  # in order, each at most once
            assert stamp == times[j]
            age = t - stamp
            assert age >= 0.1 - 1e-9
            # Not older than the worst latency plus the gap to the next frame (it was not ready yet).
            assert j == k or age <= 0.2 + (times[j + 1] - times[j]) + 1e-9
            last = j


def test_delay_streams_are_separate_and_skips_are_logged() -> None:
    inj = FaultInjector(FaultSpec(latency=LatencyFaults(latency_s=0.1)), 0)
    assert inj.delay("a0", 0.0, stream="a") is None
    assert inj.delay("b0", 0.05, stream="b") is None
    assert inj.delay("a1", 0.2, stream="a") == "a0"
    assert inj.delay("b1", 0.3, stream="b") == "b0"
    # Called rarely, the buffer hands out the newest ready item and drops the older ones.
    for i in range(10):
        inj.delay(i, 1.0 + 0.01 * i, stream="c")
    assert inj.delay(99, 2.0, stream="c") == 9
    assert inj.event_counts()["latency_skipped"] == 9
    buf: DelayBuffer[str] = DelayBuffer()
    buf.push("x", 0.0, 0.5)
    buf.push("y", 0.1, 0.2)  # cannot overtake x
    assert buf.pop(0.3) is None and buf.pop(0.5) == (0.1, "y") and buf.skipped == 1


# ----------------------------------------------------------------------------------------------
# actuation
# ----------------------------------------------------------------------------------------------
def test_command_noise_statistics() -> None:
    cm = CommandFaults(v_noise_std_mps=0.01, v_noise_frac=0.05, w_noise_std_rps=0.02)
    inj = FaultInjector(FaultSpec(command=cm), 4)
    out = np.array([inj.command(0.4, -0.8, 0.02 * i) for i in range(5000)])
    assert _var_in_chi2(out[:, 0] - 0.4, 0.01**2 + (0.05 * 0.4) ** 2)
    assert _var_in_chi2(out[:, 1] + 0.8, 0.02**2)
    assert inj.event_counts()["wheel_slip"] == 0


def test_wheel_slip_fraction_of_time() -> None:
    cm = CommandFaults(slip_rate_hz=0.5, slip_duration_s=0.5, slip_fraction_min=0.3, slip_fraction_max=0.8)
    inj = FaultInjector(FaultSpec(command=cm), 2)
    dt, n = 0.02, 100_000
    ratios = np.array([inj.command(0.5, 1.0, dt * i)[0] / 0.5 for i in range(n)])
    slipping = ratios < 1.0
    assert ((ratios[slipping] >= 0.3) & (ratios[slipping] <= 0.8)).all()
    # Alternating renewal process: off ~ Exp(rate) (+ half a step), on = duration.
    off = 1 / cm.slip_rate_hz + dt / 2
    expected = cm.slip_duration_s / (off + cm.slip_duration_s)
    assert slipping.mean() == pytest.approx(expected, rel=0.12)
    # A slip starts where slipping begins or its fraction changes (back-to-back slips).
    starts = int(np.sum(slipping[1:] & (ratios[1:] != ratios[:-1])) + slipping[0])
    assert starts == inj.event_counts()["wheel_slip"]
    # v and ω slip together: the executed ω over the commanded one is the same fraction.
    inj2 = FaultInjector(FaultSpec(command=cm), 2)
    for i in range(2000):
        v, w = inj2.command(0.5, 1.0, dt * i)
        assert w / 1.0 == pytest.approx(v / 0.5)
