from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from seg_synthetic import scene

from floorline.errors import InputError
from floorline.segmentation.data import (
    IGNORE,
    NO_AUGMENT,
    AugmentConfig,
    SegmentationFrames,
    _hue_rotation,
    augment,
    resize_pair,
    split_by_world,
    squeeze_columns,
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


# --- horizontal squeeze ----------------------------------------------------------------------------


def _columns_are_top_down(label: np.ndarray) -> bool:
    """Every column reads non-drivable (0) or ignore above, drivable (1) below: no 0 under a 1."""
    is_free = label == 1
    below_free = np.maximum.accumulate(is_free, axis=0)  # a 1 somewhere at or above this row
    return not np.any((label == 0) & below_free)


@st.composite
def _column_scene(draw):
    """A random column-wise label (a boundary row per column, some ignore columns) and a pole."""
    h = draw(st.integers(8, 30))
    w = draw(st.integers(12, 64))
    rows = draw(st.lists(st.integers(0, h), min_size=w, max_size=w))
    label = (np.arange(h)[:, None] >= np.asarray(rows)[None, :]).astype(np.uint8)  # 1 below the row
    ignore = draw(st.lists(st.integers(0, w - 1), max_size=3))
    label[:, ignore] = IGNORE
    pole = draw(st.integers(0, w - 1))
    label[: h - 1, pole] = 0  # a one-column pole standing on the floor's last row
    label[h - 1, pole] = 1
    return label, pole


@settings(max_examples=60, deadline=None)
@given(scene_=_column_scene(), factor=st.floats(0.3, 1.0), offset=st.floats(0.0, 1.0))
def test_a_squeeze_keeps_every_column_top_down_and_never_loses_a_pole(scene_, factor, offset):
    label, pole = scene_
    h, w = label.shape
    image = np.repeat((label == 0)[..., None].astype(np.float32), 3, axis=2)
    img2, lab2 = squeeze_columns(image, label, factor, offset)
    assert img2.shape == image.shape and lab2.shape == label.shape and lab2.dtype == label.dtype
    assert set(np.unique(lab2)) <= {0, 1, IGNORE}
    assert _columns_are_top_down(lab2)
    # the pole reaches the floor's last row in some column, however narrow it became
    ws = min(w, round(factor * w))
    left = round(offset * (w - ws)) if ws < w else 0
    j = min(int(pole * ws / w), ws - 1) + left
    assert (lab2[: h - 1, j] == 0).all()
    # an output pixel is non-drivable exactly when a source pixel it covers is (the most cautious)
    if ws < w:
        src = label[:, int(np.floor(j - left) * w / ws) : int(np.ceil((j - left + 1) * w / ws))]
        assert np.array_equal(lab2[:, j] == 0, (src == 0).any(axis=1))


def test_a_squeeze_keeps_the_image_mean_of_its_strip_and_mirrors_the_rest():
    rng = np.random.default_rng(3)
    image = rng.uniform(0, 1, size=(10, 40, 3)).astype(np.float32)
    label = np.ones((10, 40), np.uint8)
    img2, lab2 = squeeze_columns(image, label, 0.5, 0.5)
    strip = img2[:, 10:30]
    # area resampling keeps the mean of what it shrinks (2 columns into 1: the mean of each pair)
    assert np.allclose(strip, 0.5 * (image[:, 0::2] + image[:, 1::2]), atol=1e-6)
    # the bands either side mirror the strip about its edge columns, which are not repeated
    assert np.allclose(img2[:, 9], strip[:, 1]) and np.allclose(img2[:, 30], strip[:, -2])
    assert (lab2 == 1).all()
    # factor 1 is the identity
    same_img, same_lab = squeeze_columns(image, label, 1.0, 0.3)
    assert np.array_equal(same_img, image) and np.array_equal(same_lab, label)


def test_the_squeeze_is_drawn_after_every_other_step():
    """A config whose squeeze is active but of factor 1 gives exactly what a config without it gives,
    so switching it on changes no other step's draw."""
    rng_image = np.random.default_rng(5)
    image = rng_image.uniform(0, 1, size=(12, 20, 3)).astype(np.float32)
    label = (np.arange(12)[:, None] >= 6).repeat(20, axis=1).astype(np.uint8)
    off = AugmentConfig()
    on_identity = replace(AugmentConfig(), squeeze_prob=1.0, squeeze_min=1.0)
    a = augment(image, label, np.random.default_rng(9), off)
    b = augment(image, label, np.random.default_rng(9), on_identity)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    squeezed = augment(image, label, np.random.default_rng(9), replace(AugmentConfig(), squeeze_prob=1.0))
    assert not np.array_equal(squeezed[0], a[0])


@pytest.mark.parametrize("field, value", [("squeeze_prob", 1.5), ("squeeze_prob", -0.1), ("squeeze_min", 0.0),
                                          ("squeeze_min", 1.2)])  # fmt: skip
def test_bad_squeeze_settings_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        replace(AugmentConfig(), **{field: value}).validate()


class LampDataset:
    """One 320×240 frame of the floor guard's lamp scene, with the default rig (its camera halved
    is the frame's): a red base disc that the weak label calls floor, in front of a pole."""

    def __init__(self) -> None:
        import sys
        from pathlib import Path

        from floorline.rig import RigConfig

        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "labeling"))
        from test_floor_guard import _lamp_scene

        self.rig = RigConfig()
        self.frames = [Frame(0, "w0", "train")]
        self._image, self._label, self.regions = _lamp_scene()

    def image(self, i):
        return self._image

    def label(self, i):
        return self._label


def test_the_floor_guard_reaches_training_labels_and_not_validation() -> None:
    from floorline.labeling.floor_guard import FloorGuardConfig, guard_floor_labels
    from floorline.segmentation.data import floor_geometry

    ds = LampDataset()
    guarded = guard_floor_labels(ds._image, ds._label, floor_geometry(ds, (320, 240)))
    assert (guarded[ds.regions["disc"]] == IGNORE).all()  # the scene's base is one the guard ignores
    frames = SegmentationFrames(ds, [0], (320, 240), NO_AUGMENT, floor_guard=FloorGuardConfig())
    _, y = frames[0]
    np.testing.assert_array_equal(y.numpy(), guarded)
    # validation (no augmentation) scores against the weak label itself, and so does a run without it
    _, y_val = frames.without_augmentation()[0]
    np.testing.assert_array_equal(y_val.numpy(), ds._label)
    _, y_off = SegmentationFrames(ds, [0], (320, 240), NO_AUGMENT)[0]
    np.testing.assert_array_equal(y_off.numpy(), ds._label)
