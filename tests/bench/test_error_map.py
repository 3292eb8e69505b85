"""1-pixel error (paper Eq. 10): closed form for one pixel, and the command's files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from floorline.bench.error_map import compute_error_map, error_curve, one_pixel_error
from floorline.cli import cli
from floorline.geometry.camera import PinholeCamera

CAM = PinholeCamera(64, 48, 40.0, 40.0, 31.5, 23.5)


def _level_camera_distance(u: float, v: float, h: float) -> float:
    """Eq. 4 by hand: a level camera at height h sees at (u, v) the floor Z = f h / (v − c_y) ahead."""
    z = CAM.fy * h / (v - CAM.cy)
    x = (u - CAM.cx) / CAM.fx * z
    return math.hypot(z, x)


def test_one_pixel_error_closed_form_level_camera():
    h = 0.4
    res = compute_error_map(CAM, h, 0.0)
    u, v = 40, 35
    d0 = _level_camera_distance(u, v, h)
    nbs = [(u + du, v + dv) for du in (-1, 0, 1) for dv in (-1, 0, 1) if (du, dv) != (0, 0)]
    expected = np.mean([abs(d0 - _level_camera_distance(a, b, h)) for a, b in nbs])
    assert res.distance[v, u] == pytest.approx(d0, rel=1e-12)
    assert res.error[v, u] == pytest.approx(expected, rel=1e-12)
    # at and above the principal row a level camera sees no floor
    assert np.isnan(res.distance[:24]).all() and np.isnan(res.error[:24]).all()
    # the first floor row averages only its five neighbours that see the floor
    u, v = 10, 24
    nbs = [(u + du, v + dv) for du in (-1, 0, 1) for dv in (0, 1) if (du, dv) != (0, 0)]
    expected = np.mean(
        [abs(_level_camera_distance(u, v, h) - _level_camera_distance(a, b, h)) for a, b in nbs]
    )
    assert res.error[v, u] == pytest.approx(expected, rel=1e-12)


def test_error_grows_with_distance_and_shrinks_with_height():
    low = compute_error_map(CAM, 0.3, math.radians(30))
    high = compute_error_map(CAM, 0.8, math.radians(30))
    c = np.array(low.curve)
    assert np.all(np.diff(c[:, 1]) > 0)  # farther floor, coarser pixels
    # at the same distance a higher camera sees the floor more steeply: a smaller error
    cl, ch = np.array(low.curve), np.array(high.curve)
    for dist in (1.0, 2.0, 3.0):
        assert np.interp(dist, ch[:, 0], ch[:, 1]) < np.interp(dist, cl[:, 0], cl[:, 1])


def test_edges_and_curve_bins():
    d = np.array([[np.nan, np.nan], [1.0, 1.2]])
    e = one_pixel_error(d)
    assert np.isnan(e[0]).all()
    assert e[1].tolist() == pytest.approx([0.2, 0.2])
    assert error_curve(d, e, bin_m=0.5) == [(1.25, pytest.approx(0.2))]


def test_command_writes_files_and_json(tmp_path):
    out = tmp_path / "em"
    r = CliRunner().invoke(cli, ["error-map", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    for name in ("error_map.png", "error_curve.png", "error_map.json"):
        assert (out / name).stat().st_size > 1000 or name.endswith(".json")
    assert data == json.loads((out / "error_map.json").read_text())
    assert data["height_m"] == 0.4 and data["tilt_deg"] == pytest.approx(40.0)
    # the paper's claim for h = 0.4 m, θ = 40°: under 5 cm within 4 m
    assert 0 < data["mean_error_m_within_4m"] < 0.05
    curve = np.array(data["curve"])
    assert curve.shape[1] == 2 and np.all(np.diff(curve[:, 0]) > 0)
    assert (out / "error_map.png").read_bytes()[:4] == b"\x89PNG"


def test_command_bad_input_exits_2(tmp_path):
    r = CliRunner().invoke(cli, ["error-map", "--out", str(tmp_path), "--height", "-1"])
    assert r.exit_code == 2 and "--height" in r.output
    r = CliRunner().invoke(cli, ["error-map", "--out", str(tmp_path), "--rig", str(tmp_path / "none.yaml")])
    assert r.exit_code == 2 and "none.yaml" in r.output
