"""The training loss: cross-entropy over labelled pixels, with thin obstacles weighted up.

Plain per-pixel cross-entropy weighs an obstacle by its area in the image. A pole, a chair leg or a
lamp's stem is a few columns wide in front of a far background, so it adds almost nothing to the loss,
and a network can read it as floor at no cost. The robot, though, drives into exactly those columns.
Measured on the held-out train-split worlds of the round-9 collection (weak labels), the bundled model
missed 32 % of the near columns of thin foreground obstacles (``benchmarks/thin_misses.py``: the label
6 cm to either side lies more than 0.3 m farther), against 3.4 % of other near obstacle columns.

:func:`thin_column_mask` finds those columns in a label batch from the labels alone. Per image column,
the key row ``b`` is the first non-drivable row above the bottom drivable run (larger = nearer the
robot; −1 where the run reaches the top). A column is a *thin foreground* column when its key pixel is
a real obstacle (0, not 255) and, within ``window_px`` columns on each side, some column's key row lies
at least ``margin_px`` rows higher (farther): the obstacle stands in front of a background on both
sides, narrower than the window. A wall's, a box's or a shelf's columns have no such pair. A thin
column must have a thin neighbour: a lone one is the label's jitter along a far boundary.

:func:`weighted_cross_entropy` multiplies the loss of every labelled pixel in those columns by
``thin_weight`` and divides by the summed weights, so the loss stays a weighted mean and
``thin_weight = 1`` is plain cross-entropy.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from floorline.errors import InputError
from floorline.segmentation.data import IGNORE

#: Half-width (px at the working resolution) of the window in which a thin column must have farther
#: background on each side. At 320 px across the 80° view, 8 px is 2°, so an obstacle narrower than
#: 16 px (4°: 7 cm at 1 m, 14 cm at 2 m) counts as thin: a pole, a leg, a stem.
WINDOW_PX = 8
#: Rows (px at the working resolution) by which the background's key row must lie above the column's.
MARGIN_PX = 4


def key_rows(y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, W) key row per column of a (B, H, W) label batch and whether that key pixel is an obstacle.

    The key row is the first non-drivable row above the bottom run of drivable (1) pixels, −1 where the
    run reaches the top; it is an obstacle where that pixel is 0 and the column's bottom pixel is
    labelled (not 255)."""
    if y.ndim != 3:
        raise InputError(f"labels must be (B, H, W), got shape {tuple(y.shape)}", field="labels")
    h = y.shape[1]
    drivable = (y == 1).flip(1).to(torch.int32)
    run = drivable.cumprod(dim=1).sum(dim=1)  # (B, W) length of the bottom drivable run
    rows = h - 1 - run
    at = rows.clamp(min=0).unsqueeze(1)
    key_value = torch.gather(y, 1, at).squeeze(1)
    obstacle = (rows >= 0) & (key_value == 0) & (y[:, -1, :] != IGNORE)
    return rows, obstacle


def thin_column_mask(y: torch.Tensor, window_px: int = WINDOW_PX, margin_px: int = MARGIN_PX) -> torch.Tensor:
    """(B, W) bool: the thin foreground columns of a (B, H, W) label batch (see the module docstring)."""
    if window_px < 1 or margin_px < 1:
        raise InputError(f"window and margin must be ≥ 1 px, got {window_px}, {margin_px}", field="thin")
    rows, obstacle = key_rows(y)
    b = rows.to(torch.float32).unsqueeze(1)  # (B, 1, W)
    # smallest key row (farthest background) among the window_px columns strictly left / right of each
    # column; columns outside the image count as no background (+inf), so edge columns are not thin
    inf = torch.full_like(b[..., :window_px], float("inf"))
    padded = torch.cat([inf, b, inf], dim=2)
    neg_min = F.max_pool1d(-padded, kernel_size=window_px, stride=1)  # window starting at each index
    w = b.shape[2]
    left_min = -neg_min[..., 0:w]  # columns c−window_px … c−1
    right_min = -neg_min[..., window_px + 1 : window_px + 1 + w]  # columns c+1 … c+window_px
    thin = ((b - left_min >= margin_px) & (b - right_min >= margin_px)).squeeze(1) & obstacle
    # a lone thin column is the weak label's own jitter (a beam that reached a little nearer), not an
    # obstacle: keep runs of two or more
    left = F.pad(thin[:, :-1], (1, 0))
    right = F.pad(thin[:, 1:], (0, 1))
    return thin & (left | right)


def weighted_cross_entropy(
    logits: torch.Tensor,
    y: torch.Tensor,
    thin_weight: float = 1.0,
    window_px: int = WINDOW_PX,
    margin_px: int = MARGIN_PX,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Cross-entropy of (B, 2, H, W) ``logits`` against (B, H, W) labels (255 ignored), with the labelled
    pixels of thin foreground columns weighted by ``thin_weight``.

    Returns the loss (a weighted mean over labelled pixels; 0 when none is labelled) and the number of
    labelled pixels."""
    valid = y != IGNORE
    n_valid = valid.sum()
    ce = F.cross_entropy(logits, y, ignore_index=IGNORE, reduction="none")  # 0 at ignored pixels
    if thin_weight == 1.0:
        return ce.sum() / n_valid.clamp(min=1), n_valid
    thin = thin_column_mask(y, window_px, margin_px)  # (B, W)
    weights = torch.where(thin.unsqueeze(1), thin_weight, 1.0) * valid
    return (ce * weights).sum() / weights.sum().clamp(min=1.0), n_valid
