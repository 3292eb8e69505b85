"""U-Net (Ronneberger, Fischer & Brox 2015), the classic layout with 'same' padding and BatchNorm.

Four down steps (2×2 max-pooling) of double 3×3 convolutions with 64, 128, 256, 512 channels and a
1024-channel bottleneck; four up steps of a 2×2 transposed convolution that halves the channels, the
skip connection concatenated, and a double convolution; a 1×1 classifier. 'Same' padding instead of
the paper's valid convolutions keeps the output at the input size without cropping, and BatchNorm
lets it train from scratch. Width 1.0 has 31.04 M parameters. Working size: a multiple of 16.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from floorline.segmentation.models.base import NUM_CLASSES, SegmentationModel, conv_bn_relu, scaled

_LEVELS = (64, 128, 256, 512, 1024)


def _double(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(conv_bn_relu(cin, cout), conv_bn_relu(cout, cout))


class UNet(SegmentationModel):
    name = "unet"
    size_multiple = 16

    def __init__(self, width: float = 1.0, input_size: tuple[int, int] | None = None) -> None:
        super().__init__(width, input_size)
        ch = [scaled(c, self.width) for c in _LEVELS]
        self.down = nn.ModuleList()
        cin = 3
        for c in ch:
            self.down.append(_double(cin, c))
            cin = c
        self.up = nn.ModuleList()
        self.merge = nn.ModuleList()
        for c_skip in reversed(ch[:-1]):
            self.up.append(nn.ConvTranspose2d(cin, c_skip, kernel_size=2, stride=2))
            self.merge.append(_double(2 * c_skip, c_skip))
            cin = c_skip
        self.classifier = nn.Conv2d(cin, NUM_CLASSES, kernel_size=1)

    def forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for i, block in enumerate(self.down):
            if i > 0:
                x = F.max_pool2d(x, kernel_size=2, stride=2)
            x = block(x)
            skips.append(x)
        skips.pop()  # the bottleneck is x itself
        for up, merge in zip(self.up, self.merge):
            x = merge(torch.cat([up(x), skips.pop()], dim=1))
        return self.classifier(x)
