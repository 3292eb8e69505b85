"""Scoring a segmenter on a dataset split (DESIGN §6).

``evaluate(segmenter, dataset, split="test", against="gt")`` runs ``segmenter.predict`` on every frame
of the split at the dataset's image size and compares the mask with the reference:

- ``against="gt"``: the simulator's column-wise free space (``gt/``), the measure of record;
- ``against="labels"``: the weak lidar labels (``labels/``), whose 255 pixels are left out.

meanIoU is the mean of the two classes' IoU, each from intersection and union counts summed over all
frames (``labeling.metrics.ConfusionCounter``), not a mean of per-frame IoUs. The boundary error is,
per image column, the absolute difference in pixel rows between where the prediction's and the
reference's bottom drivable run ends, pooled over all columns of all frames: median, 95th percentile,
and the fraction of columns within 2 and 5 px. ``columns_m`` compares the column scans' rays on the
floor, as the map sees them (``perception.column_agreement``): the share of near obstacle columns the
prediction misses and of columns where it puts a false obstacle near the robot. ``ms_per_frame`` is the wall time of ``predict``
(resize and argmax included) per frame, a by-product here — ``floorline segment`` and the benchmark
time under controlled conditions.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np

from floorline.errors import InputError
from floorline.labeling.metrics import BoundaryErrorAccumulator, ConfusionCounter

AGAINST = ("gt", "labels")


def _finite(x: float) -> float | None:
    """NaN/inf -> None, so the result is valid JSON."""
    return float(x) if x is not None and math.isfinite(x) else None


def evaluate(
    segmenter: Any,
    dataset: Any,
    split: str = "test",
    against: str = "gt",
    *,
    progress: bool = True,
    limit: int | None = None,
) -> dict[str, Any]:
    """Metrics of ``segmenter`` (``predict(rgb) -> mask``) on ``dataset``'s ``split``.

    Args:
        segmenter: a runtime ``Segmenter`` (or anything with ``predict``).
        dataset: a ``floorline.dataset.Dataset`` or a dataset folder.
        split: ``train``, ``val``, ``test`` or ``all``.
        against: ``gt`` or ``labels``.
        progress: show a tqdm bar on stderr.
        limit: score only the first ``limit`` frames of the split.

    Returns:
        ``{frames, miou, iou {drivable, non_drivable}, boundary_px {median, p95, within_2px,
        within_5px, columns}, columns_m {columns, near_obstacles, missed, miss_rate, false_near,
        false_near_rate, near_m, tol_m}, against, split, pixels, ms_per_frame {median, p95}, model, backend}``;
        a metric with nothing to count is None.
    """
    from floorline.dataset import Dataset

    if against not in AGAINST:
        raise InputError(f"must be one of {', '.join(AGAINST)}, got {against!r}", field="against")
    if not isinstance(dataset, Dataset):
        dataset = Dataset.open(dataset)
    frames = list(dataset.frames) if split == "all" else [f for f in dataset.frames if f.split == split]
    if not frames:
        present = sorted({f.split for f in dataset.frames})
        raise InputError(
            f"no frames in split {split!r} (the dataset has: {', '.join(present) or 'no frames'})",
            path=dataset.path,
            field="split",
        )
    if limit is not None:
        if limit < 1:
            raise InputError(f"must be ≥ 1, got {limit}", field="limit")
        frames = frames[:limit]

    from floorline.perception.column_agreement import ColumnAgreement

    counter = ConfusionCounter()
    boundary = BoundaryErrorAccumulator()
    columns = ColumnAgreement(dataset.rig)
    times_ms: list[float] = []
    iterator: Any = frames
    if progress:
        from tqdm import tqdm

        iterator = tqdm(frames, desc=f"evaluate {split}", unit="frame", file=sys.stderr, leave=False)
    for rec in iterator:
        image = dataset.image(rec.id)
        if against == "gt":
            ref = dataset.gt(rec.id)
            if ref is None:
                raise InputError(
                    f"frame {rec.id} has no ground truth (not simulated data); use --against labels",
                    path=dataset.path,
                    field="gt",
                )
        else:
            ref = dataset.label(rec.id)
        t0 = time.perf_counter()
        pred = np.asarray(segmenter.predict(image))
        times_ms.append((time.perf_counter() - t0) * 1e3)
        if pred.shape != ref.shape:
            raise InputError(
                f"segmenter returned a {pred.shape} mask for a {ref.shape} frame {rec.id}",
                field="mask",
            )
        counter.update(pred, ref)
        boundary.update(pred, ref)
        columns.update(pred, ref)

    iou = counter.iou()
    stats = boundary.stats()
    return {
        "frames": len(frames),
        "miou": _finite(counter.miou()),
        "iou": {"drivable": _finite(iou["drivable"]), "non_drivable": _finite(iou["non_drivable"])},
        "boundary_px": {
            "median": _finite(stats["median"]),
            "p95": _finite(stats["p95"]),
            "within_2px": _finite(stats["within_2px"]),
            "within_5px": _finite(stats["within_5px"]),
            "columns": int(stats["columns"]),
        },
        "columns_m": {k: _finite(v) if isinstance(v, float) else v for k, v in columns.stats().items()},
        "against": against,
        "split": split,
        "pixels": counter.pixels,
        "ms_per_frame": {
            "median": float(np.median(times_ms)),
            "p95": float(np.percentile(times_ms, 95)),
        },
        "model": getattr(segmenter, "name", type(segmenter).__name__),
        "backend": getattr(segmenter, "backend", None),
    }
