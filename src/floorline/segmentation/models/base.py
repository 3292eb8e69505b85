"""The contract every segmentation network keeps, and the layers they share.

``SegmentationModel.forward(x)``: ``x`` is a (B, 3, H, W) float RGB batch in [0, 1] at any size; the
model resizes it to its own working resolution ``config["input_size"]`` (width, height in pixels),
normalises it with the ImageNet mean and standard deviation, runs the network and returns (B, 2, H, W)
logits at the size of ``x`` (class 0 = non-drivable, 1 = drivable), upsampled bilinearly where the
network's output is coarser. Keeping the resize and the normalisation inside the model means the
trainer, the torch runtime and the exported ONNX graph all see exactly the same function.

``model.config`` is the constructor's arguments as plain JSON types (``name``, ``width``,
``input_size``); ``create_model(**model.config)`` rebuilds the architecture for a checkpoint.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from floorline.segmentation.errors import SegmentationInputError

NUM_CLASSES = 2
# ImageNet statistics: the usual choice, and harmless for networks trained from scratch.
_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def scaled(channels: int, width: float, minimum: int = 4) -> int:
    """``channels`` scaled by the width multiplier, rounded, at least ``minimum``."""
    return max(minimum, round(channels * width))


def resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Resize a (B, C, H, W) batch to ``size`` = (height, width).

    An exact integer downscale is an average over each block (area resampling, no aliasing of fine
    floor textures); any other size is bilinear. Both export to plain ONNX operators.
    """
    h, w = x.shape[-2:]
    th, tw = size
    if (h, w) == (th, tw):
        return x
    if h % th == 0 and w % tw == 0 and h // th == w // tw and h > th:
        k = h // th
        return F.avg_pool2d(x, kernel_size=k, stride=k)
    return F.interpolate(x, size=(th, tw), mode="bilinear", align_corners=False)


def conv_bn_relu(cin: int, cout: int, kernel: int = 3, stride: int = 1) -> nn.Sequential:
    """Conv (no bias: the batch norm has one) + BatchNorm + ReLU, 'same' padding."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride=stride, padding=kernel // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def check_input_size(input_size: Any, multiple: int, name: str) -> tuple[int, int]:
    """Validate ``input_size`` = (width, height) in pixels, each a positive multiple of ``multiple``."""
    try:
        w, h = (int(v) for v in input_size)
    except (TypeError, ValueError):
        raise SegmentationInputError(
            f"expected (width, height) in pixels, got {input_size!r}", field="input_size"
        ) from None
    if w <= 0 or h <= 0 or w % multiple or h % multiple:
        raise SegmentationInputError(
            f"{name} needs a width and height that are positive multiples of {multiple}, got {w}x{h}",
            field="input_size",
        )
    return w, h


def check_width(width: Any) -> float:
    try:
        value = float(width)
    except (TypeError, ValueError):
        raise SegmentationInputError(f"expected a number, got {width!r}", field="width") from None
    if not (0.0 < value <= 4.0):
        raise SegmentationInputError(f"the width multiplier must be in (0, 4], got {value}", field="width")
    return value


class SegmentationModel(nn.Module, abc.ABC):
    """Base class: resize + normalise, ``forward_logits`` at the working size, upsample back."""

    name: ClassVar[str]
    size_multiple: ClassVar[int] = 1
    default_input_size: ClassVar[tuple[int, int]] = (640, 480)
    #: True when the logits are discontinuous in the input by design: max-unpooling puts each value
    #: at its window's argmax, so where two activations nearly tie, float rounding moves the value to
    #: a neighbouring pixel. Two runtimes then agree on nearly all logits but not on every one.
    index_sensitive: ClassVar[bool] = False

    def __init__(self, width: float = 1.0, input_size: tuple[int, int] | None = None) -> None:
        super().__init__()
        self.width = check_width(width)
        size = self.default_input_size if input_size is None else input_size
        self.input_w, self.input_h = check_input_size(size, self.size_multiple, self.name)
        self.config: dict[str, Any] = {
            "name": self.name,
            "width": self.width,
            "input_size": [self.input_w, self.input_h],
        }
        # Not persistent: constants of the architecture, not learned state.
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)

    @abc.abstractmethod
    def forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        """Logits for a normalised batch at the working size; any output resolution."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 4 or x.shape[1] != 3:
            raise SegmentationInputError(f"expected a (B, 3, H, W) batch, got shape {tuple(x.shape)}")
        out_size = (x.shape[-2], x.shape[-1])
        z = resize(x, (self.input_h, self.input_w))
        z = (z - self.mean) / self.std
        logits = self.forward_logits(z)
        if logits.shape[-2:] != out_size:
            logits = F.interpolate(logits, size=out_size, mode="bilinear", align_corners=False)
        return logits

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
