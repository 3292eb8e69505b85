"""Weak labels from the lidar, simulator ground truth and the metrics that score masks (DESIGN §5.1, §6).

Everything here is numpy only (no torch), so labelling and evaluation run anywhere.
"""

from __future__ import annotations

from floorline.labeling.ground_truth import ground_truth_mask
from floorline.labeling.metrics import (
    BoundaryErrorAccumulator,
    ConfusionCounter,
    boundary_error,
    boundary_rows,
    miou,
)
from floorline.labeling.weak_labels import LabelConfig, WeakLabeler, weak_label

__all__ = [
    "BoundaryErrorAccumulator",
    "ConfusionCounter",
    "LabelConfig",
    "WeakLabeler",
    "boundary_error",
    "boundary_rows",
    "ground_truth_mask",
    "miou",
    "weak_label",
]
