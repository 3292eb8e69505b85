"""Compare segmentation models on a training run's *validation worlds* against weak labels.

The validation worlds are train-split worlds the run held out (metrics.json ``split``); weak labels are
what a robot has. Neither ground truth nor test-split frames take part, so this may *select* a model
(the bundled model was trained on other train-split worlds, so the held-out worlds are unseen by both).

    python benchmarks/compare_models_val.py data/default-model-v3/train data/default-model-v3/run16 \
        default data/default-model-v3/run16 --limit 400
"""

from __future__ import annotations

import argparse
import copy
import json
from dataclasses import replace
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset", type=Path)
    ap.add_argument("run", type=Path, help="the training run whose held-out worlds are scored")
    ap.add_argument("models", nargs="+", help="model specs (default, a run folder, .onnx)")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    from floorline.dataset import Dataset
    from floorline.segmentation.evaluate import evaluate
    from floorline.segmentation.runtime import load_segmenter

    metrics = json.loads((a.run / "metrics.json").read_text())
    ds = Dataset.open(a.dataset)
    val = metrics["split"]["val_worlds"]
    if isinstance(val, list):
        val_worlds = set(val)
    else:  # older runs list only the training worlds
        val_worlds = {f.world for f in ds.frames} - set(metrics["split"]["train_worlds"])
    sub = copy.copy(ds)
    sub.frames = [replace(f, split="val") for f in ds.frames if f.world in val_worlds]
    out = {"dataset": str(a.dataset), "val_worlds": len(val_worlds), "frames": len(sub.frames), "models": {}}
    for spec in a.models:
        seg = load_segmenter(spec, backend="onnx" if spec == "default" else "auto", threads=a.threads)
        r = evaluate(seg, sub, "val", "labels", progress=True, limit=a.limit)
        out["models"][spec] = {"miou": r["miou"], "boundary_p95_px": r["boundary_px"]["p95"]}
        print(spec, out["models"][spec], flush=True)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
