"""``floorline collect`` / ``label`` / ``dataset report`` end to end through the CLI."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from floorline.cli import cli
from floorline.dataset import Dataset
from floorline.labeling import LabelConfig, boundary_rows, weak_label
from floorline.rig import RigConfig
from floorline.worlds.schema import save_world, world_from_dict


@pytest.fixture
def world_file(tmp_path):
    w = world_from_dict(
        {
            "name": "tiny",
            "walls": {
                "height": 1.0,
                "thickness": 0.1,
                "texture": "plaster",
                "segments": [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]],
            },
            "floor": {"texture": "wood", "tile_m": 1.0},
            "obstacles": [
                {"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [2.6, 1.6, 20], "color": [0.7, 0.2, 0.2]}
            ],
            "lighting": {
                "direction": [1, 0.5, 2],
                "ambient": 0.6,
                "diffuse": 0.5,
                "specular": 0.1,
                "shadows": False,
            },
            "start": [1.0, 1.0, 0],
            "goal": [3.5, 2.5],
        }
    )
    return save_world(w, tmp_path / "tiny.yaml")


@pytest.fixture
def rig_file(tmp_path):
    base = RigConfig()
    m = base.camera.model().scaled(160, 120)
    rig = RigConfig(camera=replace(base.camera, width=160, height=120, fx=m.fx, fy=m.fy, cx=m.cx, cy=m.cy))
    p = tmp_path / "rig.yaml"
    rig.save(p)
    return p


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_collect_label_report(tmp_path, world_file, rig_file):
    out = tmp_path / "ds"
    r = run(
        "collect", world_file, "--frames-per-world", 2, "--out", out, "--rig", rig_file, "--seed", 3, "--json"
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["frames"] == 2 and summary["written"] == 2
    ds = Dataset.open(out)
    assert len(ds) == 2 and ds.rig.camera.width == 160
    assert ds.meta["world_sources"] == [str(world_file)]

    # Report: fields present and consistent with a direct computation from the stored masks.
    r = run("dataset", "report", out, "--out", tmp_path / "rep", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout.strip().splitlines()[-1])
    assert rep["frames"] == 2
    for key in ("label_miou", "label_iou", "boundary_px", "ignored_fraction"):
        assert key in rep
    assert set(rep["label_iou"]) == {"drivable", "non_drivable"}
    assert {"median", "p95", "within_2px", "within_5px"} <= set(rep["boundary_px"])
    labels = [ds.label(i) for i in range(2)]
    gts = [ds.gt(i) for i in range(2)]
    ign = sum(int((lab == 255).sum()) for lab in labels) / sum(lab.size for lab in labels)
    assert rep["ignored_fraction"] == pytest.approx(ign)
    keep = [(lab != 255) for lab in labels]
    inter = sum(int(((lab == 1) & (g == 1) & k).sum()) for lab, g, k in zip(labels, gts, keep))
    union = sum(int((((lab == 1) | (g == 1)) & k).sum()) for lab, g, k in zip(labels, gts, keep))
    assert rep["label_iou"]["drivable"] == pytest.approx(inter / union)
    errs = np.concatenate([np.abs(boundary_rows(lab) - boundary_rows(g)) for lab, g in zip(labels, gts)])
    assert rep["boundary_px"]["median"] == pytest.approx(float(np.nanmedian(errs)))
    assert json.loads((tmp_path / "rep" / "report.json").read_text())["frames"] == 2
    from PIL import Image

    with Image.open(tmp_path / "rep" / "contact_sheet.png") as sheet:
        assert sheet.width > 3 * 100 and sheet.height > 2 * 60

    # Relabel with the other projection: labels change to exactly that variant, meta records it.
    r = run("label", out, "--project-at", "lidar-height", "--max-gap", 2)
    assert r.exit_code == 0, r.output
    ds = Dataset.open(out)
    cfg = LabelConfig(project_at="lidar-height", max_gap=2)
    for f in ds.frames:
        np.testing.assert_array_equal(ds.label(f.id), weak_label(ds.scan(f.id), ds.rig, cfg))
    assert ds.meta["label"]["project_at"] == "lidar-height" and ds.meta["label"]["max_gap"] == 2


def test_collect_generated(tmp_path):
    pytest.importorskip("floorline.worlds.generator")
    base = RigConfig()
    m = base.camera.model().scaled(160, 120)
    rig = RigConfig(camera=replace(base.camera, width=160, height=120, fx=m.fx, fy=m.fy, cx=m.cx, cy=m.cy))
    rig.save(tmp_path / "rig.yaml")
    out = tmp_path / "gen"
    r = run("collect", "--generate", 1, "--style", "corridor", "--seed", 4, "--frames-per-world", 1, "--out", out,
            "--rig", tmp_path / "rig.yaml", "--split", "test")  # fmt: skip
    assert r.exit_code == 0, r.output
    ds = Dataset.open(out)
    assert len(ds) == 1 and ds.frames[0].split == "test"
    assert (out / "worlds" / f"{ds.frames[0].world}.yaml").is_file()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["collect", "--out", "{tmp}/x"], "WORLD"),
        (["collect", "{world}", "--generate", "2", "--out", "{tmp}/x"], "--generate"),
        (["collect", "{world}", "--frames-per-world", "0", "--out", "{tmp}/x"], "--frames-per-world"),
        (["collect", "{tmp}/missing.yaml", "--out", "{tmp}/x"], "missing.yaml"),
        (["collect", "--generate", "1", "--style", "castle", "--out", "{tmp}/x"], "--style"),
        (["collect", "{world}", "--rig", "{tmp}/norig.yaml", "--out", "{tmp}/x"], "norig.yaml"),
        (["label", "{tmp}/nodata"], "nodata"),
        (["label", "{tmp}", "--max-gap", "-1"], "--max-gap"),
        (["label", "{tmp}"], "meta.json"),
        (["dataset", "report", "{tmp}/nodata"], "nodata"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, world_file, args, needle):
    args = [a.format(tmp=tmp_path, world=world_file) for a in args]
    r = run(*args)
    assert r.exit_code == 2, r.output
    lines = [s for s in r.stderr.splitlines() if s.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "x").exists()  # nothing half-written


def test_collect_into_existing_dataset_needs_resume(tmp_path, world_file, rig_file):
    out = tmp_path / "ds"
    assert run("collect", world_file, "--frames-per-world", 1, "--out", out, "--rig", rig_file).exit_code == 0
    r = run("collect", world_file, "--frames-per-world", 1, "--out", out, "--rig", rig_file)
    assert r.exit_code == 2 and "--resume" in r.stderr
    r = run("collect", world_file, "--frames-per-world", 2, "--out", out, "--rig", rig_file, "--resume")
    assert r.exit_code == 2 and "collect" in r.stderr
    r = run(
        "collect", world_file, "--frames-per-world", 1, "--out", out, "--rig", rig_file, "--resume", "--json"
    )
    assert r.exit_code == 0 and json.loads(r.stdout.strip().splitlines()[-1])["written"] == 0
