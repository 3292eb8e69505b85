"""``floorline world generate`` and ``world show`` write files; bad input exits 2 with one line."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner
from PIL import Image

from floorline.cli import cli
from floorline.worlds.schema import load_world


def test_generate_and_show(tmp_path):
    r = CliRunner()
    out = tmp_path / "w" / "world.yaml"
    res = r.invoke(
        cli,
        [
            "world",
            "generate",
            "--style",
            "corridor",
            "--seed",
            "4",
            "--split",
            "test",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    w = load_world(out)
    assert summary["obstacles"] == len(w.obstacles) and summary["name"] == w.name == "corridor-test-4"
    png = tmp_path / "top.png"
    res = r.invoke(cli, ["world", "show", str(out), "--out", str(png)])
    assert res.exit_code == 0, res.output
    img = np.asarray(Image.open(png))
    assert img.shape[0] > 100 and img.shape[1] > 300 and img.std() > 10


def test_show_bad_world_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "world.yaml"
    bad.write_text(
        "name: x\nstart: [0, 0, 0]\ngoal: [1, 1]\nobstacles:\n  - {shape: blob, pose: [0, 0, 0]}\n"
    )
    res = CliRunner().invoke(cli, ["world", "show", str(bad), "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "obstacles[0].shape" in lines[0] and str(bad) in lines[0]
    assert not (tmp_path / "x.png").exists()
