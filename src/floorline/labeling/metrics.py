"""Mask metrics shared by label and segmentation evaluation (DESIGN §6); numpy only.

Masks are H×W uint8 with 1 = drivable, 0 = non-drivable, 255 = ignore.

- IoU: intersection and union counts are *summed over frames* before dividing (not a mean of
  per-frame IoUs); a pixel that is 255 in either the prediction or the reference is left out.
- Boundary: per column, the row where the bottom run of drivable pixels ends
  (:func:`boundary_rows`); its error is the absolute row difference between two masks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from floorline.labeling.errors import LabelError
from floorline.labeling.ground_truth import bottom_run_length

IGNORE = 255
CLASS_NAMES = ("non_drivable", "drivable")  # index = class value


def boundary_rows(mask: NDArray[np.uint8]) -> NDArray[np.float64]:
    """(W,) row index of the first non-drivable pixel above each column's bottom run of drivable pixels.

    H−1 when the bottom pixel is already non-drivable, −1 when the drivable run reaches the top of the
    image, NaN when the bottom pixel is ignore (255: the column has no label). For a weak label this is
    the obstacle row; for a segmentation it is the key obstacle point's row (DESIGN §5.3).
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise LabelError(f"mask must be H×W, got shape {mask.shape}", field="mask")
    h = mask.shape[0]
    run = bottom_run_length(mask == 1)
    rows = (h - 1 - run).astype(np.float64)
    rows[mask[-1] == IGNORE] = np.nan
    return rows


def _check_pair(pred: np.ndarray, ref: np.ndarray) -> None:
    if pred.shape != ref.shape or pred.ndim != 2:
        raise LabelError(
            f"masks must be H×W of the same shape, got {pred.shape} and {ref.shape}", field="mask"
        )


@dataclass
class ConfusionCounter:
    """2×2 confusion counts summed over frames: ``counts[ref_class, pred_class]``."""

    counts: NDArray[np.int64] = field(default_factory=lambda: np.zeros((2, 2), dtype=np.int64))

    def update(self, pred: NDArray[np.uint8], ref: NDArray[np.uint8]) -> None:
        """Add one frame; pixels that are 255 in either mask are skipped (values other than 0/1/255 are errors)."""
        pred, ref = np.asarray(pred), np.asarray(ref)
        _check_pair(pred, ref)
        keep = (pred != IGNORE) & (ref != IGNORE)
        p, r = pred[keep].astype(np.int64), ref[keep].astype(np.int64)
        if p.size and (p.max() > 1 or r.max() > 1):
            raise LabelError("mask values must be 0, 1 or 255", field="mask")
        self.counts += np.bincount(r * 2 + p, minlength=4).reshape(2, 2)

    @property
    def pixels(self) -> int:
        return int(self.counts.sum())

    def iou(self) -> dict[str, float]:
        """Per-class IoU ``{non_drivable, drivable}``; NaN for a class absent from both masks."""
        tp = np.diag(self.counts).astype(float)
        union = self.counts.sum(axis=0) + self.counts.sum(axis=1) - tp
        with np.errstate(invalid="ignore", divide="ignore"):
            vals = np.where(union > 0, tp / np.maximum(union, 1), np.nan)
        return {name: float(vals[i]) for i, name in enumerate(CLASS_NAMES)}

    def miou(self) -> float:
        """Mean of the two classes' IoU (of the classes present; NaN if no pixel was counted)."""
        vals = [v for v in self.iou().values() if not np.isnan(v)]
        return float(np.mean(vals)) if vals else float("nan")

    def accuracy(self) -> float:
        n = self.pixels
        return float(np.trace(self.counts) / n) if n else float("nan")


def miou(preds, refs) -> float:
    """meanIoU of one mask pair or of sequences of them (counts summed over frames)."""
    c = ConfusionCounter()
    if isinstance(preds, np.ndarray) and preds.ndim == 2:
        preds, refs = [preds], [refs]
    for p, r in zip(preds, refs, strict=True):
        c.update(p, r)
    return c.miou()


def per_class_iou(preds, refs) -> dict[str, float]:
    """Per-class IoU of one mask pair or of sequences of them."""
    c = ConfusionCounter()
    if isinstance(preds, np.ndarray) and preds.ndim == 2:
        preds, refs = [preds], [refs]
    for p, r in zip(preds, refs, strict=True):
        c.update(p, r)
    return c.iou()


def boundary_errors(pred: NDArray[np.uint8], ref: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Absolute per-column boundary row differences (px) over columns labelled in both masks."""
    pred, ref = np.asarray(pred), np.asarray(ref)
    _check_pair(pred, ref)
    d = np.abs(boundary_rows(pred) - boundary_rows(ref))
    return d[~np.isnan(d)]


def boundary_stats(errors: NDArray[np.float64]) -> dict[str, float]:
    """``{median, p95, within_2px, within_5px, columns}`` of per-column errors (NaN stats when empty)."""
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        nan = float("nan")
        return {"median": nan, "p95": nan, "within_2px": nan, "within_5px": nan, "columns": 0}
    return {
        "median": float(np.median(e)),
        "p95": float(np.percentile(e, 95)),
        "within_2px": float(np.mean(e <= 2)),
        "within_5px": float(np.mean(e <= 5)),
        "columns": int(e.size),
    }


def boundary_error(pred, ref) -> dict[str, float]:
    """Boundary error statistics of one mask pair or of sequences of them (columns pooled over frames)."""
    if isinstance(pred, np.ndarray) and pred.ndim == 2:
        pred, ref = [pred], [ref]
    acc = BoundaryErrorAccumulator()
    for p, r in zip(pred, ref, strict=True):
        acc.update(p, r)
    return acc.stats()


@dataclass
class BoundaryErrorAccumulator:
    """Pools per-column boundary errors over frames (a histogram would do; a few million floats are fine)."""

    _chunks: list[NDArray[np.float64]] = field(default_factory=list)

    def update(self, pred: NDArray[np.uint8], ref: NDArray[np.uint8]) -> None:
        self._chunks.append(boundary_errors(pred, ref))

    def errors(self) -> NDArray[np.float64]:
        return np.concatenate(self._chunks) if self._chunks else np.zeros(0)

    def stats(self) -> dict[str, float]:
        return boundary_stats(self.errors())
