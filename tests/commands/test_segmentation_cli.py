"""``floorline train`` / ``evaluate`` / ``export`` / ``segment`` end to end through the CLI."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from click.testing import CliRunner

from floorline.cli import cli
from floorline.dataset import Dataset

_SPEC = importlib.util.spec_from_file_location(
    "seg_synthetic_cli", Path(__file__).resolve().parents[1] / "segmentation" / "seg_synthetic.py"
)
seg_synthetic = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(seg_synthetic)

TRAIN = ["--model", "fast", "--width", "0.5", "--input-size", "64x48", "--batch-size", "4", "--threads", "1"]


def _run(*args: str):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    ds = seg_synthetic.write_dataset(root / "ds", frames_per_world=3)
    res = _run("train", ds, *TRAIN, "--epochs", "3", "--lr", "0.01", "--out", root / "run", "--json")
    assert res.exit_code == 0, res.stderr
    return root, ds, root / "run", json.loads(res.stdout)


def test_train_writes_a_run(trained):
    _, _, run, summary = trained
    for name in ("best.pt", "last.pt", "metrics.json", "curves.png"):
        assert (run / name).is_file()
    assert summary["epochs"] == 3 and summary["model"]["name"] == "fast"
    assert summary["budget"]["frames"] == 6 and summary["split"]["val_frames"] == 3


def test_evaluate_json_fields(trained):
    _, ds, run, _ = trained
    res = _run("evaluate", run, ds, "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["frames"] == 3 and out["against"] == "gt" and out["split"] == "test"
    assert 0.0 <= out["miou"] <= 1.0
    assert set(out["iou"]) == {"drivable", "non_drivable"}
    assert {"median", "p95", "within_2px", "within_5px"} <= set(out["boundary_px"])
    assert out["miou"] == pytest.approx((out["iou"]["drivable"] + out["iou"]["non_drivable"]) / 2)
    res = _run("evaluate", "classic", ds, "--against", "labels", "--split", "train")
    assert res.exit_code == 0 and "mIoU" in res.stdout and "9 frames" in res.stdout
    assert "near obstacles missed" in res.stdout
    assert {"miss_rate", "false_near_rate", "near_obstacles"} <= set(out["columns_m"])
    assert out["mirror"] is False
    res = _run("evaluate", run, ds, "--mirror", "--json")
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["mirror"] is True
    res = _run("evaluate", "classic", ds, "--mirror")
    assert res.exit_code == 2 and "mirror" in res.stderr


def test_export_then_segment_with_onnx_and_torch(trained, tmp_path):
    _, ds, run, _ = trained
    onnx = tmp_path / "model.onnx"
    res = _run("export", run, "--out", onnx, "--input-size", "64x48")
    assert res.exit_code == 0, res.stderr
    assert "max |logit difference| vs torch" in res.stdout and onnx.stat().st_size > 1000
    images = tmp_path / "images"
    images.mkdir()
    d = Dataset.open(ds)
    for i in (0, 1):
        cv2.imwrite(str(images / f"f{i}.png"), cv2.cvtColor(d.image(i), cv2.COLOR_RGB2BGR))
    res = _run("segment", onnx, images, "--out", tmp_path / "onnx_out", "--backend", "onnx", "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["frames"] == 2 and out["backend"] == "onnx"
    assert out["ms_per_frame"]["median"] > 0 and out["ms_per_frame"]["p95"] >= out["ms_per_frame"]["median"]
    onnx_mask = cv2.imread(str(tmp_path / "onnx_out" / "f0_mask.png"), cv2.IMREAD_UNCHANGED)
    assert onnx_mask.shape == (48, 64) and set(np.unique(onnx_mask)) <= {0, 1}
    assert (tmp_path / "onnx_out" / "f0_overlay.png").is_file()
    res = _run(
        "segment", run, images / "f0.png", "--out", tmp_path / "torch_out", "--backend", "torch", "--json"
    )
    assert res.exit_code == 0 and json.loads(res.stdout)["backend"] == "torch"
    torch_mask = cv2.imread(str(tmp_path / "torch_out" / "f0_mask.png"), cv2.IMREAD_UNCHANGED)
    assert (torch_mask == onnx_mask).mean() > 0.99  # the same network on both backends


@pytest.mark.parametrize(
    "args, needle",
    [
        (["train", "{ds}", "--model", "vgg", "--out", "{tmp}/r"], "unknown model 'vgg'"),
        (["train", "{tmp}/missing", "--model", "fast", "--out", "{tmp}/r"], "dataset folder not found"),
        (["train", "{ds}", "--model", "fast", "--input-size", "64by48", "--out", "{tmp}/r"], "WIDTHxHEIGHT"),
        (["train", "{ds}", "--model", "fast", "--thin-weight", "0.5", "--out", "{tmp}/r"], "≥ 1, got 0.5"),
        (["train", "{ds}", "--model", "fast", "--poles", "1.5", "--out", "{tmp}/r"], "--poles"),
        (["train", "{ds}", "--model", "fast", "--overhangs", "-1", "--out", "{tmp}/r"], "--overhangs"),
        (["evaluate", "{run}", "{tmp}/missing"], "dataset folder not found"),
        (["evaluate", "{tmp}/nope.pt", "{ds}"], "no such model"),
        (["evaluate", "init:vgg", "{ds}"], "unknown architecture"),
        (["evaluate", "{run}", "{ds}", "--split", "val"], "no frames in split 'val'"),
        (["export", "classic", "--out", "{tmp}/m.onnx"], "torch model"),
        (["segment", "{run}", "{tmp}/missing.png", "--out", "{tmp}/o"], "no such image"),
        (["train", "{ds}", "--model", "fast", "--out", "{run}"], "--resume"),
    ],
)
def test_bad_input_exits_2_with_one_line(trained, tmp_path, args, needle):
    _, ds, run, _ = trained
    res = _run(*(a.format(ds=ds, run=run, tmp=tmp_path) for a in args))
    assert res.exit_code == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr


@pytest.mark.skipif(torch.cuda.is_available(), reason="this torch build sees a GPU")
def test_train_on_cuda_without_a_gpu_is_a_clear_error(trained, tmp_path):
    _, ds, _, _ = trained
    res = _run("train", ds, *TRAIN, "--device", "cuda", "--out", tmp_path / "r")
    assert res.exit_code == 2 and "no CUDA device" in res.stderr and "--device cpu" in res.stderr
    assert not (tmp_path / "r").exists()


def test_resume_checks_only_the_options_given(trained):
    _, ds, run, _ = trained
    # defaults (e.g. --epochs 20) are not a change: the finished run resumes to nothing left to do
    res = _run("train", ds, "--model", "fast", "--threads", "1", "--out", run, "--resume", "--json")
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["epochs"] == 3
    res = _run("train", ds, "--model", "fast", "--epochs", "5", "--out", run, "--resume")
    assert res.exit_code == 2 and "epochs=3" in res.stderr
