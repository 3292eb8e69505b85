from __future__ import annotations

import numpy as np
import pytest
from seg_synthetic import small_rig

from floorline.dataset import Dataset, DatasetWriter, Frame
from floorline.errors import InputError
from floorline.segmentation.classic import ClassicSegmenter
from floorline.segmentation.evaluate import evaluate

# Two 4×4 frames; rows 0 (top) .. 3 (bottom).
GT1 = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 1, 1, 1], [1, 1, 1, 1]], np.uint8)
PRED1 = np.array([[0, 0, 0, 0], [1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1]], np.uint8)
GT2 = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [1, 1, 1, 1]], np.uint8)
PRED2 = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 1, 1]], np.uint8)


class LookupSegmenter:
    """Returns a fixed mask per image (keyed by the image's constant value)."""

    name = "lookup"
    backend = "test"

    def __init__(self, masks):
        self.masks = masks

    def predict(self, rgb):
        return self.masks[int(rgb[0, 0, 0])]


@pytest.fixture
def tiny(tmp_path):
    label1 = GT1.copy()
    label1[:, 0] = 255  # a column without a lidar return
    with DatasetWriter(tmp_path / "ds", small_rig(4, 4)) as w:
        for value, gt, label, split in (
            (10, GT1, label1, "test"),
            (20, GT2, GT2, "test"),
            (30, GT2, GT2, "train"),
        ):
            w.add(
                Frame(
                    image=np.full((4, 4, 3), value, np.uint8),
                    label=label,
                    scan=np.zeros(4, np.float32),
                    world="w",
                    pose=(0.0, 0.0, 0.0),
                    split=split,
                    gt=gt,
                )
            )
    return Dataset.open(tmp_path / "ds")


def test_metrics_against_hand_counted_confusion(tiny):
    seg = LookupSegmenter({10: PRED1, 20: PRED2, 30: GT2})
    r = evaluate(seg, tiny, split="test", against="gt", progress=False)
    # drivable: frame 1 inter 8 / union 12, frame 2 inter 3 / union 4 -> 11/16
    # non-drivable: frame 1 inter 4 / union 8, frame 2 inter 12 / union 13 -> 16/21
    assert r["frames"] == 2 and r["against"] == "gt" and r["pixels"] == 32
    assert r["iou"]["drivable"] == pytest.approx(11 / 16)
    assert r["iou"]["non_drivable"] == pytest.approx(16 / 21)
    assert r["miou"] == pytest.approx((11 / 16 + 16 / 21) / 2)
    # not the mean of per-frame mIoUs
    assert r["miou"] != pytest.approx(((8 / 12 + 4 / 8) / 2 + (3 / 4 + 12 / 13) / 2) / 2)
    # boundary rows: frame 1 gt 1 vs pred 0 in all 4 columns; frame 2 gt 2 vs pred 2,2,2 and 3 (col 0)
    b = r["boundary_px"]
    assert b["columns"] == 8 and b["median"] == 1.0 and b["p95"] == 1.0
    assert b["within_2px"] == 1.0 and b["within_5px"] == 1.0


def test_metrics_against_labels_skip_ignored_pixels(tiny):
    seg = LookupSegmenter({10: PRED1, 20: PRED2, 30: GT2})
    r = evaluate(seg, tiny, split="test", against="labels", progress=False)
    # frame 1 without column 0: drivable 6/9, non-drivable 3/6; frame 2 as before
    assert r["pixels"] == 28
    assert r["iou"]["drivable"] == pytest.approx((6 + 3) / (9 + 4))
    assert r["iou"]["non_drivable"] == pytest.approx((3 + 12) / (6 + 13))
    assert r["boundary_px"]["columns"] == 7
    assert r["boundary_px"]["median"] == 1.0


def test_perfect_prediction_and_splits(tiny):
    seg = LookupSegmenter({10: GT1, 20: GT2, 30: GT2})
    r = evaluate(seg, tiny, split="all", progress=False)
    assert r["frames"] == 3 and r["miou"] == 1.0 and r["boundary_px"]["p95"] == 0.0
    # a perfect prediction misses no obstacle column and puts none in front of known floor
    assert r["columns_m"]["missed"] == 0 and r["columns_m"]["false_near"] == 0
    assert r["columns_m"]["columns"] > 0
    with pytest.raises(InputError, match="split 'val'"):
        evaluate(seg, tiny, split="val", progress=False)
    with pytest.raises(InputError, match="against"):
        evaluate(seg, tiny, against="lidar", progress=False)


def test_classic_runs_through_evaluate(tmp_path):
    from seg_synthetic import write_dataset

    write_dataset(tmp_path / "ds", frames_per_world=2, size=(160, 120))
    r = evaluate(ClassicSegmenter(), tmp_path / "ds", progress=False)
    assert r["frames"] == 2 and r["model"] == "classic"
    assert r["miou"] > 0.9  # plain synthetic floors are the classic detector's home ground
