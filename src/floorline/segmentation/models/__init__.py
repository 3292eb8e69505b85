"""The model registry and checkpoints.

``create_model(name, width=1.0, input_size=None)`` builds ``segnet``, ``unet``, ``fcn32s`` or ``fast``
(``input_size`` = (width, height) in pixels of the model's working resolution; each architecture has a
default). Every model follows ``base.SegmentationModel``'s contract: (B, 3, H, W) float RGB in [0, 1]
in, (B, 2, H, W) logits at the same size out.

A checkpoint is a ``.pt`` file holding ``{"format", "version", "config", "state_dict", "extra"}``:
``config`` is ``model.config`` (enough to rebuild the architecture), ``extra`` whatever the trainer
wants to keep (epoch, metrics, optimizer state) as plain types and tensors, loaded with
``weights_only=True`` so a checkpoint cannot run code. A run folder stands for its ``best.pt`` (else
its ``model.pt``, else its ``last.pt``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from floorline.segmentation import MODEL_NAMES
from floorline.segmentation.errors import ModelFileError, SegmentationInputError, UnknownModelError
from floorline.segmentation.models.base import NUM_CLASSES, SegmentationModel
from floorline.segmentation.models.fast import FastFloorNet
from floorline.segmentation.models.fcn32s import FCN32s
from floorline.segmentation.models.segnet import SegNet
from floorline.segmentation.models.unet import UNet

REGISTRY: dict[str, type[SegmentationModel]] = {
    "segnet": SegNet,
    "unet": UNet,
    "fcn32s": FCN32s,
    "fast": FastFloorNet,
}
assert tuple(REGISTRY) == MODEL_NAMES

CHECKPOINT_FORMAT = "floorline.segmentation.checkpoint"
CHECKPOINT_VERSION = 1
RUN_FOLDER_FILES = ("best.pt", "model.pt", "last.pt")
_KWARGS = ("width", "input_size", "head")
#: Options only some architectures take.
_ONLY = {"head": ("fast",)}


def create_model(name: str, **kw: Any) -> SegmentationModel:
    """A freshly initialised model; ``kw`` may hold ``width`` and ``input_size`` (width, height)."""
    key = str(name).strip().lower()
    if key not in REGISTRY:
        raise UnknownModelError(
            f"unknown model {name!r}; valid names: {', '.join(MODEL_NAMES)}", field="model"
        )
    unknown = sorted(set(kw) - set(_KWARGS))
    if unknown:
        raise SegmentationInputError(
            f"unknown model option(s) {', '.join(unknown)} for {key!r}; valid: {', '.join(_KWARGS)}"
        )
    for opt, archs in _ONLY.items():
        if opt in kw and key not in archs:
            raise SegmentationInputError(f"option {opt!r} applies only to {', '.join(archs)}, not {key!r}")
    return REGISTRY[key](**kw)


def model_from_config(config: dict[str, Any]) -> SegmentationModel:
    """Rebuild an architecture from ``model.config``."""
    if not isinstance(config, dict) or "name" not in config:
        raise SegmentationInputError(f"a model config needs a 'name', got {config!r}", field="config")
    kw = {k: v for k, v in config.items() if k != "name"}
    if config["name"] == "fast":
        kw.setdefault("head", "pixel")  # checkpoints from before the column head have no "head"
    return create_model(config["name"], **kw)


def save_checkpoint(path: str | os.PathLike, model: SegmentationModel, extra: dict | None = None) -> Path:
    """Write ``model``'s config and weights (and ``extra``) to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": dict(model.config),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "extra": {} if extra is None else extra,
    }
    # write beside the target and rename, so a reader never sees half a checkpoint
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """The ``.pt`` file a path stands for: the file itself, or a run folder's best.pt / model.pt."""
    path = Path(path)
    if path.is_dir():
        for name in RUN_FOLDER_FILES:
            if (path / name).is_file():
                return path / name
        raise ModelFileError(f"run folder has no {' or '.join(RUN_FOLDER_FILES)}", path=path)
    if not path.exists():
        raise ModelFileError("no such model file or run folder", path=path)
    return path


def load_checkpoint(path: str | os.PathLike) -> tuple[SegmentationModel, dict[str, Any]]:
    """Load a checkpoint (file or run folder): the model in eval mode, and the whole checkpoint dict."""
    file = resolve_checkpoint(path)
    try:
        ckpt = torch.load(file, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelFileError(f"not a readable checkpoint ({reason[:200]})", path=file) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ModelFileError("not a floorline segmentation checkpoint (no format marker)", path=file)
    if ckpt.get("version") != CHECKPOINT_VERSION:
        raise ModelFileError(
            f"checkpoint version {ckpt.get('version')!r} is not supported (expected {CHECKPOINT_VERSION})",
            path=file,
        )
    for key in ("config", "state_dict"):
        if key not in ckpt:
            raise ModelFileError(f"checkpoint has no {key!r}", path=file)
    try:
        model = model_from_config(ckpt["config"])
    except SegmentationInputError as exc:
        raise ModelFileError(f"bad model config: {exc}", path=file) from exc
    try:
        model.load_state_dict(ckpt["state_dict"], strict=True)
    except (RuntimeError, TypeError, AttributeError) as exc:
        detail = " ".join(str(exc).split())
        raise ModelFileError(
            f"weights do not fit {model.name} (width {model.width}): {detail[:300]}", path=file
        ) from exc
    model.eval()
    return model, ckpt


def load_model(path: str | os.PathLike) -> SegmentationModel:
    """The model of a checkpoint file or run folder, in eval mode."""
    return load_checkpoint(path)[0]


__all__ = [
    "MODEL_NAMES",
    "NUM_CLASSES",
    "REGISTRY",
    "SegmentationModel",
    "create_model",
    "load_checkpoint",
    "load_model",
    "model_from_config",
    "resolve_checkpoint",
    "save_checkpoint",
]
