"""Thin foreground columns and the weighted cross-entropy, against hand-built labels."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from floorline.errors import InputError
from floorline.segmentation.losses import key_rows, thin_column_mask, weighted_cross_entropy

H, W = 60, 80


def label(rows: list[int], key_value: int = 0) -> torch.Tensor:
    """(H, W) label: drivable below each column's row, ``key_value`` at and above it."""
    r = torch.arange(H)[:, None]
    return torch.where(r > torch.tensor(rows)[None, :], 1, key_value).to(torch.int64)


def scene() -> list[int]:
    """A far wall at row 20, a 3-column pole at row 45, a 30-column box at row 45, a lone spike."""
    rows = [20] * W
    rows[10:13] = [45] * 3  # pole: thin
    rows[40:70] = [45] * 30  # box: wide
    rows[30] = 45  # one column: the label's jitter
    return rows


def test_key_rows_closed_form():
    y = label(scene())[None]
    rows, obstacle = key_rows(y)
    assert rows[0].tolist() == scene() and obstacle.all()
    free = torch.ones(1, H, W, dtype=torch.int64)
    rows, obstacle = key_rows(free)
    assert (rows == -1).all() and not obstacle.any()


def test_a_pole_is_thin_a_box_a_wall_and_a_lone_spike_are_not():
    thin = thin_column_mask(label(scene())[None], window_px=8, margin_px=4)[0]
    assert torch.nonzero(thin).flatten().tolist() == [10, 11, 12]


def test_unknown_key_pixels_and_edge_columns_are_not_thin():
    rows = [20] * W
    rows[0:3] = [45] * 3  # at the left edge: no background on its left
    rows[20:23] = [45] * 3
    y = label(rows)
    y[:46, 20:23] = 255  # the pole's key pixels unknown
    assert not thin_column_mask(y[None]).any()


def test_weight_one_is_plain_cross_entropy_and_weights_follow_the_thin_columns():
    torch.manual_seed(0)
    y = label(scene())[None].repeat(2, 1, 1)
    y[1, :5] = 255
    logits = torch.randn(2, 2, H, W)
    plain, n = weighted_cross_entropy(logits, y, 1.0)
    ref = F.cross_entropy(logits, y, ignore_index=255, reduction="sum") / (y != 255).sum()
    assert n == (y != 255).sum() and torch.allclose(plain, ref)
    # thin_weight 5, computed by hand: per-pixel losses, weight 5 in columns 10-12, mean by weights
    per = F.cross_entropy(logits, y, ignore_index=255, reduction="none")
    w = torch.ones_like(per)
    w[:, :, 10:13] = 5.0
    w = w * (y != 255)
    heavy, _ = weighted_cross_entropy(logits, y, 5.0)
    assert torch.allclose(heavy, (per * w).sum() / w.sum())
    assert not torch.allclose(heavy, plain)


def test_all_ignored_gives_zero_not_nan():
    y = torch.full((1, H, W), 255, dtype=torch.int64)
    loss, n = weighted_cross_entropy(torch.randn(1, 2, H, W), y, 4.0)
    assert n == 0 and loss == 0


def test_bad_input_is_refused():
    with pytest.raises(InputError):
        key_rows(torch.zeros(H, W, dtype=torch.int64))
    with pytest.raises(InputError):
        thin_column_mask(torch.zeros(1, H, W, dtype=torch.int64), window_px=0)


@pytest.mark.parametrize("bad", [0.5, float("nan"), float("inf")])
def test_every_config_refuses_a_thin_weight_below_one_or_not_finite(bad):
    from floorline.adapt import AdaptConfig
    from floorline.segmentation.finetune import FinetuneConfig
    from floorline.segmentation.train import TrainConfig

    for cfg in (TrainConfig(thin_weight=bad), FinetuneConfig(thin_weight=bad), AdaptConfig(thin_weight=bad)):
        with pytest.raises(InputError, match="thin"):
            cfg.validate()
