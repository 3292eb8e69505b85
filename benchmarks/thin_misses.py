"""Near obstacle columns missed, split into thin foreground obstacles and the rest (weak labels).

On a training run's held-out train-split worlds (weak labels only: this may select), per image column
of every frame: a *near obstacle* column has a weak-label junction within 2.5 m of the camera's floor
point; it is *thin* when the label's junction 6 cm to its left and to its right (at that distance,
at least 2 px) lies more than 0.3 m farther, i.e. a pole or a leg in front of a background. A column
is missed unless the model's column scan has an obstacle no more than 0.2 m beyond the label's
(``floorline.perception.column_agreement``'s test, here per column of the full-size frame).

    python benchmarks/thin_misses.py data/r9/train data/r9/run default data/r9/refresh/model.onnx
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _pool import write_json

NEAR_M = 2.5
TOL_M = 0.2
SIDE_M = 0.06
STEP_M = 0.3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset", type=Path)
    ap.add_argument("held", type=Path, help="a training run (metrics.json) naming the held-out worlds")
    ap.add_argument("models", nargs="+")
    ap.add_argument("--json-out", type=Path, default=None)
    ap.add_argument(
        "--squeeze",
        type=float,
        default=1.0,
        help="narrow every frame and its label by this factor first (segmentation.data.squeeze_columns): "
        "poles as thin as 3.6 cm x factor, to ask how a model does on poles thinner than the train split's",
    )
    a = ap.parse_args()
    from floorline.dataset import Dataset
    from floorline.perception.column_agreement import compare_columns
    from floorline.segmentation.data import squeeze_columns
    from floorline.segmentation.runtime import load_segmenter

    ds = Dataset.open(a.dataset)
    val = set(json.loads((a.held / "metrics.json").read_text())["split"]["val_worlds"])
    frames = [f for f in ds.frames if f.world in val]
    fx = ds.rig.camera.fx
    out: dict = {"dataset": str(a.dataset), "frames": len(frames), "squeeze": a.squeeze, "models": {}}
    for spec in a.models:
        seg = load_segmenter(spec, backend="onnx", threads=2)
        counts = {"thin": [0, 0], "other": [0, 0]}
        for rec in frames:
            ref = ds.label(rec.id)
            image = np.asarray(ds.image(rec.id))
            if a.squeeze < 1.0:
                # centred; the label keeps every obstacle pixel (the most cautious of those it covers)
                image, ref = squeeze_columns(image, np.asarray(ref, dtype=np.uint8), a.squeeze, 0.5)
            pred = np.asarray(seg.predict(image))
            c = compare_columns(pred, ref, ds.rig, NEAR_M, TOL_M, column_step=1)
            near = c.near
            # a neighbour without a real obstacle counts as background at infinity
            d = np.where(c.ref_obstacle, c.ref_dist, np.inf)
            # lateral offset of 6 cm at the column's distance, in pixels (at least 2)
            k = np.maximum(2, np.ceil(SIDE_M * fx / np.where(near, d, 1.0))).astype(int)
            cols = c.columns
            left, right = cols - k, cols + k
            inside = (left >= 0) & (right < len(cols))
            thin = np.zeros_like(near)
            idx = np.flatnonzero(near & inside)
            thin[idx] = (d[left[idx]] > d[idx] + STEP_M) & (d[right[idx]] > d[idx] + STEP_M)
            for name, m in (("thin", near & thin), ("other", near & ~thin)):
                counts[name][0] += int(m.sum())
                counts[name][1] += int((m & c.missed).sum())
        out["models"][spec] = {
            name: {"columns": n, "missed": miss, "miss_rate": miss / n if n else None}
            for name, (n, miss) in counts.items()
        }
        print(spec, json.dumps(out["models"][spec]), flush=True)
    write_json(a.json_out, out)


if __name__ == "__main__":
    main()
