"""Timing harness: the runs it makes and the frames it feeds (no wall-clock assertions)."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.bench.segmentation_timing import time_segmenter
from floorline.errors import InputError


class CountingSegmenter:
    def __init__(self):
        self.shapes = []

    def predict(self, rgb):
        self.shapes.append((rgb.shape, rgb.dtype))
        return np.zeros(rgb.shape[:2], dtype=np.uint8)


def test_warmup_then_timed_runs_on_640x480_frames():
    seg = CountingSegmenter()
    result = time_segmenter(seg, n=5, warmup=2)
    assert len(seg.shapes) == 7
    assert set(seg.shapes) == {((480, 640, 3), np.dtype(np.uint8))}
    assert result["n"] == 5
    assert 0 <= result["min_ms"] <= result["median_ms"] <= result["p95_ms"]


def test_bad_counts():
    with pytest.raises(InputError):
        time_segmenter(CountingSegmenter(), n=0)
