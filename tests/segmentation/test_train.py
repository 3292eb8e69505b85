from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from seg_synthetic import write_dataset

from floorline.errors import InputError
from floorline.segmentation.evaluate import evaluate
from floorline.segmentation.models import load_checkpoint
from floorline.segmentation.runtime import load_segmenter
from floorline.segmentation.train import TrainConfig, parse_size, resolve_device, train

# small enough for two shared cores: 64×48 frames, the fast model at half width
TINY = TrainConfig(model="fast", width=0.5, input_size=(64, 48), epochs=2, batch_size=4, lr=1e-2, threads=1)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("seg") / "ds", frames_per_world=4)


def _weights(run: Path, name: str = "last.pt") -> dict[str, torch.Tensor]:
    return load_checkpoint(run / name)[1]["state_dict"]


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_overfits_tiny_dataset(dataset, tmp_path):
    cfg = replace(TINY, epochs=40, augment=None, val_fraction=0.0)
    metrics = train(dataset, tmp_path / "run", cfg, progress=False)
    seg = load_segmenter(tmp_path / "run", backend="torch", threads=1)
    result = evaluate(seg, dataset, split="train", against="gt", progress=False)
    assert result["miou"] >= 0.95, result
    assert result["iou"]["drivable"] >= 0.95
    losses = [e["train_loss"] for e in metrics["epochs"]]
    assert losses[-1] < 0.5 * losses[0]
    on_disk = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert len(on_disk["epochs"]) == 40 and on_disk["budget"]["frames"] == 12
    assert on_disk["budget"]["threads"] == 1 and on_disk["target"] == "weak labels"
    assert on_disk["budget"]["device"] == str(resolve_device("auto"))
    assert (tmp_path / "run" / "curves.png").stat().st_size > 1000


def test_validation_holds_out_worlds_and_selects_best(dataset, tmp_path):
    metrics = train(dataset, tmp_path / "run", replace(TINY, epochs=3), progress=False)
    split = metrics["split"]
    assert split["source"] == "held-out-worlds" and len(split["val_worlds"]) == 1
    assert "d" not in split["train_worlds"] + split["val_worlds"]  # the test world is never touched
    assert split["train_frames"] == 8 and split["val_frames"] == 4
    vals = [e["val_miou"] for e in metrics["epochs"]]
    assert all(v is not None for v in vals)
    best = metrics["best"]
    assert best["val_miou"] == max(vals) and vals[best["epoch"] - 1] == max(vals)
    extra = load_checkpoint(tmp_path / "run" / "best.pt")[1]["extra"]
    assert extra["epoch"] == best["epoch"]


def test_same_seed_same_weights(dataset, tmp_path):
    cfg = replace(TINY, epochs=1)
    train(dataset, tmp_path / "a", cfg, progress=False)
    train(dataset, tmp_path / "b", cfg, progress=False)
    train(dataset, tmp_path / "c", replace(cfg, seed=1), progress=False)
    _assert_same(_weights(tmp_path / "a"), _weights(tmp_path / "b"))
    wa, wc = _weights(tmp_path / "a"), _weights(tmp_path / "c")
    assert any(not torch.equal(wa[k], wc[k]) for k in wa)


def test_resume_continues_as_if_uninterrupted(dataset, tmp_path):
    train(dataset, tmp_path / "straight", TINY, progress=False)

    def stop_after_first(record):
        if record["epoch"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(dataset, tmp_path / "cut", TINY, progress=False, on_epoch=stop_after_first)
    assert json.loads((tmp_path / "cut" / "metrics.json").read_text())["budget"]["epochs"] == 1
    with pytest.raises(InputError, match="--resume"):
        train(dataset, tmp_path / "cut", TINY, progress=False)
    metrics = train(dataset, tmp_path / "cut", None, resume=True, progress=False)
    assert [e["epoch"] for e in metrics["epochs"]] == [1, 2]
    _assert_same(_weights(tmp_path / "straight"), _weights(tmp_path / "cut"))
    with pytest.raises(InputError, match="epochs"):
        train(dataset, tmp_path / "cut", replace(TINY, epochs=5), resume=True, progress=False)
    with pytest.raises(InputError, match=r"last\.pt"):
        train(dataset, tmp_path / "nothing", TINY, resume=True, progress=False)


def test_bad_config_and_sizes():
    with pytest.raises(InputError, match="valid names"):
        TrainConfig(model="vgg").validate()
    with pytest.raises(InputError, match="epochs"):
        TrainConfig(epochs=0).validate()
    assert parse_size("320x240") == (320, 240)
    with pytest.raises(InputError, match="input-size"):
        parse_size("320by240")


def test_ddp_two_processes_keep_replicas_equal(dataset, tmp_path):
    run = tmp_path / "ddp"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
        "-m", "floorline.cli", "train", str(dataset), "--model", "fast", "--width", "0.25",
        "--input-size", "64x48", "--epochs", "2", "--batch-size", "2", "--threads", "1",
        "--out", str(run), "--json",
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["ddp"]["world_size"] == 2 and metrics["budget"]["processes"] == 2
    assert metrics["ddp"]["samples_per_rank_per_epoch"] == metrics["split"]["train_frames"] // 2
    # the two ranks saw different halves of each epoch, yet every parameter and buffer agrees
    assert metrics["ddp"]["replica_max_abs_diff"] == 0.0
    summary = json.loads(proc.stdout.strip().splitlines()[-1])  # rank 0 alone prints
    assert summary["epochs"] == 2


def test_training_never_reads_ground_truth(dataset, tmp_path, monkeypatch):
    from floorline.dataset import Dataset

    def forbidden(self, frame_id):
        raise AssertionError(f"training read gt of frame {frame_id}")

    monkeypatch.setattr(Dataset, "gt", forbidden)
    metrics = train(dataset, tmp_path / "run", replace(TINY, epochs=1), progress=False)
    assert metrics["epochs"][0]["val_miou"] is not None  # validation ran, on the weak labels


def test_batchnorm_recalibration_is_the_plain_average(dataset):
    from floorline.dataset import Dataset
    from floorline.segmentation.data import SegmentationFrames
    from floorline.segmentation.train import _Dist, recalibrate_batchnorm

    ds = Dataset.open(dataset)
    frames = SegmentationFrames(ds, [0, 1, 2, 3], (64, 48))
    net = torch.nn.Sequential(torch.nn.BatchNorm2d(3))
    net[0].running_mean.fill_(5.0)
    net.eval()
    recalibrate_batchnorm(net, frames, [0, 1, 2, 3], _Dist(), batch_size=2)
    x = torch.stack([frames[i][0] for i in range(4)])
    torch.testing.assert_close(net[0].running_mean, x.mean(dim=(0, 2, 3)))
    # unbiased per-batch variances averaged over the two batches
    want = torch.stack([x[:2].var(dim=(0, 2, 3)), x[2:].var(dim=(0, 2, 3))]).mean(0)
    torch.testing.assert_close(net[0].running_var, want)
    assert net[0].momentum == 0.1 and not net.training  # restored


def test_device_choice(monkeypatch):
    assert resolve_device("cpu") == torch.device("cpu")
    with pytest.raises(InputError, match="device") as err:
        resolve_device("tpu")
    assert "cpu, cuda, auto" in str(err.value)
    with pytest.raises(InputError, match="device"):
        TrainConfig(device="gpu").validate()
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    with pytest.raises(InputError, match=r"no CUDA device.*--device cpu"):
        resolve_device("cuda")
    # under torchrun each rank takes its own GPU
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setenv("LOCAL_RANK", "1")
    assert resolve_device("auto") == torch.device("cuda", 1)
    assert resolve_device("cpu") == torch.device("cpu")
