"""Training a segmentation network on the weak labels (DESIGN §5.2, §6).

``train(dataset, out, config)`` fits ``create_model(config.model, ...)`` with cross-entropy that ignores
label 255, AdamW and a one-cycle (or cosine) learning-rate schedule stepped per batch. Only the weak
labels are read — never ``gt/`` — and model selection uses the validation split's *weak-label* mIoU,
so the simulator's ground truth stays untouched until ``evaluate``.

Run folder ``out``::

    last.pt        model, optimiser, schedule, RNG state and history after the latest epoch (--resume)
    best.pt        the epoch with the highest validation mIoU (the last epoch when there is no validation)
    metrics.json   the config, the split, per-epoch train loss / val mIoU / time, the budget
    curves.png     loss and validation IoU against epoch

Repeatability: the seed fixes the model's initialisation (``torch.manual_seed`` before construction),
the data order (``DistributedSampler(seed=...)``, also with a single process) and every augmentation
draw (seeded by ``(seed, epoch, index)``); ``num_workers`` is 0. With the same seed, data, thread count
and torch build a run reproduces bit for bit, and resuming from ``last.pt`` gives the same weights as
not stopping (the torch RNG state is stored too, for dropout). That holds on the CPU; on a GPU
(``device="cuda"``, or ``"auto"`` when the torch build sees one) cuDNN's kernels are not bit-exact
from run to run.

Data parallel: launched by ``torchrun`` (``RANK``/``WORLD_SIZE`` in the environment) or inside an
already initialised process group, the model is wrapped in ``DistributedDataParallel`` (gloo on CPU,
nccl with one GPU per rank), each rank trains on its shard of every epoch, losses and validation counts
are summed over ranks, and only rank 0 writes the run folder. Across machines (``torchrun --nnodes N
--rdzv-backend c10d``) nothing changes but the launch; ``--resume`` after a lost node reads ``last.pt``
on every rank (so the run folder must be on a disk all nodes see) and needs the same number of
processes as the run had. At the end the replicas' parameters and
buffers are compared and the largest difference is stored in ``metrics.json``
(``ddp.replica_max_abs_diff``; 0.0 when in sync).
"""

from __future__ import annotations

import json
import math
import os
import random
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from floorline.errors import InputError
from floorline.segmentation import MODEL_NAMES
from floorline.segmentation.data import IGNORE, AugmentConfig, SegmentationFrames, split_by_world
from floorline.segmentation.losses import weighted_cross_entropy

SCHEDULES = ("onecycle", "cosine")
DEVICES = ("cpu", "cuda", "auto")


@dataclass(frozen=True)
class TrainConfig:
    """What a training run does. ``input_size`` is (width, height) px; None = the model's default."""

    model: str = "fast"
    width: float | None = None
    input_size: tuple[int, int] | None = None
    epochs: int = 20
    batch_size: int = 8
    lr: float = 3e-3
    weight_decay: float = 1e-4
    schedule: str = "onecycle"
    seed: int = 0
    val_fraction: float = 0.2
    threads: int | None = None
    augment: AugmentConfig | None = field(default_factory=AugmentConfig)
    cache: bool = True
    bn_frames: int = 256  # training frames (un-augmented) to re-estimate BatchNorm statistics on; 0 off
    device: str = "auto"  # cpu, cuda or auto (cuda when this torch build sees a GPU, else cpu)
    thin_weight: float = 1.0  # loss weight of thin foreground columns (segmentation.losses); 1: plain CE

    def validate(self) -> None:
        if self.model not in MODEL_NAMES:
            raise InputError(
                f"unknown model {self.model!r}; valid names: {', '.join(MODEL_NAMES)}", field="model"
            )
        check_train_size(self.model, self.input_size)
        if self.epochs < 1:
            raise InputError(f"must be ≥ 1, got {self.epochs}", field="epochs")
        if self.batch_size < 1:
            raise InputError(f"must be ≥ 1, got {self.batch_size}", field="batch_size")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise InputError(f"must be a positive number, got {self.lr}", field="lr")
        if self.schedule not in SCHEDULES:
            raise InputError(
                f"must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}", field="schedule"
            )
        if self.bn_frames < 0:
            raise InputError(f"must be ≥ 0, got {self.bn_frames}", field="bn_frames")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"must be ≥ 1, got {self.threads}", field="threads")
        if self.device not in DEVICES:
            raise InputError(f"must be one of {', '.join(DEVICES)}, got {self.device!r}", field="device")
        if not (self.thin_weight >= 1 and math.isfinite(self.thin_weight)):
            raise InputError(f"must be a finite number ≥ 1, got {self.thin_weight}", field="thin_weight")
        if self.augment is not None:
            self.augment.validate()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["input_size"] = list(self.input_size) if self.input_size is not None else None
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = dict(d)
        if d.get("input_size") is not None:
            d["input_size"] = tuple(d["input_size"])
        if d.get("augment") is not None:
            d["augment"] = AugmentConfig.from_dict(d["augment"])
        return cls(**d)


#: Largest side and area (pixels) of a working or export size: 4096×4096 float frames already take
#: 200 MB per activation map; 100000×100000 asked for 30 GB before anything was checked (issue 12).
MAX_SIZE_SIDE = 8192
MAX_SIZE_PIXELS = 4096 * 4096
#: Smallest side (pixels) of a training working size: every network here downsamples 16-32×
#: (Fast-SCNN-style and FCN-32s by 32, SegNet by 32, U-Net by 16), so a side under 32 px leaves a
#: deepest feature map of one pixel or less and nothing to learn (``train --input-size 7x7``).
MIN_TRAIN_SIDE = 32


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> (320, 240); an ``InputError`` naming the value otherwise (also above the bounds)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"expected WIDTHxHEIGHT like 320x240, got {text!r}", field="--input-size") from None
    if w <= 0 or h <= 0:
        raise InputError(f"width and height must be positive, got {text!r}", field="--input-size")
    if max(w, h) > MAX_SIZE_SIDE or w * h > MAX_SIZE_PIXELS:
        raise InputError(
            f"{text!r} is too large (at most {MAX_SIZE_SIDE} px a side and {MAX_SIZE_PIXELS} px in all)",
            field="--input-size",
        )
    return w, h


def check_train_size(model: str, size: tuple[int, int] | None) -> None:
    """Refuse a working size too small for ``model`` to learn anything (see :data:`MIN_TRAIN_SIDE`)."""
    if size is not None and min(size) < MIN_TRAIN_SIDE:
        raise InputError(
            f"{size[0]}x{size[1]} is too small for {model}, which downsamples its input up to 32x: "
            f"each side must be at least {MIN_TRAIN_SIDE} px",
            field="--input-size",
        )


# --- distributed helpers -----------------------------------------------------------------------


@dataclass(frozen=True)
class _Dist:
    rank: int = 0
    world: int = 1
    owns_group: bool = False
    comm: str = "cpu"  # where collective tensors live: cpu for gloo, the rank's GPU for nccl

    @property
    def active(self) -> bool:
        return self.world > 1


def resolve_device(name: str) -> torch.device:
    """``cpu``, ``cuda`` or ``auto`` as a torch device; under torchrun ``cuda`` is the rank's own GPU
    (``LOCAL_RANK``). Asking for ``cuda`` where this torch build sees none is an ``InputError``."""
    if name not in DEVICES:
        raise InputError(f"must be one of {', '.join(DEVICES)}, got {name!r}", field="device")
    cuda = torch.cuda.is_available()
    if name == "cuda" and not cuda:
        raise InputError(
            f"no CUDA device is visible to this torch build ({torch.__version__}); use --device cpu",
            field="device",
        )
    if name == "cpu" or not cuda:
        return torch.device("cpu")
    return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))


def _setup_distributed(device: torch.device) -> _Dist:
    """Join torchrun's process group when launched by it (gloo on CPU, nccl on GPUs); reuse one that is
    already set up."""
    if dist.is_available() and dist.is_initialized():
        comm = str(device) if dist.get_backend() == "nccl" else "cpu"
        return _Dist(dist.get_rank(), dist.get_world_size(), False, comm)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        if device.type == "cuda":
            torch.cuda.set_device(device)
            dist.init_process_group("nccl")
            return _Dist(dist.get_rank(), dist.get_world_size(), True, str(device))
        dist.init_process_group("gloo")
        return _Dist(dist.get_rank(), dist.get_world_size(), True)
    return _Dist()


def _all_sum(values: list[float], ctx: _Dist) -> list[float]:
    t = torch.tensor(values, dtype=torch.float64, device=ctx.comm)
    if ctx.active:
        dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return t.tolist()


def _replica_diff(model: torch.nn.Module, ctx: _Dist) -> float:
    """Largest |difference| of any parameter or buffer between the ranks (0 on one process)."""
    flat = torch.cat([t.detach().double().flatten() for t in (*model.parameters(), *model.buffers())])
    flat = flat.to(ctx.comm)
    if not ctx.active:
        return 0.0
    hi, lo = flat.clone(), flat.clone()
    dist.all_reduce(hi, op=dist.ReduceOp.MAX)
    dist.all_reduce(lo, op=dist.ReduceOp.MIN)
    return float((hi - lo).abs().max())


# --- metrics --------------------------------------------------------------------------------------


def confusion_counts(pred: torch.Tensor, target: torch.Tensor) -> np.ndarray:
    """2×2 counts ``[true class, predicted class]`` over pixels whose target is not 255."""
    valid = target != IGNORE
    idx = target[valid] * 2 + pred[valid]
    return torch.bincount(idx, minlength=4).reshape(2, 2).cpu().numpy().astype(np.int64)


def iou_from_confusion(conf: np.ndarray) -> tuple[float, dict[str, float]]:
    """(mean IoU, per-class IoU) from summed 2×2 counts; a class absent from both is IoU 1."""
    ious = {}
    for k, name in ((1, "drivable"), (0, "non_drivable")):
        inter = conf[k, k]
        union = conf[k, :].sum() + conf[:, k].sum() - inter
        ious[name] = float(inter / union) if union else 1.0
    return (ious["drivable"] + ious["non_drivable"]) / 2.0, ious


@torch.no_grad()
def recalibrate_batchnorm(
    model: torch.nn.Module, frames: SegmentationFrames, indices: list[int], ctx: _Dist, batch_size: int
) -> None:
    """Re-estimate every BatchNorm's running mean and variance on ``indices`` of ``frames``.

    The running statistics are a momentum average over the training steps, taken while the weights
    were still moving; with a short budget and a one-cycle schedule they lag the final weights and the
    eval-mode network is measurably worse than the train-mode one (measured: mIoU 0.68 eval vs 0.84
    train-mode on the training frames after 32 steps). So after each epoch the statistics are
    recomputed with the final weights as a plain average over un-augmented training frames (the
    "precise BN" of Wu & Johnson, 2021). Under DDP each rank does its share and the results are
    averaged, so all replicas keep the same statistics.
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not norms or not indices:
        return
    momenta = [bn.momentum for bn in norms]
    for bn in norms:
        bn.reset_running_stats()
        bn.momentum = None  # cumulative average over the batches below
    was_training = model.training
    model.train()
    mine = indices[ctx.rank :: ctx.world]
    device = next(model.parameters()).device
    for start in range(0, len(mine), batch_size):
        model(torch.stack([frames[i][0] for i in mine[start : start + batch_size]]).to(device))
    for bn, momentum in zip(norms, momenta):
        bn.momentum = momentum
        if ctx.active:
            for buf in (bn.running_mean, bn.running_var):
                dist.all_reduce(buf, op=dist.ReduceOp.SUM)
                buf /= ctx.world
            dist.broadcast(bn.num_batches_tracked, src=0)
    model.train(was_training)


@torch.no_grad()
def _validate(model: torch.nn.Module, frames: SegmentationFrames, ctx: _Dist, batch_size: int) -> np.ndarray:
    model.eval()
    conf = np.zeros((2, 2), np.int64)
    mine = list(range(ctx.rank, len(frames), ctx.world))
    device = next(model.parameters()).device
    for start in range(0, len(mine), batch_size):
        items = [frames[i] for i in mine[start : start + batch_size]]
        x = torch.stack([it[0] for it in items]).to(device)
        y = torch.stack([it[1] for it in items]).to(device)
        conf += confusion_counts(model(x).argmax(dim=1), y)
    return np.asarray(_all_sum(conf.flatten().tolist(), ctx), dtype=np.int64).reshape(2, 2)


# --- checkpoints ----------------------------------------------------------------------------------


def _write_json(obj: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def _plot_curves(history: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(epochs, [h["train_loss"] for h in history], "o-", color="tab:blue", label="train loss")
    ax.set_xlabel("epoch")
    ax.set_ylabel("cross-entropy (weak labels)", color="tab:blue")
    vals = [(h["epoch"], h["val_miou"]) for h in history if h["val_miou"] is not None]
    if vals:
        ax2 = ax.twinx()
        ax2.plot(*zip(*vals), "s-", color="tab:orange", label="val mIoU")
        ax2.set_ylabel("validation mIoU (weak labels)", color="tab:orange")
    ax.set_title("training curves")
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch.

    The training loop itself draws only from torch's global generator (initialisation, dropout) and
    from explicitly seeded generators (data order, augmentation); python's and numpy's global
    generators are seeded for any library code that uses them.
    """
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 - the legacy global RNG, for code that uses it
    torch.manual_seed(seed)


# --- the loop -------------------------------------------------------------------------------------


def _model_kwargs(config: TrainConfig) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    if config.width is not None:
        kw["width"] = config.width
    if config.input_size is not None:
        kw["input_size"] = tuple(config.input_size)
    return kw


def _load_resume(out: Path, given: dict[str, Any]) -> dict[str, Any]:
    from floorline.segmentation.models import load_checkpoint

    path = out / "last.pt"
    if not path.is_file():
        hint = ""
        if int(os.environ.get("RANK", "0")) != 0:
            hint = " (every node reads the run folder on --resume: put --out on a disk they all share)"
        raise InputError(f"cannot resume: no last.pt in the run folder{hint}", path=out)
    _, ckpt = load_checkpoint(path)
    state = ckpt.get("extra", {}).get("train_state")
    if not isinstance(state, dict):
        raise InputError("checkpoint holds no training state (not a last.pt of a training run)", path=path)
    state = dict(state, state_dict=ckpt["state_dict"])
    stored = TrainConfig.from_dict(state["train_config"]).to_dict()
    for key, value in given.items():
        if key in RESUME_MAY_CHANGE or value is None:
            continue
        if key in ("input_size",):
            value = list(value)
        if key in ("augment",) and value is not None and not isinstance(value, dict):
            value = asdict(value)
        if value != stored[key]:
            raise InputError(
                f"run was started with {key}={stored[key]!r}, resume got {value!r}", path=path, field=key
            )
    return state


RESUME_MAY_CHANGE = ("threads", "cache", "device")


def train(
    dataset: Any,
    out: str | Path,
    config: TrainConfig | dict[str, Any] | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    on_epoch: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train on ``dataset`` (a ``floorline.dataset.Dataset`` or a folder) into run folder ``out``.

    With ``resume`` the run continues after the epoch stored in ``out/last.pt``, with that run's
    config; a ``config`` given as well (a ``TrainConfig``, or a dict of just the options the user set)
    must agree with it except for ``threads``, ``cache`` and ``device``.
    ``on_epoch(record)`` is called on every rank after each epoch's checkpoint is written (an
    exception raised there stops the run as an interruption would). Returns the ``metrics.json``
    content. Under data parallelism every rank returns it; only rank 0
    writes files.
    """
    from floorline.dataset import Dataset

    out = Path(out)
    if not isinstance(dataset, Dataset):
        dataset = Dataset.open(dataset)
    state = None
    if resume:
        given = config.to_dict() if isinstance(config, TrainConfig) else dict(config or {})
        state = _load_resume(out, given)
        saved = TrainConfig.from_dict(state["train_config"])
        # runtime-only settings may change on resume
        config = replace(saved, **{k: given[k] for k in RESUME_MAY_CHANGE if given.get(k) is not None})
    if isinstance(config, dict):
        config = TrainConfig.from_dict(config)
    config = config or TrainConfig()
    config.validate()
    if not resume and (out / "last.pt").exists():
        raise InputError("run folder already holds a run (use --resume to continue it)", path=out)

    device = resolve_device(config.device)
    ctx = _setup_distributed(device)
    finished = False
    try:
        result = _train(dataset, out, config, state, ctx, device, progress, on_epoch)
        finished = True
        return result
    finally:
        if ctx.owns_group:
            if finished:
                # every rank reaches this point before any tears gloo down: a rank that destroyed its
                # group while the other still held its pairs open died in gloo's threads ("terminate
                # called without an active exception", once in a CI run). After an error the other
                # rank may never arrive, so there is no barrier then (it would hang).
                dist.barrier()
            dist.destroy_process_group()


def _train(dataset, out, config, state, ctx, device, progress, on_epoch) -> dict[str, Any]:
    from floorline.segmentation.models import create_model, save_checkpoint

    threads = config.threads or max(1, (os.cpu_count() or 1) // ctx.world)
    torch.set_num_threads(threads)
    seed_everything(config.seed)
    model = create_model(config.model, **_model_kwargs(config))
    input_size = tuple(model.config["input_size"])
    model.to(device)

    split = split_by_world(dataset.frames, config.val_fraction, config.seed)
    train_set = SegmentationFrames(
        dataset, split.train_ids, input_size, config.augment, config.seed, config.cache
    )
    val_set = SegmentationFrames(dataset, split.val_ids, input_size, None, config.seed, config.cache)
    plain_train = train_set.without_augmentation()
    sampler = DistributedSampler(
        train_set, num_replicas=ctx.world, rank=ctx.rank, shuffle=True, seed=config.seed, drop_last=False
    )
    steps_per_epoch = math.ceil(len(sampler) / config.batch_size)
    total_steps = steps_per_epoch * config.epochs

    net: torch.nn.Module = model
    if ctx.active:
        ids = [device.index] if device.type == "cuda" else None
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    if config.schedule == "onecycle":
        scheduler = torch.optim.lr_scheduler.OneCycleLR(
            optimizer, max_lr=config.lr, total_steps=total_steps, pct_start=0.15
        )
    else:
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=total_steps)

    history: list[dict[str, Any]] = []
    best = {"epoch": None, "val_miou": None}
    start_epoch = 0
    wall_before = 0.0
    if state is not None:
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["torch_rng"])
        history = list(state["history"])
        best = dict(state["best"])
        start_epoch = int(state["epoch"]) + 1
        wall_before = float(state.get("wall_s", 0.0))
        stored_world = state.get("world_size")
        if stored_world is not None and int(stored_world) != ctx.world:
            # Each rank's shard of an epoch and the schedule's length depend on the number of processes:
            # continuing with another count would not be the same run (and one-cycle would overrun).
            raise InputError(
                f"run was trained by {stored_world} processes, resume has {ctx.world}: relaunch with "
                f"{stored_world} in all (e.g. more --nproc-per-node on the nodes that are left)",
                path=out / "last.pt",
                field="WORLD_SIZE",
            )

    lead = ctx.rank == 0
    if lead:
        out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    def metrics(replica_diff: float | None = None) -> dict[str, Any]:
        m = {
            "model": dict(model.config),
            "config": config.to_dict(),
            "split": {
                "source": split.source,
                "train_worlds": list(split.train_worlds),
                "val_worlds": list(split.val_worlds),
                "train_frames": len(split.train_ids),
                "val_frames": len(split.val_ids),
            },
            "target": "weak labels",
            "selection": "val weak-label mIoU" if split.val_ids else "last epoch (no validation worlds)",
            "epochs": history,
            "best": best,
            "budget": {
                "epochs": len(history),
                "frames": len(split.train_ids),
                "frames_seen": len(split.train_ids) * len(history),
                "wall_s": wall_before + time.perf_counter() - t_start,
                "threads": threads,
                "processes": ctx.world,
                "device": str(device),
            },
            "parameters": sum(p.numel() for p in model.parameters()),
        }
        if ctx.active:
            m["ddp"] = {
                "world_size": ctx.world,
                "backend": dist.get_backend(),
                "samples_per_rank_per_epoch": len(sampler),
                "replica_max_abs_diff": replica_diff,
            }
        return m

    for epoch in range(start_epoch, config.epochs):
        t0 = time.perf_counter()
        sampler.set_epoch(epoch)
        train_set.set_epoch(epoch)
        loader = DataLoader(train_set, batch_size=config.batch_size, sampler=sampler, num_workers=0)
        net.train()
        loss_sum, pix_sum = 0.0, 0.0
        bar = None
        if progress and lead:
            from tqdm import tqdm

            bar = tqdm(
                total=steps_per_epoch, desc=f"epoch {epoch + 1}/{config.epochs}", file=sys.stderr, leave=False
            )
        for x, y in loader:
            x, y = x.to(device, non_blocking=True), y.to(device, non_blocking=True)
            logits = net(x)
            # a weighted mean over labelled pixels: a batch whose pixels are all ignored gives 0, not NaN
            loss, n_valid = weighted_cross_entropy(logits, y, config.thin_weight)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            scheduler.step()
            loss_sum += float(loss.detach()) * float(n_valid)
            pix_sum += float(n_valid)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{float(loss.detach()):.4f}")
        if bar is not None:
            bar.close()
        if ctx.active:
            # DDP syncs buffers from rank 0 *before* each forward, so after the last step every rank
            # holds BatchNorm statistics of its own last batch: take rank 0's, so validation and the
            # saved model are the same network on every rank.
            for buf in model.buffers():
                dist.broadcast(buf, src=0)
        if config.bn_frames:
            order = np.random.default_rng([config.seed, epoch, 1]).permutation(len(plain_train))
            recalibrate_batchnorm(
                model, plain_train, order[: config.bn_frames].tolist(), ctx, config.batch_size
            )
        loss_sum, pix_sum = _all_sum([loss_sum, pix_sum], ctx)
        train_loss = loss_sum / max(pix_sum, 1.0)

        val_miou, val_iou = None, None
        if len(val_set):
            val_miou, val_iou = iou_from_confusion(_validate(model, val_set, ctx, config.batch_size))
        record = {
            "epoch": epoch + 1,
            "train_loss": train_loss,
            "val_miou": val_miou,
            "val_iou": val_iou,
            "lr": float(optimizer.param_groups[0]["lr"]),
            "seconds": time.perf_counter() - t0,
        }
        history.append(record)
        improved = best["val_miou"] is None or (val_miou is not None and val_miou > best["val_miou"])
        if val_miou is None:
            improved = True  # no validation: the latest epoch is the selection
        if improved:
            best = {"epoch": epoch + 1, "val_miou": val_miou}
        if lead:
            if improved:
                save_checkpoint(
                    out / "best.pt",
                    model,
                    extra={"epoch": epoch + 1, "val_miou": val_miou, "train_config": config.to_dict()},
                )
            train_state = {
                "epoch": epoch,
                "train_config": config.to_dict(),
                "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "history": history,
                "best": best,
                "wall_s": wall_before + time.perf_counter() - t_start,
                "world_size": ctx.world,
                "optimizer_steps": (epoch + 1) * steps_per_epoch,
            }
            save_checkpoint(out / "last.pt", model, extra={"train_state": train_state})
            _write_json(metrics(), out / "metrics.json")
            _plot_curves(history, out / "curves.png")
            msg = f"epoch {epoch + 1}/{config.epochs}: loss {train_loss:.4f}"
            if val_miou is not None:
                msg += f", val mIoU {val_miou:.4f}"
            if progress:
                print(msg, file=sys.stderr)
        if on_epoch is not None:
            on_epoch(record)

    diff = _replica_diff(model, ctx) if ctx.active else None
    result = metrics(diff)
    if lead:
        _write_json(result, out / "metrics.json")
    return result
