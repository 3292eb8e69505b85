"""FCN-32s (Long, Shelhamer & Darrell 2015) on a VGG16-style backbone.

The 13 VGG16 convolutions (3×3 + BatchNorm + ReLU, so it trains from scratch without ImageNet
weights) and 5 max-poolings (ceil mode, so any size works), the convolutionalised fully connected
layers fc6 (7×7, 4096 channels) and fc7 (1×1, 4096) with dropout, a 1×1 classifier to the 2 classes,
and one learned 32× upsampling: a stride-32 transposed convolution with a 64×64 kernel initialised to
bilinear interpolation, cropped to the input. Padding 16 aligns the upsampled grid with the input
pixels (as a stride-2 bilinear deconvolution with kernel 4 and padding 1 does). ``width`` scales every
channel count, fc6/fc7 included; width 1.0 has 134.3 M parameters.
"""

from __future__ import annotations

import torch
from torch import nn

from floorline.segmentation.models.base import NUM_CLASSES, SegmentationModel, conv_bn_relu, scaled

_BACKBONE = ((64, 64), (128, 128), (256, 256, 256), (512, 512, 512), (512, 512, 512))
_FC = 4096
_STRIDE = 32


def bilinear_kernel(channels: int, size: int) -> torch.Tensor:
    """(channels, channels, size, size) weights of a per-channel bilinear upsampling deconvolution."""
    factor = (size + 1) // 2
    center = factor - 1 if size % 2 == 1 else factor - 0.5
    og = torch.arange(size, dtype=torch.float64)
    filt1d = 1.0 - (og - center).abs() / factor
    filt = (filt1d[:, None] * filt1d[None, :]).float()
    weight = torch.zeros(channels, channels, size, size)
    for c in range(channels):
        weight[c, c] = filt
    return weight


class FCN32s(SegmentationModel):
    name = "fcn32s"

    def __init__(self, width: float = 1.0, input_size: tuple[int, int] | None = None) -> None:
        super().__init__(width, input_size)
        layers: list[nn.Module] = []
        cin = 3
        for block in _BACKBONE:
            for c in block:
                layers.append(conv_bn_relu(cin, scaled(c, self.width)))
                cin = scaled(c, self.width)
            layers.append(nn.MaxPool2d(2, stride=2, ceil_mode=True))
        self.backbone = nn.Sequential(*layers)
        fc = scaled(_FC, self.width)
        self.fc = nn.Sequential(
            nn.Conv2d(cin, fc, kernel_size=7, padding=3),
            nn.ReLU(inplace=True),
            nn.Dropout2d(0.5),
            nn.Conv2d(fc, fc, kernel_size=1),
            nn.ReLU(inplace=True),
            nn.Dropout2d(0.5),
        )
        self.score = nn.Conv2d(fc, NUM_CLASSES, kernel_size=1)
        self.upscore = nn.ConvTranspose2d(
            NUM_CLASSES,
            NUM_CLASSES,
            kernel_size=2 * _STRIDE,
            stride=_STRIDE,
            padding=_STRIDE // 2,
            bias=False,
        )
        with torch.no_grad():
            self.upscore.weight.copy_(bilinear_kernel(NUM_CLASSES, 2 * _STRIDE))

    def forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        y = self.upscore(self.score(self.fc(self.backbone(x))))
        # ceil-mode pooling makes the upsampled map at least the input size: crop to it
        return y[:, :, :h, :w]
