"""``fast``: a real-time floor segmenter for two CPU cores (our design).

The task is easy in content and hard in timing: two classes and, per image column, one boundary
between the floor below and everything above. So the network works at a low resolution (default
320×240, an exact 2× area downscale of a 640×480 frame done inside the model) and spends its
capacity where the boundary is decided:

- a learning-to-downsample front (Fast-SCNN's idea): a 3×3 stride-2 convolution and two stride-2
  depthwise-separable convolutions take the image to 1/8 cheaply;
- a body of MobileNetV2 inverted-residual blocks at 1/8, 1/16 and 1/32;
- context that matches the geometry: a global-average branch (scene lighting, floor colour) and a
  column branch (the mean over each column's rows, broadcast back down the column), so every pixel
  knows what the rest of its column looks like — the column is where the single boundary lives;
- a light decoder: bilinear upsampling with the skip features of each scale added after a 1×1
  projection, a depthwise-separable refinement per scale, back to 1/2 of the working size;
- a column head (default): per column, a softmax over "the boundary is at row v" for every row plus
  "no boundary in view", whose cumulative sum is P(drivable) (:func:`column_logits`): the predicted
  mask is column-wise free space by construction, as the task's ground truth is (StixelNet's idea in
  a segmentation output); ``head="pixel"`` is the plain 1×1 per-pixel classifier instead. The base
  class upsamples the logits bilinearly to the frame.

Width 1.0 has 0.375 M parameters (1.5: 0.82 M); ``width`` scales every channel count.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from floorline.segmentation.errors import SegmentationInputError
from floorline.segmentation.models.base import NUM_CLASSES, SegmentationModel, conv_bn_relu, scaled

#: Output heads: ``column`` (default) models each column's boundary row (see :func:`column_logits`);
#: ``pixel`` classifies every pixel independently.
HEADS = ("column", "pixel")


class DSConv(nn.Sequential):
    """Depthwise 3×3 (+BN+ReLU) then pointwise 1×1 (+BN+ReLU)."""

    def __init__(self, cin: int, cout: int, stride: int = 1) -> None:
        super().__init__(
            nn.Conv2d(cin, cin, 3, stride=stride, padding=1, groups=cin, bias=False),
            nn.BatchNorm2d(cin),
            nn.ReLU(inplace=True),
            nn.Conv2d(cin, cout, 1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1×1 expand, 3×3 depthwise (stride), 1×1 linear projection, residual."""

    def __init__(self, cin: int, cout: int, stride: int = 1, expand: int = 4) -> None:
        super().__init__()
        hidden = cin * expand
        self.residual = stride == 1 and cin == cout
        self.body = nn.Sequential(
            conv_bn_relu(cin, hidden, kernel=1),
            nn.Conv2d(hidden, hidden, 3, stride=stride, padding=1, groups=hidden, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, cout, 1, bias=False),
            nn.BatchNorm2d(cout),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.body(x)
        return x + y if self.residual else y


def _up(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


class FastFloorNet(SegmentationModel):
    name = "fast"
    default_input_size = (320, 240)

    def __init__(
        self, width: float = 1.0, input_size: tuple[int, int] | None = None, head: str = "column"
    ) -> None:
        super().__init__(width, input_size)
        if head not in HEADS:
            raise SegmentationInputError(f"unknown head {head!r}; valid: {', '.join(HEADS)}", field="head")
        self.head = head
        self.config["head"] = head
        c2, c4, c8, c16, c32 = (scaled(c, self.width) for c in (16, 32, 48, 64, 96))
        d = scaled(32, self.width)  # decoder width at 1/4 and coarser
        self.stem = conv_bn_relu(3, c2, stride=2)  # 1/2
        self.down4 = DSConv(c2, c4, stride=2)  # 1/4
        self.down8 = DSConv(c4, c8, stride=2)  # 1/8
        self.stage8 = nn.Sequential(InvertedResidual(c8, c8), InvertedResidual(c8, c8))
        self.stage16 = nn.Sequential(
            InvertedResidual(c8, c16, stride=2), InvertedResidual(c16, c16), InvertedResidual(c16, c16)
        )
        self.stage32 = nn.Sequential(
            InvertedResidual(c16, c32, stride=2), InvertedResidual(c32, c32), InvertedResidual(c32, c32)
        )
        self.global_ctx = nn.Conv2d(c32, c32, 1)
        self.column_ctx = nn.Conv2d(c32, c32, 1)
        self.lat32 = conv_bn_relu(c32, d, kernel=1)
        self.lat16 = nn.Conv2d(c16, d, 1)
        self.lat8 = nn.Conv2d(c8, d, 1)
        self.lat4 = nn.Conv2d(c4, d, 1)
        self.lat2 = nn.Conv2d(c2, c2, 1)
        self.ref16 = DSConv(d, d)
        self.ref8 = DSConv(d, d)
        self.ref4 = DSConv(d, c2)
        self.ref2 = DSConv(c2, c2)
        if head == "pixel":
            self.classifier = nn.Conv2d(c2, NUM_CLASSES, 1)
        else:
            # one boundary score per pixel, and per column the score of "no boundary in view"
            self.classifier = nn.Conv2d(c2, 1, 1)
            self.top_bin = nn.Conv2d(c2, 1, 1)

    def forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        x2 = self.stem(x)
        x4 = self.down4(x2)
        x8 = self.stage8(self.down8(x4))
        x16 = self.stage16(x8)
        x32 = self.stage32(x16)
        # context: the whole image, and the whole of each column, added back to every pixel
        x32 = x32 + self.global_ctx(x32.mean(dim=(2, 3), keepdim=True))
        x32 = x32 + self.column_ctx(x32.mean(dim=2, keepdim=True))
        y = self.lat32(x32)
        y = self.ref16(_up(y, x16) + self.lat16(x16))
        y = self.ref8(_up(y, x8) + self.lat8(x8))
        y = self.ref4(_up(y, x4) + self.lat4(x4))
        y = self.ref2(_up(y, x2) + self.lat2(x2))
        if self.head == "pixel":
            return self.classifier(y)
        return column_logits(self.classifier(y), self.top_bin(y.mean(dim=2, keepdim=True)))


def column_logits(scores: torch.Tensor, top: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Two-class logits whose mask is column-wise free space by construction.

    ``scores`` (B, 1, h, w) are per-row scores of "the boundary is at this row" and ``top`` (B, 1, 1, w)
    the score of "no boundary in view" (free to the top). A softmax over those h + 1 bins per column is
    the distribution of the boundary row b; a pixel at row v is drivable iff b < v (rows at and above the
    boundary are not), so P(drivable at v) is the cumulative sum of the bins up to v. The logits are
    ``[log(1 − p), log p]``: their softmax is exactly (1 − p, p), so the usual cross-entropy on pixels
    (ignoring 255) trains the boundary distribution, and every mask this head can produce has one
    drivable run at the bottom of each column, the shape of the ground truth and of the weak labels.
    """
    bins = torch.softmax(torch.cat([top, scores], dim=2), dim=2)
    p = torch.cumsum(bins, dim=2)[:, :, :-1].clamp(eps, 1.0 - eps)
    return torch.cat([torch.log1p(-p), torch.log(p)], dim=1)
