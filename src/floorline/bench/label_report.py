"""How good are the weak labels? IoU and boundary error against simulator ground truth, and a contact sheet.

Metrics follow DESIGN §6 (``floorline.labeling.metrics``): per-class IoU from intersection and union
counts summed over all frames (ignore pixels of the label left out), meanIoU their mean; per-column
boundary error in pixels (the row where the bottom drivable run ends, label vs ground truth, over the
columns the label covers) with median, 95th percentile and the fractions within 2 and 5 px; the
ignored fraction is the share of label pixels that are 255 (columns without a lidar return).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from floorline.labeling.metrics import BoundaryErrorAccumulator, ConfusionCounter, boundary_rows

# Overlay colours (RGB): drivable green, non-drivable red; ignore is shown greyed out.
_COLOURS = {1: (0, 200, 70), 0: (230, 40, 40)}
_ALPHA = 0.45


def _finite(x: float) -> float | None:
    """JSON has no NaN: missing statistics become null."""
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def score_labels(pairs: Iterable[tuple[np.ndarray, np.ndarray | None]]) -> dict[str, Any]:
    """Score ``(label, gt)`` mask pairs (H×W uint8; ``gt`` may be None for frames without ground truth).

    Returns the ``dataset report`` JSON fields: ``frames``, ``frames_with_gt``, ``label_miou``,
    ``label_iou {drivable, non_drivable}``, ``boundary_px {median, p95, within_2px, within_5px,
    columns}``, ``ignored_fraction``. IoU and boundary fields are null without ground truth.
    """
    conf = ConfusionCounter()
    bnd = BoundaryErrorAccumulator()
    frames = with_gt = 0
    ignored = pixels = 0
    for label, gt in pairs:
        label = np.asarray(label)
        frames += 1
        ignored += int(np.count_nonzero(label == 255))
        pixels += label.size
        if gt is None:
            continue
        with_gt += 1
        conf.update(label, gt)
        bnd.update(label, gt)
    iou = conf.iou() if with_gt else {"drivable": math.nan, "non_drivable": math.nan}
    b = bnd.stats()
    return {
        "frames": frames,
        "frames_with_gt": with_gt,
        "label_miou": _finite(conf.miou()) if with_gt else None,
        "label_iou": {"drivable": _finite(iou["drivable"]), "non_drivable": _finite(iou["non_drivable"])},
        "boundary_px": {
            "median": _finite(b["median"]),
            "p95": _finite(b["p95"]),
            "within_2px": _finite(b["within_2px"]),
            "within_5px": _finite(b["within_5px"]),
            "columns": int(b["columns"]),
        },
        "ignored_fraction": ignored / pixels if pixels else None,
    }


def dataset_label_report(
    ds: Any, frame_ids: Iterable[int] | None = None, progress: bool = False
) -> dict[str, Any]:
    """:func:`score_labels` over a :class:`~floorline.dataset.Dataset`'s stored labels and ground truth."""
    ids = [f.id for f in ds.frames] if frame_ids is None else list(frame_ids)
    it: Iterable[int] = ids
    if progress:
        from tqdm import tqdm

        it = tqdm(ids, desc="report", unit="frame", file=sys.stderr)
    rep = score_labels((ds.label(i), ds.gt(i)) for i in it)
    rep["dataset"] = str(ds.path)
    rep["label_settings"] = ds.meta.get("label")
    return rep


def overlay(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``rgb`` tinted by ``mask`` (1 green, 0 red, 255 greyed out), H×W×3 uint8."""
    out = rgb.astype(np.float32)
    for value, colour in _COLOURS.items():
        m = mask == value
        out[m] = (1 - _ALPHA) * out[m] + _ALPHA * np.asarray(colour, np.float32)
    ign = mask == 255
    grey = out[ign].mean(axis=-1, keepdims=True)
    out[ign] = 0.5 * grey + 40.0
    return np.clip(out, 0, 255).astype(np.uint8)


def _draw_rows(img: np.ndarray, rows: np.ndarray, colour: tuple[int, int, int]) -> None:
    """Mark each column's boundary row (NaN = none) in place, 2 px thick."""
    h = img.shape[0]
    cols = np.flatnonzero(np.isfinite(rows) & (rows >= 0))
    r = rows[cols].astype(int)
    for dr in (0, 1):
        img[np.clip(r + dr, 0, h - 1), cols] = colour


def contact_sheet(
    ds: Any, path: str | Path, n_frames: int = 6, frame_ids: list[int] | None = None, tile_width: int = 320
) -> Path:
    """A PNG with one row per frame: image | weak label overlay | ground truth overlay.

    The ground-truth panel also marks the label's boundary row (yellow) so boundary errors show as
    the gap between the yellow line and the green/red edge. Frames are spread evenly over the dataset
    unless ``frame_ids`` is given.
    """
    import cv2
    from PIL import Image, ImageDraw

    path = Path(path)
    if frame_ids is None:
        n = len(ds.frames)
        k = min(n_frames, n)
        frame_ids = sorted({round(float(x)) for x in np.linspace(0, n - 1, k)}) if k else []
    cam = ds.rig.camera
    tw = tile_width
    th = round(cam.height * tw / cam.width)
    header = 18
    pad = 4
    sheet = Image.new("RGB", (3 * tw + 4 * pad, len(frame_ids) * (th + header + pad) + pad), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for r, fid in enumerate(frame_ids):
        rec = ds.frames[fid]
        rgb = ds.image(fid)
        label = ds.label(fid)
        gt = ds.gt(fid)
        panels = [rgb, overlay(rgb, label)]
        if gt is not None:
            g = overlay(rgb, gt)
            _draw_rows(g, boundary_rows(label), (255, 230, 0))
            panels.append(g)
        else:
            panels.append(np.zeros_like(rgb))
        y0 = pad + r * (th + header + pad)
        titles = [
            f"#{fid} {rec.world}",
            "weak label",
            "ground truth (+ label boundary)" if gt is not None else "no gt",
        ]
        for c, (panel, title) in enumerate(zip(panels, titles)):
            x0 = pad + c * (tw + pad)
            small = cv2.resize(panel, (tw, th), interpolation=cv2.INTER_AREA)
            sheet.paste(Image.fromarray(small), (x0, y0 + header))
            draw.text((x0 + 2, y0 + 3), title, fill=(230, 230, 230))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    sheet.save(tmp, format="PNG")
    tmp.replace(path)
    return path
