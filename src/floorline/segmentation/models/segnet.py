"""SegNet (Badrinarayanan, Kendall & Cipolla 2017), as the paper uses it.

Encoder: the 13 convolutions of VGG16 (3×3, each + BatchNorm + ReLU) in 5 blocks of 2, 2, 3, 3, 3,
each block ending in a 2×2 max-pooling that keeps the argmax indices. Decoder: the mirror image; each
block first max-unpools with the indices of its encoder block (the values go back to the positions
that won the pooling, zeros elsewhere), then convolves; the last convolution gives the 2 class logits
(no BN/ReLU). Width 1.0 has 29.44 M parameters (the paper's ~29.5 M); ``width`` scales every channel
count for the small variants. The working size must be a multiple of 32 (five poolings).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from floorline.segmentation.models.base import NUM_CLASSES, SegmentationModel, conv_bn_relu, scaled

# (output channels of each conv) per encoder block, VGG16
_ENCODER = ((64, 64), (128, 128), (256, 256, 256), (512, 512, 512), (512, 512, 512))


class SegNet(SegmentationModel):
    name = "segnet"
    index_sensitive = True
    size_multiple = 32

    def __init__(self, width: float = 1.0, input_size: tuple[int, int] | None = None) -> None:
        super().__init__(width, input_size)
        enc_channels = [[scaled(c, self.width) for c in block] for block in _ENCODER]
        self.encoder = nn.ModuleList()
        cin = 3
        for block in enc_channels:
            layers = []
            for c in block:
                layers.append(conv_bn_relu(cin, c))
                cin = c
            self.encoder.append(nn.Sequential(*layers))
        # Decoder block i mirrors encoder block (4 - i): its convs keep the block's width and the last
        # one narrows to the width of the block below (the next decoder block's input).
        self.decoder = nn.ModuleList()
        for i, block in enumerate(reversed(enc_channels)):
            c = block[-1]
            below = enc_channels[3 - i][-1] if i < 4 else None
            layers = [conv_bn_relu(c, c) for _ in range(len(block) - 1)]
            if below is None:
                layers.append(nn.Conv2d(c, NUM_CLASSES, 3, padding=1))
            else:
                layers.append(conv_bn_relu(c, below))
            self.decoder.append(nn.Sequential(*layers))

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Run the encoder; returns the deepest features and the pooling indices, shallowest first."""
        indices = []
        for block in self.encoder:
            x, idx = F.max_pool2d(block(x), kernel_size=2, stride=2, return_indices=True)
            indices.append(idx)
        return x, indices

    def decode(self, x: torch.Tensor, indices: list[torch.Tensor]) -> torch.Tensor:
        """Max-unpool with the encoder's indices (deepest first) and convolve back to logits."""
        for block, idx in zip(self.decoder, reversed(indices)):
            x = F.max_unpool2d(x, idx, kernel_size=2, stride=2)
            x = block(x)
        return x

    def forward_logits(self, x: torch.Tensor) -> torch.Tensor:
        feats, indices = self.encode(x)
        return self.decode(feats, indices)
