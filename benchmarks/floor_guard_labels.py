"""What the floor guard does to a dataset's weak labels, scored against the simulator's ground truth.

A description, not a choice: the guard's settings were set beforehand (``FloorGuardConfig``'s
docstring) and its use is decided by driving on train-split worlds (``choose_adapt_guard.py``).
Counted at the training size (320×240) over every frame of DATASET:

- ``floor_labels``: pixels the weak label calls drivable;
- ``wrong_floor``: of those, pixels the ground truth calls not drivable (bases below the scan
  plane, the floor beneath an overhang the scan plane misses);
- ``ignored``: pixels the guard turns to 255, and how many of them are ``wrong_floor``
  (``ignored_wrong``) or truly drivable (``ignored_floor``, training signal given up).

    python benchmarks/floor_guard_labels.py DATASET [--json-out FILE] [--figure PNG]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np
from _pool import write_json

SIZE = (320, 240)


def _colour(mask: np.ndarray) -> np.ndarray:
    out = np.zeros((*mask.shape, 3), np.uint8)
    out[mask == 1] = (0, 160, 0)
    out[mask == 0] = (160, 0, 0)
    out[mask == 255] = (255, 220, 0)
    return out


def main() -> None:
    from floorline.dataset import Dataset
    from floorline.labeling.floor_guard import FloorGuardConfig, guard_floor_labels
    from floorline.segmentation.data import floor_geometry, resize_pair

    ap = argparse.ArgumentParser()
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--json-out", type=Path, default=None)
    ap.add_argument("--figure", type=Path, default=None, help="the frames the guard changes most")
    ap.add_argument("--max-frames", type=int, default=0, help="every n-th frame so that at most this many")
    a = ap.parse_args()
    ds = Dataset.open(a.dataset)
    floor = floor_geometry(ds, SIZE)
    cfg = FloorGuardConfig()
    frames = list(ds.frames)
    if a.max_frames and len(frames) > a.max_frames:
        frames = frames[:: -(-len(frames) // a.max_frames)]
    keys = ("floor_labels", "wrong_floor", "ignored", "ignored_wrong", "ignored_floor")
    tot = dict.fromkeys(keys, 0)
    worst: list[tuple[int, np.ndarray]] = []
    seconds = 0.0
    for rec in frames:
        gt_full = ds.gt(rec.id)
        if gt_full is None:
            continue
        img, lbl = resize_pair(np.asarray(ds.image(rec.id)), np.asarray(ds.label(rec.id), np.uint8), SIZE)
        gt = cv2.resize(np.asarray(gt_full, np.uint8), SIZE, interpolation=cv2.INTER_NEAREST)
        t0 = time.perf_counter()
        out = guard_floor_labels(img, lbl, floor, cfg)
        seconds += time.perf_counter() - t0
        changed = out != lbl
        wrong = (lbl == 1) & (gt == 0)
        for k, v in zip(keys, (lbl == 1, wrong, changed, changed & wrong, changed & (gt == 1)), strict=True):
            tot[k] += int(v.sum())
        if a.figure is not None:
            worst.append((int(changed.sum()), np.hstack([img, _colour(lbl), _colour(out), _colour(gt)])))
            worst = sorted(worst, key=lambda t: -t[0])[:6]
    n = len(frames)
    result = {
        "dataset": str(a.dataset),
        "frames": n,
        "size": SIZE,
        **tot,
        "share_of_wrong_floor_ignored": round(tot["ignored_wrong"] / max(tot["wrong_floor"], 1), 4),
        "share_of_ignored_that_is_wrong_floor": round(tot["ignored_wrong"] / max(tot["ignored"], 1), 4),
        "share_of_floor_labels_ignored": round(tot["ignored"] / max(tot["floor_labels"], 1), 4),
        "guard_ms_per_frame": round(1000.0 * seconds / max(n, 1), 2),
    }
    print(json.dumps(result, indent=1))
    write_json(a.json_out, result)
    if a.figure is not None and worst:
        # columns: image, weak label, guarded label, ground truth (green floor, red not, yellow ignored)
        a.figure.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(a.figure), cv2.cvtColor(np.vstack([t[1] for t in worst]), cv2.COLOR_RGB2BGR))


if __name__ == "__main__":
    main()
