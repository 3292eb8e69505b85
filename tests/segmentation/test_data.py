from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
import torch
from seg_synthetic import scene

from floorline.errors import InputError
from floorline.segmentation.data import (
    NO_AUGMENT,
    AugmentConfig,
    SegmentationFrames,
    _hue_rotation,
    augment,
    resize_pair,
    split_by_world,
)


@dataclass(frozen=True)
class Frame:
    id: int
    world: str
    split: str


class MemoryDataset:
    """The slice of ``floorline.dataset.Dataset``'s interface that the training data reads."""

    def __init__(self, n: int = 6, size=(64, 48)):
        rng = np.random.default_rng(0)
        self.frames = [Frame(i, f"w{i % 3}", "train") for i in range(n)]
        self._data = []
        for _ in range(n):
            image, mask = scene(rng, *size)
            label = mask.copy()
            label[:, :5] = 255
            self._data.append((image, label))

    def image(self, i):
        return self._data[i][0]

    def label(self, i):
        return self._data[i][1]


def _frames(spec):
    return [Frame(i, w, s) for i, (w, s) in enumerate(spec)]


def test_split_holds_out_whole_worlds_deterministically():
    frames = _frames([(f"w{i % 5}", "train") for i in range(40)] + [("t0", "test")] * 4)
    a = split_by_world(frames, 0.4, seed=1)
    assert a == split_by_world(frames, 0.4, seed=1)
    assert len(a.val_worlds) == 2 and set(a.train_worlds).isdisjoint(a.val_worlds)
    train_worlds = {frames[i].world for i in a.train_ids}
    val_worlds = {frames[i].world for i in a.val_ids}
    assert train_worlds.isdisjoint(val_worlds)
    assert len(a.train_ids) + len(a.val_ids) == 40  # every train frame used once, no test frame
    assert all(frames[i].split == "train" for i in a.train_ids + a.val_ids)
    picks = {split_by_world(frames, 0.4, seed=s).val_worlds for s in range(10)}
    assert len(picks) > 1  # the seed chooses


def test_split_prefers_the_datasets_val_frames_and_handles_one_world():
    frames = _frames([("a", "train"), ("b", "train"), ("c", "val"), ("d", "test")])
    s = split_by_world(frames, 0.5, seed=0)
    assert s.source == "val-split" and s.val_ids == (2,) and s.train_ids == (0, 1)
    one = split_by_world(_frames([("a", "train")] * 3), 0.5)
    assert one.source == "none" and one.val_ids == () and len(one.train_ids) == 3
    with pytest.raises(InputError, match="train split"):
        split_by_world(_frames([("a", "test")]))


def test_flip_moves_image_and_label_together():
    rng = np.random.default_rng(0)
    image, mask = scene(rng, 64, 48)
    img = image.astype(np.float32) / 255
    out, lab = augment(img, mask, np.random.default_rng(5), replace(NO_AUGMENT, flip_prob=1.0))
    np.testing.assert_allclose(out, img[:, ::-1])
    np.testing.assert_array_equal(lab, mask[:, ::-1])
    out, lab = augment(img, mask, np.random.default_rng(5), NO_AUGMENT)
    np.testing.assert_allclose(out, img)
    np.testing.assert_array_equal(lab, mask)


def test_photometric_augmentation_changes_only_the_image():
    rng = np.random.default_rng(1)
    image, mask = scene(rng, 64, 48)
    img = image.astype(np.float32) / 255
    cfg = replace(AugmentConfig(), flip_prob=0.0, blur_prob=1.0)
    out, lab = augment(img, mask, np.random.default_rng(2), cfg)
    np.testing.assert_array_equal(lab, mask)
    assert out.dtype == np.float32 and out.min() >= 0 and out.max() <= 1
    assert np.abs(out - img).mean() > 0.005
    again, _ = augment(img, mask, np.random.default_rng(2), cfg)
    np.testing.assert_array_equal(out, again)
    # brightness alone is a single gain on every unclipped pixel
    dim = img * 0.5
    out, _ = augment(dim, mask, np.random.default_rng(3), replace(NO_AUGMENT, brightness=0.3))
    ratio = out[dim > 0.05] / dim[dim > 0.05]
    assert ratio.std() < 1e-4 and 0.7 <= ratio.mean() <= 1.3


def test_hue_rotation_keeps_grey_and_norms():
    rot = _hue_rotation(0.7)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rot @ np.ones(3), np.ones(3), atol=1e-12)
    assert np.abs(rot @ np.array([1.0, 0, 0]) - np.array([1.0, 0, 0])).max() > 0.1


def test_resize_keeps_label_values():
    label = np.zeros((48, 64), np.uint8)
    label[30:] = 1
    label[:, :7] = 255
    _, small = resize_pair(np.zeros((48, 64, 3), np.uint8), label, (32, 24))
    assert small.shape == (24, 32) and set(np.unique(small)) == {0, 1, 255}


def test_torch_dataset_items():
    ds = MemoryDataset()
    frames = SegmentationFrames(ds, [0, 2, 4], (32, 24), augment_config=AugmentConfig(), seed=7)
    x, y = frames[1]
    assert x.shape == (3, 24, 32) and x.dtype == torch.float32
    assert y.shape == (24, 32) and y.dtype == torch.int64
    assert set(torch.unique(y).tolist()) <= {0, 1, 255}
    x2, _ = frames[1]
    assert torch.equal(x, x2)  # same epoch, same index: same draw
    frames.set_epoch(1)
    x3, _ = frames[1]
    assert not torch.equal(x, x3)
    plain = SegmentationFrames(ds, [2], (64, 48))
    xp, yp = plain[0]
    np.testing.assert_allclose(xp.numpy().transpose(1, 2, 0), ds.image(2) / 255.0, atol=1e-6)
    np.testing.assert_array_equal(yp.numpy(), ds.label(2))


def test_channel_shuffle_and_grayscale_change_colour_only() -> None:
    from floorline.segmentation.data import NO_AUGMENT, augment

    rng = np.random.default_rng(1)
    img = rng.uniform(0.1, 0.9, size=(12, 16, 3)).astype(np.float32)
    lab = (rng.uniform(size=(12, 16)) > 0.5).astype(np.uint8)
    shuffled, lab_s = augment(
        img, lab, np.random.default_rng(3), replace(NO_AUGMENT, channel_shuffle_prob=1.0)
    )
    # each output channel is one of the input channels, all three used once
    used = sorted(
        int(np.argmin([np.abs(shuffled[..., c] - img[..., k]).max() for k in range(3)])) for c in range(3)
    )
    assert used == [0, 1, 2]
    np.testing.assert_array_equal(lab_s, lab)
    grey, _ = augment(img, lab, np.random.default_rng(3), replace(NO_AUGMENT, grayscale_prob=1.0))
    np.testing.assert_allclose(grey[..., 0], grey[..., 1])
    np.testing.assert_allclose(grey[..., 0], img.mean(axis=2), atol=1e-6)
