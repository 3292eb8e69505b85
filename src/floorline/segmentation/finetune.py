"""Fine-tuning a trained segmenter on one site's weak labels (issue 11, ``floorline adapt``).

Starting point. ``load_base_model(spec)`` gives a trainable torch model for every ``--base``: a run
folder or ``.pt`` (``models.load_model``), or an exported ``.onnx`` — ``default`` is the bundled
``assets/default_model.onnx``, the only form the bundled model ships in. :func:`model_from_onnx`
rebuilds the architecture from the graph's ``floorline`` metadata and copies the graph's initialisers
into it. The exporter folded every BatchNorm into the convolution before it (``W' = W·γ/σ``, bias
``b' = β − μ·γ/σ``), so the folded weights go into the convolution and the BatchNorm after it becomes
the identity affine map (γ = 1, β = b', running mean 0, running variance 1 − ε). In eval mode that
network computes exactly the graph's function; :func:`model_from_onnx` checks it against
onnxruntime on a random frame and refuses a model that differs.

Training. Because the running statistics of a folded BatchNorm are not the statistics of its input,
and because a site gives a few hundred strongly correlated frames (batch statistics of 8 of them are
a poor estimate), every BatchNorm keeps its running statistics frozen (eval mode) while its affine
parameters and all convolutions train: the standard recipe for fine-tuning on small data. The loss is
the training loss of ``train.py`` (cross-entropy on the weak labels, 255 ignored) plus two guards
against forgetting what the base model knew:

- **L2-SP** (Li, Grandvalet & Davoine 2018, "Explicit inductive bias for transfer learning"):
  ``l2sp/2 · Σ‖w − w₀‖²`` over every trainable parameter, ``w₀`` the base weights. It needs no data,
  costs one pass over the parameters per step, and makes the fine-tune a small move from the base
  rather than a fresh fit to a few hundred frames of one building; it is always on (``l2sp > 0``).
  Plain weight decay (pulling towards 0, which the base weights never were) is off.
- **Replay** (optional, ``replay``): ``replay_per_batch`` frames of another weakly-labelled dataset —
  ideally the base model's own training data, regenerated with ``scripts/train_default_model.sh``'s
  ``collect`` line — are added to every batch, so the gradient keeps seeing the worlds the base
  model was fitted to. It costs training time in proportion and needs that data, hence optional.

Distillation from the base model on the site frames was not chosen: where the site differs, the base
model's outputs are the errors adaptation is meant to remove.

Only weak labels reach the loss (``SegmentationFrames`` reads ``labels/``); nothing here selects a
model: the result is the last step's weights. ``finetune`` can resume: after every epoch it writes
``state_path`` (weights, optimiser, schedule, RNG, history) atomically.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from floorline.errors import InputError
from floorline.segmentation.data import AugmentConfig, SegmentationFrames
from floorline.segmentation.errors import ModelFileError
from floorline.segmentation.losses import weighted_cross_entropy
from floorline.segmentation.models.base import SegmentationModel

# --- the base model ------------------------------------------------------------------------------


def _conv_bn_pairs(model: nn.Module) -> list[tuple[str, str]]:
    """(conv name, batchnorm name) for every Conv2d directly followed by a BatchNorm2d in a Sequential."""
    pairs = []
    for prefix, module in model.named_modules():
        if not isinstance(module, nn.Sequential):
            continue
        children = list(module.named_children())
        for (name_a, a), (name_b, b) in itertools.pairwise(children):
            if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
                base = f"{prefix}." if prefix else ""
                pairs.append((base + name_a, base + name_b))
    return pairs


def model_from_onnx(
    path: str | os.PathLike, *, check: bool = True, tolerance: float = 1e-3
) -> SegmentationModel:
    """A trainable torch model computing the same function as an exported floorline graph.

    See the module docstring for the BatchNorm folding. With ``check`` the torch model and the graph
    are run on one random frame and their logits must agree within ``tolerance`` × max(1, max |logit|),
    else ``ModelFileError``. The model is returned in eval mode.
    """
    import json

    import onnx
    from onnx import numpy_helper

    from floorline.segmentation.export import METADATA_KEY
    from floorline.segmentation.models import model_from_config

    path = Path(path)
    if not path.is_file():
        raise ModelFileError("no such ONNX file", path=path)
    try:
        graph = onnx.load(str(path))
    except Exception as exc:  # onnx raises protobuf's own errors for foreign files
        raise ModelFileError(f"not a readable ONNX model ({exc})", path=path) from exc
    meta = {p.key: p.value for p in graph.metadata_props}
    if METADATA_KEY not in meta:
        raise ModelFileError(
            f"ONNX graph has no {METADATA_KEY!r} metadata (not exported by floorline)", path=path
        )
    info = json.loads(meta[METADATA_KEY])
    model = model_from_config(info["config"])
    weights = {t.name: numpy_helper.to_array(t) for t in graph.graph.initializer}
    state = model.state_dict()
    new: dict[str, torch.Tensor] = {}
    prefix = "model."  # the exported module is DeployModule(model)
    folded = {}
    for conv, bn in _conv_bn_pairs(model):
        folded[conv] = bn
    for conv, bn in folded.items():
        w = weights.get(f"{prefix}{conv}.weight")
        b = weights.get(f"{prefix}{conv}.weight_bias")
        if w is None or b is None:
            raise ModelFileError(f"graph lacks the folded weights of {conv}", path=path)
        mod = model.get_submodule(bn)
        new[f"{conv}.weight"] = torch.from_numpy(np.array(w))
        new[f"{bn}.weight"] = torch.ones(mod.num_features)
        new[f"{bn}.bias"] = torch.from_numpy(np.array(b))
        new[f"{bn}.running_mean"] = torch.zeros(mod.num_features)
        new[f"{bn}.running_var"] = torch.full((mod.num_features,), 1.0 - mod.eps)
        new[f"{bn}.num_batches_tracked"] = torch.zeros((), dtype=torch.long)
    for key in state:
        if key in new:
            continue
        arr = weights.get(prefix + key)
        if arr is None:
            raise ModelFileError(f"graph has no initialiser for {key}", path=path)
        new[key] = torch.from_numpy(np.array(arr))
    for key, value in new.items():
        if tuple(value.shape) != tuple(state[key].shape):
            raise ModelFileError(
                f"{key}: graph shape {tuple(value.shape)} does not fit the model's {tuple(state[key].shape)}",
                path=path,
            )
    model.load_state_dict(new, strict=True)
    model.eval()
    if check:
        diff, bound = _compare_with_graph(model, path, info.get("image_size", [640, 480]), tolerance)
        if diff > bound:
            raise ModelFileError(
                f"rebuilt torch model differs from the graph by {diff:.3g} logits (allowed {bound:.3g})",
                path=path,
            )
    return model


def _compare_with_graph(
    model: SegmentationModel, path: Path, image_size: Sequence[int], tolerance: float
) -> tuple[float, float]:
    from floorline.segmentation.export import DeployModule, run_onnx_logits

    w, h = int(image_size[0]), int(image_size[1])
    frame = torch.randint(0, 256, (1, h, w, 3), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    with torch.inference_mode():
        ref = DeployModule(model).eval()(frame)[0].numpy()
    got = run_onnx_logits(path, frame.numpy())
    return float(np.max(np.abs(got - ref))), tolerance * max(1.0, float(np.max(np.abs(ref))))


def load_base_model(spec: str | os.PathLike) -> SegmentationModel:
    """A trainable model for ``--base``: ``default``, a ``.onnx``, a run folder or a ``.pt``."""
    from floorline.segmentation.models import load_model
    from floorline.segmentation.runtime import DEFAULT_MODEL_PATH

    text = os.fspath(spec)
    if text == "default":
        return model_from_onnx(DEFAULT_MODEL_PATH)
    if text.lower().endswith(".onnx"):
        return model_from_onnx(text)
    if not Path(text).exists():
        raise ModelFileError(
            "no such base model (expected 'default', a .onnx, a run folder or a .pt)", path=text
        )
    return load_model(text)


# --- fine-tuning --------------------------------------------------------------------------------


@dataclass(frozen=True)
class FinetuneConfig:
    """What a fine-tune does.

    Attributes:
        epochs: passes over the site's training frames.
        batch_size: site frames per step.
        lr: peak AdamW learning rate (cosine decay after a linear warm-up over the first 10 % of steps).
        l2sp: weight of the L2-SP penalty ``l2sp/2 · Σ‖w − w₀‖²`` (see the module docstring).
        replay_per_batch: replay frames added to each step (used only when a replay set is given).
        augment: augmentation of the site frames and the replay frames (None: none).
        seed: data order, augmentation and replay draws.
        threads: torch intra-op threads (None: torch's default).
        thin_weight: loss weight of the pixels of thin foreground columns (``segmentation.losses``);
            1 is plain cross-entropy.
    """

    epochs: int = 6
    batch_size: int = 8
    lr: float = 1e-3
    l2sp: float = 0.01
    replay_per_batch: int = 4
    augment: AugmentConfig | None = field(default_factory=AugmentConfig)
    seed: int = 0
    threads: int | None = None
    thin_weight: float = 1.0

    def validate(self) -> None:
        if not (self.thin_weight >= 1 and math.isfinite(self.thin_weight)):
            raise InputError(f"must be a finite number ≥ 1, got {self.thin_weight}", field="thin_weight")
        if self.epochs < 1:
            raise InputError(f"must be ≥ 1, got {self.epochs}", field="epochs")
        if self.batch_size < 1:
            raise InputError(f"must be ≥ 1, got {self.batch_size}", field="batch_size")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise InputError(f"must be a positive number, got {self.lr}", field="lr")
        if not (self.l2sp >= 0 and math.isfinite(self.l2sp)):
            raise InputError(f"must be ≥ 0, got {self.l2sp}", field="l2sp")
        if self.replay_per_batch < 0:
            raise InputError(f"must be ≥ 0, got {self.replay_per_batch}", field="replay_per_batch")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"must be ≥ 1, got {self.threads}", field="threads")
        if self.augment is not None:
            self.augment.validate()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class FinetuneResult:
    """What a fine-tune did: per-epoch records, steps, frames seen and wall seconds (all runs together)."""

    history: list[dict[str, Any]]
    steps: int
    site_frames: int
    replay_frames: int
    frames_seen: int
    wall_s: float
    l2sp_distance: float  # ‖w − w₀‖ at the end, over all trainable parameters

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def freeze_batchnorm(model: nn.Module) -> None:
    """Train mode for everything except the BatchNorms, which keep their running statistics."""
    model.train()
    for m in model.modules():
        if isinstance(m, nn.modules.batchnorm._BatchNorm):
            m.eval()


def _lr_factor(step: int, total: int) -> float:
    warm = max(1, round(0.1 * total))
    if step < warm:
        return (step + 1) / warm
    t = (step - warm) / max(1, total - warm)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, t)))


def _save_state(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def finetune(
    model: SegmentationModel,
    site: SegmentationFrames,
    config: FinetuneConfig,
    *,
    replay: SegmentationFrames | None = None,
    state_path: str | os.PathLike | None = None,
    progress: bool = True,
    on_step: Callable[[int], None] | None = None,
) -> FinetuneResult:
    """Fine-tune ``model`` in place on ``site`` (augmented weak-labelled frames at its working size).

    Args:
        model: the base model; its weights at entry are the L2-SP anchor ``w₀``.
        site: the site's training frames (``SegmentationFrames`` with ``config.augment``).
        config: the schedule and the guards.
        replay: frames of another dataset mixed into every step (``config.replay_per_batch`` of them).
        state_path: where the per-epoch state goes; an existing one of the same config is resumed
            (its anchor is stored with it, so a resumed run keeps the original base weights).
        progress: a tqdm bar over all steps on stderr.
        on_step: called with the global step number after each step (e.g. an outer progress bar).
    """
    config.validate()
    if len(site) == 0:
        raise InputError("no site frames to fine-tune on")
    if config.threads is not None:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    params = [p for p in model.parameters() if p.requires_grad]
    anchor = [p.detach().clone() for p in params]
    n_site = len(site)
    steps_per_epoch = math.ceil(n_site / config.batch_size)
    total = steps_per_epoch * config.epochs
    use_replay = replay is not None and len(replay) > 0 and config.replay_per_batch > 0
    optimizer = torch.optim.AdamW(params, lr=config.lr, weight_decay=0.0)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: _lr_factor(s, total))
    history: list[dict[str, Any]] = []
    start_epoch, wall_before = 0, 0.0
    state_file = Path(state_path) if state_path is not None else None
    if state_file is not None and state_file.is_file():
        state = torch.load(state_file, map_location="cpu", weights_only=True)
        if state.get("config") != config.to_dict() or state.get("site_frames") != n_site:
            raise InputError(
                "cannot resume: the fine-tune state was written with other settings or site frames",
                path=state_file,
            )
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["torch_rng"])
        anchor = [a.clone() for a in state["anchor"]]
        history = list(state["history"])
        start_epoch = int(state["epoch"]) + 1
        wall_before = float(state["wall_s"])

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=total, initial=start_epoch * steps_per_epoch, desc="fine-tune", unit="step", file=sys.stderr
        )
    t_start = time.perf_counter()
    step = start_epoch * steps_per_epoch
    try:
        for epoch in range(start_epoch, config.epochs):
            t0 = time.perf_counter()
            site.set_epoch(epoch)
            order = np.random.default_rng([config.seed, epoch]).permutation(n_site)
            replay_rng = np.random.default_rng([config.seed, epoch, 1])
            if use_replay:
                replay.set_epoch(epoch)
            freeze_batchnorm(model)
            ce_sum, pen_sum, n_steps = 0.0, 0.0, 0
            for start in range(0, n_site, config.batch_size):
                items = [site[int(i)] for i in order[start : start + config.batch_size]]
                if use_replay:
                    picks = replay_rng.integers(0, len(replay), config.replay_per_batch)
                    items += [replay[int(i)] for i in picks]
                x = torch.stack([it[0] for it in items])
                y = torch.stack([it[1] for it in items])
                logits = model(x)
                ce, _ = weighted_cross_entropy(logits, y, config.thin_weight)
                pen = torch.zeros(())
                if config.l2sp > 0:
                    pen = 0.5 * config.l2sp * sum(((p - a) ** 2).sum() for p, a in zip(params, anchor))
                loss = ce + pen
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                scheduler.step()
                ce_sum += float(ce.detach())
                pen_sum += float(pen.detach())
                n_steps += 1
                step += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(ce=f"{float(ce.detach()):.4f}")
                if on_step is not None:
                    on_step(step)
            history.append(
                {
                    "epoch": epoch + 1,
                    "cross_entropy": ce_sum / max(n_steps, 1),
                    "l2sp_penalty": pen_sum / max(n_steps, 1),
                    "lr_end": float(optimizer.param_groups[0]["lr"]),
                    "seconds": time.perf_counter() - t0,
                }
            )
            if state_file is not None:
                _save_state(
                    state_file,
                    {
                        "config": config.to_dict(),
                        "site_frames": n_site,
                        "epoch": epoch,
                        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
                        "optimizer": optimizer.state_dict(),
                        "scheduler": scheduler.state_dict(),
                        "torch_rng": torch.get_rng_state(),
                        "anchor": anchor,
                        "history": history,
                        "wall_s": wall_before + time.perf_counter() - t_start,
                    },
                )
    finally:
        if bar is not None:
            bar.close()
    model.eval()
    with torch.no_grad():
        dist2 = sum(float(((p - a) ** 2).sum()) for p, a in zip(params, anchor))
    return FinetuneResult(
        history=history,
        steps=total,
        site_frames=n_site,
        replay_frames=len(replay) if use_replay else 0,
        frames_seen=config.epochs
        * (n_site + (steps_per_epoch * config.replay_per_batch if use_replay else 0)),
        wall_s=wall_before + time.perf_counter() - t_start,
        l2sp_distance=math.sqrt(dist2),
    )
