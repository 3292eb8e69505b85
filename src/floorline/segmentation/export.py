"""ONNX export of a segmentation model, checked against torch.

The exported graph is the whole deployed function, so the runtime only feeds camera frames:

- input ``image``: uint8, shape (1, H, W, 3), RGB as the camera gives it (H×W = the ``input_size``
  of the export, 480×640 by default);
- outputs ``logits``: float32 (1, 2, H, W) and ``mask``: uint8 (1, H, W), 1 = drivable, 0 = not
  (the argmax of the logits).

Inside: cast and scale to [0, 1], HWC → CHW, then the model itself (its resize to the working size,
normalisation, network and bilinear upsampling of the logits back to H×W). ``DeployModule`` is that
function in torch; the torch runtime runs the same module, so both backends compute the same thing.

The exporter is torch's dynamo exporter (``torch.onnx.export(..., dynamo=True)``): SegNet's
max-unpooling exports there and runs in onnxruntime, where the legacy TorchScript exporter fails. The
weights are stored inside the one ``.onnx`` file; the model's ``config`` and the export's image size
are kept in the ONNX metadata under ``floorline``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from floorline.segmentation.errors import ExportError, SegmentationInputError
from floorline.segmentation.models.base import SegmentationModel

DEFAULT_IMAGE_SIZE = (640, 480)  # (width, height) of the exported graph's input, pixels
METADATA_KEY = "floorline"
INPUT_NAME = "image"
OUTPUT_NAMES = ("logits", "mask")


class DeployModule(nn.Module):
    """uint8 (B, H, W, 3) RGB frames -> (logits (B, 2, H, W) float, mask (B, H, W) uint8)."""

    def __init__(self, model: SegmentationModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = image.permute(0, 3, 1, 2).to(torch.float32) * (1.0 / 255.0)
        logits = self.model(x)
        return logits, logits.argmax(dim=1).to(torch.uint8)


def _check_size(input_size: Any) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in input_size)
    except (TypeError, ValueError):
        raise SegmentationInputError(
            f"expected (width, height) in pixels, got {input_size!r}", field="input_size"
        ) from None
    if w < 8 or h < 8:
        raise SegmentationInputError(f"image size {w}x{h} is too small", field="input_size")
    from floorline.segmentation.train import MAX_SIZE_PIXELS, MAX_SIZE_SIDE

    if max(w, h) > MAX_SIZE_SIDE or w * h > MAX_SIZE_PIXELS:
        # Checked before the example frame is allocated (100000x100000 asked for 30 GB).
        raise SegmentationInputError(
            f"image size {w}x{h} is too large (at most {MAX_SIZE_SIDE} px a side, {MAX_SIZE_PIXELS} px in all)",
            field="input_size",
        )
    return w, h


def export_onnx(
    model: SegmentationModel,
    path: str | os.PathLike,
    input_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    *,
    check: bool = True,
    tolerance: float = 1e-3,
    seed: int = 0,
) -> float:
    """Export ``model`` to ``path`` for frames of ``input_size`` = (width, height) pixels.

    Returns the largest absolute difference between the ONNX and the torch logits on a random frame
    (0.0 when ``check`` is False). Raises ``ExportError`` when that difference exceeds ``tolerance``
    times max(1, largest |logit|): float32 convolutions reorder sums, so the bound is relative. For an
    ``index_sensitive`` model (SegNet: max-unpooling follows each window's argmax, so a near-tie that
    rounds the other way moves a value by a pixel; measured on a trained SegNet at width 0.25, torch
    float32 against torch float64 differs by up to 0.17 logit) the bound applies to the 99th
    percentile of the differences instead, and 99.9 % of the pixels must get the same class.
    ``input_size`` is the size of the camera frames the graph accepts; the model's own working size
    (``model.config["input_size"]``) is applied inside the graph.
    """
    w, h = _check_size(input_size)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    was_training = model.training
    model.eval()
    module = DeployModule(model).eval()
    gen = torch.Generator().manual_seed(seed)
    example = torch.randint(0, 256, (1, h, w, 3), dtype=torch.uint8, generator=gen)
    # The exporter's registry logs one line per torchvision op it skips; floorline never uses
    # torchvision (not a dependency), so those lines are noise.
    registry_log = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registry_log.level
    registry_log.setLevel(logging.ERROR)
    try:
        # The exporter prints progress and raises third-party warnings: keep stdout clean for --json.
        with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
            warnings.simplefilter("ignore")
            program = torch.onnx.export(
                module,
                (example,),
                dynamo=True,
                input_names=[INPUT_NAME],
                output_names=list(OUTPUT_NAMES),
                verbose=False,
            )
        if program is None:
            raise ExportError(f"the ONNX exporter returned no program for {model.name}")
        program.model.metadata_props[METADATA_KEY] = json.dumps(
            {"config": model.config, "image_size": [w, h], "parameters": model.num_parameters()}
        )
        tmp = path.with_name(f".{path.name}.tmp")
        program.save(tmp, external_data=False)
        os.replace(tmp, path)
        if not check:
            return 0.0
        frame = torch.randint(0, 256, (1, h, w, 3), dtype=torch.uint8, generator=gen)
        with torch.inference_mode():
            ref = module(frame)[0].numpy()
    finally:
        registry_log.setLevel(level)
        model.train(was_training)
    got = run_onnx_logits(path, frame.numpy())
    err = np.abs(got - ref)
    diff = float(np.max(err))
    bound = tolerance * max(1.0, float(np.max(np.abs(ref))))
    if not np.isfinite(diff):
        raise ExportError(f"{path}: ONNX logits are not finite for {model.name}")
    if model.index_sensitive:
        p99 = float(np.percentile(err, 99))
        agree = float(np.mean(got.argmax(axis=1) == ref.argmax(axis=1)))
        if p99 > bound or agree < 0.999:
            raise ExportError(
                f"{path}: ONNX logits differ from torch by {p99:.3g} at the 99th percentile (allowed "
                f"{bound:.3g}; max {diff:.3g}) and {100 * agree:.2f} % of pixels agree (need 99.9 %) "
                f"for {model.name}"
            )
    elif diff > bound:
        raise ExportError(
            f"{path}: ONNX logits differ from torch by {diff:.3g} (allowed {bound:.3g}) for {model.name}"
        )
    return diff


def run_onnx_logits(path: str | os.PathLike, frame: np.ndarray, threads: int = 2) -> np.ndarray:
    """The ``logits`` output of an exported graph for one uint8 (1, H, W, 3) frame."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    session = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    return session.run([OUTPUT_NAMES[0]], {INPUT_NAME: frame})[0]
