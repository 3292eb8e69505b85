"""The test frames a segmenter gets most wrong, as one picture.

Scores every frame of a dataset split against the simulator's ground truth (per-frame meanIoU, the
same counts as ``floorline evaluate`` but not summed), prints the per-frame distribution, and draws
the ``--worst`` lowest frames: the camera image with the ground truth's boundary row per column in
green and the prediction's in red; pixels the prediction calls drivable but are not are tinted red,
the reverse blue.

Usage: ``.venv/bin/python benchmarks/segmentation_worst_frames.py MODEL DATASET --out FIG.png
[--split test] [--worst 6] [--json]`` (MODEL as for ``floorline evaluate``: ``default``, a run
folder, a ``.pt`` or ``.onnx``). Prints one JSON object on stdout with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from floorline.dataset import Dataset
from floorline.labeling.metrics import boundary_rows, miou
from floorline.segmentation.runtime import load_segmenter


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="Figure (PNG).")
    ap.add_argument("--split", default="test")
    ap.add_argument("--worst", type=int, default=6)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    ds = Dataset.open(args.dataset)
    seg = load_segmenter(args.model, threads=2)
    frames = [f for f in ds.frames if f.split == args.split]
    if not frames:
        print(f"{args.dataset}: no frames in split {args.split!r}", file=sys.stderr)
        return 2
    scored = []
    for rec in frames:
        image, gt = ds.image(rec.id), ds.gt(rec.id)
        pred = np.asarray(seg.predict(image))
        scored.append((miou(pred, gt), rec, image, gt, pred))
    scored.sort(key=lambda s: s[0])
    values = np.array([s[0] for s in scored])

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = scored[: args.worst]
    cols = 3
    rows = int(np.ceil(len(worst) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), dpi=90, squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (score, rec, image, gt, pred) in zip(axes.flat, worst):
        shown = image.astype(np.float32) / 255.0
        false_free = (pred == 1) & (gt == 0)  # obstacle called floor: the dangerous error
        false_obst = (pred == 0) & (gt == 1)
        shown[false_free] = 0.5 * shown[false_free] + 0.5 * np.array([1.0, 0.0, 0.0])
        shown[false_obst] = 0.5 * shown[false_obst] + 0.5 * np.array([0.0, 0.3, 1.0])
        ax.imshow(shown)
        u = np.arange(gt.shape[1])
        ax.plot(u, boundary_rows(gt), color="lime", lw=1.0)
        ax.plot(u, boundary_rows(pred), color="red", lw=1.0)
        ax.set_title(f"{rec.world} #{rec.id}: mIoU {score:.3f}", fontsize=9)
    fig.suptitle(
        f"{args.model} on {args.dataset} ({args.split}): the {len(worst)} worst of {len(values)} frames\n"
        "green: true boundary, red: predicted; red tint: obstacle read as floor, blue: floor read as obstacle",
        fontsize=9,
    )
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    plt.close(fig)

    summary = {
        "model": args.model,
        "dataset": str(args.dataset),
        "frames": len(values),
        "per_frame_miou": {
            "min": float(values.min()),
            "p10": float(np.percentile(values, 10)),
            "median": float(np.median(values)),
            "below_0.9": int((values < 0.9).sum()),
            "below_0.99": int((values < 0.99).sum()),
        },
        "worst": [{"frame": s[1].id, "world": s[1].world, "miou": s[0]} for s in worst],
        "figure": str(args.out),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
