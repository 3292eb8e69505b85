"""``floorline train`` across machines, on one: two torchrun agents (``--nnodes 2``, one process each)
meeting at a c10d rendezvous on 127.0.0.1. The replicas stay equal, only rank 0 writes, and after a
node is lost ``--resume`` continues from the last finished epoch to the weights of the unbroken run."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from seg_synthetic import write_dataset

from floorline.errors import InputError
from floorline.segmentation.models import load_checkpoint
from floorline.segmentation.train import train

EPOCHS = 3
ARGS = ["--model", "fast", "--width", "0.25", "--input-size", "64x48", "--epochs", str(EPOCHS),
        "--batch-size", "2", "--threads", "1"]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _two_nodes(
    program: list[str], outs: tuple[Path, Path], timeout: float = 240
) -> list[subprocess.CompletedProcess]:
    """Launch node 0 and node 1 (one torchrun agent each) and wait for both."""
    port = _free_port()
    env = dict(os.environ, OMP_NUM_THREADS="1")
    procs = []
    for node, out in enumerate(outs):
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nnodes", "2", "--nproc-per-node", "1",
               "--node-rank", str(node), "--rdzv-backend", "c10d", "--rdzv-endpoint", f"127.0.0.1:{port}",
               "--rdzv-id", f"floorline-test-{port}", "--max-restarts", "0",
               *[a.replace("{OUT}", str(out)) for a in program]]  # fmt: skip
        procs.append(
            subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        )
    done = []
    try:
        for p in procs:
            stdout, stderr = p.communicate(timeout=timeout)
            done.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return done


def _state(run: Path) -> tuple[dict, dict]:
    _, ckpt = load_checkpoint(run / "last.pt")
    return ckpt["state_dict"], ckpt["extra"]["train_state"]


@pytest.mark.slow
def test_two_nodes_lose_one_and_resume(tmp_path):
    data = write_dataset(tmp_path / "ds", frames_per_world=4)
    train_cli = ["-m", "floorline.cli", "train", str(data), *ARGS, "--out", "{OUT}"]

    # the unbroken run; node 1 is given its own --out, which must stay untouched (rank 0 alone writes)
    straight, elsewhere = tmp_path / "straight", tmp_path / "node1-out"
    for p in _two_nodes([*train_cli, "--json"], (straight, elsewhere)):
        assert p.returncode == 0, p.stderr[-3000:]
    assert not elsewhere.exists()
    metrics = json.loads((straight / "metrics.json").read_text())
    assert metrics["ddp"]["world_size"] == 2 and metrics["ddp"]["backend"] == "gloo"
    assert metrics["ddp"]["replica_max_abs_diff"] == 0.0

    # node 1 goes down after epoch 1: the job fails, last.pt holds epoch 1
    cut = tmp_path / "cut"
    node = str(Path(__file__).with_name("ddp_node.py"))
    lost = _two_nodes([node, str(data), "{OUT}", str(EPOCHS), "1", "1"], (cut, cut))
    assert all(p.returncode != 0 for p in lost)
    _, state = _state(cut)
    assert state["epoch"] == 0 and [e["epoch"] for e in state["history"]] == [1]
    steps_per_epoch = state["optimizer_steps"]

    # a different number of processes cannot continue it
    with pytest.raises(InputError, match="2 processes"):
        train(data, cut, None, resume=True, progress=False)

    # both nodes back, --resume: epochs 2 and 3 only, to the unbroken run's weights and step count
    for p in _two_nodes([*train_cli, "--resume"], (cut, cut)):
        assert p.returncode == 0, p.stderr[-3000:]
    weights, state = _state(cut)
    ref_weights, ref_state = _state(straight)
    assert [e["epoch"] for e in state["history"]] == [1, 2, 3]
    assert state["optimizer_steps"] == ref_state["optimizer_steps"] == EPOCHS * steps_per_epoch
    assert (
        state["scheduler"]["last_epoch"] == ref_state["scheduler"]["last_epoch"] == EPOCHS * steps_per_epoch
    )
    for k in ref_weights:
        assert torch.equal(weights[k], ref_weights[k]), k
    assert json.loads((cut / "metrics.json").read_text())["ddp"]["replica_max_abs_diff"] == 0.0
