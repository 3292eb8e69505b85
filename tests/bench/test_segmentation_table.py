"""The paper's table: rows, timed runs, scores that match ``evaluate``, budgets and the paper column."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from floorline.bench.segmentation_table import markdown_table, run_segmentation_table
from floorline.segmentation.evaluate import evaluate
from floorline.segmentation.runtime import load_segmenter
from floorline.segmentation.train import TrainConfig, train

_SPEC = importlib.util.spec_from_file_location(
    "seg_synthetic_bench", Path(__file__).resolve().parents[1] / "segmentation" / "seg_synthetic.py"
)
seg_synthetic = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(seg_synthetic)


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    root = tmp_path_factory.mktemp("table")
    ds = seg_synthetic.write_dataset(root / "ds", frames_per_world=3)
    cfg = TrainConfig(model="fast", width=0.5, input_size=(64, 48), epochs=2, batch_size=4, threads=1)
    train(ds, root / "run", cfg, progress=False)
    models = [("fast@0.5", str(root / "run")), ("segnet@0.125", "init:segnet@0.125")]
    return ds, root / "run", run_segmentation_table(ds, models, runs=3)


def test_rows_runs_and_budgets(table):
    _, _, result = table
    rows = {r["name"]: r for r in result["rows"]}
    assert list(rows) == ["fast@0.5", "segnet@0.125", "classic"]
    fast, segnet, classic = rows["fast@0.5"], rows["segnet@0.125"], rows["classic"]
    for r in (fast, segnet):
        assert r["timed_runs"] == 3 and r["onnx_ms"]["n"] == 3 and r["torch_ms"]["n"] == 3
    assert classic["numpy_ms"]["n"] == 3 and classic["params"] == 0
    assert "2 epochs" in fast["budget"] and "threads" in fast["budget"]
    assert segnet["budget"] == "untrained (timing only)" and segnet["miou"] is None
    assert fast["params"] > 0 and segnet["params"] > fast["params"]


def test_scores_are_evaluate_on_the_test_split(table):
    ds, run, result = table
    fast = result["rows"][0]
    ref = evaluate(
        load_segmenter(run, backend="onnx", threads=2), ds, split="test", against="gt", progress=False
    )
    assert fast["frames"] == ref["frames"] == 3
    assert fast["miou"] == pytest.approx(ref["miou"], abs=1e-12)
    assert fast["boundary_px"]["median"] == ref["boundary_px"]["median"]


def test_markdown_puts_the_paper_beside_its_architectures(table):
    md = markdown_table(table[2]).splitlines()
    assert md[0].startswith("| model | params |") and len(md) == 2 + 3
    segnet_row = next(line for line in md if line.startswith("| segnet@0.125 |"))
    assert segnet_row.rstrip().endswith("| 200 / 99.3 |")
    fast_row = next(line for line in md if line.startswith("| fast@0.5 |"))
    assert fast_row.rstrip().endswith("| – |")
