"""``bench navigation``'s site protocol rows: ``zero-shot`` drives the unadapted model in the same run
as the adapted ``model``, and is refused outside the site protocol."""

from __future__ import annotations

import pytest

from floorline.bench import navigation as nav
from floorline.errors import InputError


def test_zero_shot_mode_needs_the_site_protocol() -> None:
    with pytest.raises(InputError, match="--protocol site"):
        nav.episode_specs(1, 0, ["zero-shot"], "default", 5.0, None)
    specs = nav.episode_specs(2, 0, ["model", "zero-shot"], "default", 5.0, None, protocol="site")
    assert [(s.mode, s.index) for s in specs] == [
        ("model", 0),
        ("zero-shot", 0),
        ("model", 1),
        ("zero-shot", 1),
    ]


def test_zero_shot_row_drives_the_bundled_model_without_adapting(monkeypatch) -> None:
    def no_adapt(spec, world):
        raise AssertionError("the zero-shot row must not adapt")

    monkeypatch.setattr(nav, "_adapt_for_site", no_adapt)
    monkeypatch.setattr(nav, "_PERCEPTION_CACHE", {})
    (spec,) = nav.episode_specs(1, 0, ["zero-shot"], "default", 1.0, None, protocol="site")
    row = nav.run_spec(spec)
    assert row["mode"] == "zero-shot" and row["protocol"] == "site" and "adapt" not in row
    assert row["frames"] > 0 and row["perception_ms"]["median"] is not None
    (((mode, model, mirror), perception),) = nav._PERCEPTION_CACHE.items()
    assert (mode, model, mirror) == ("model", "default", None) and perception.name == "model"
    from floorline.perception.modes import MODEL_MIRROR

    assert perception.segmenter.mirror is MODEL_MIRROR
    agg = nav.aggregate([row])["zero-shot"]
    assert agg["episodes"] == 1 and agg["false_cells"] == row["false_cells"] >= 0


def test_the_mirror_setting_reaches_the_model_modes_segmenter(monkeypatch) -> None:
    monkeypatch.setattr(nav, "_PERCEPTION_CACHE", {})
    for mirror in (True, False):
        (spec,) = nav.episode_specs(1, 0, ["model"], "default", 0.2, None, mirror=mirror)
        assert spec.mirror is mirror
        nav.run_spec(spec)
        assert nav._PERCEPTION_CACHE[("model", "default", mirror)].segmenter.mirror is mirror


def test_the_default_styles_are_the_benchmarks_four() -> None:
    """Issue 10 item 8's benchmark takes office, home, corridor and field in turn; the command line's
    default is the same list (round 28's run left field out by the old default)."""
    from click.testing import CliRunner

    from floorline.cli import cli

    specs = nav.episode_specs(8, 0, ["blind"], None, 1.0, None)
    assert [s.style for s in specs] == ["office", "home", "corridor", "field"] * 2
    res = CliRunner().invoke(cli, ["bench", "navigation", "--episodes", "1", "--modes", "blind", "--max-time",
                                   "1", "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    import json

    assert json.loads(res.stdout.strip().splitlines()[-1])["styles"] == list(nav.STYLES)
