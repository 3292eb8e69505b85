"""Compare segmentation models on a training run's *validation worlds* against weak labels.

The validation worlds are train-split worlds the run held out (metrics.json ``split``); weak labels are
what a robot has. Neither ground truth nor test-split frames take part, so this may *select* a model
(the bundled model was trained on other train-split worlds, so the held-out worlds are unseen by both).

    python benchmarks/compare_models_val.py data/default-model-v3/train data/default-model-v3/run \
        default runs/refresh-v3/model.onnx
"""

from __future__ import annotations

import argparse
import copy
import json
from dataclasses import replace
from pathlib import Path

from _pool import write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset", type=Path)
    ap.add_argument(
        "held",
        type=Path,
        help="a training run (metrics.json) or a split folder "
        "(val_worlds.json, from scripts/split_dataset_worlds.py) naming the held-out worlds",
    )
    ap.add_argument("models", nargs="+", help="model specs (default, a run folder, .onnx)")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json-out", type=Path, default=None)
    a = ap.parse_args()
    from floorline.dataset import Dataset
    from floorline.segmentation.evaluate import evaluate
    from floorline.segmentation.runtime import load_segmenter

    ds = Dataset.open(a.dataset)
    if (a.held / "val_worlds.json").is_file():
        val_worlds = set(json.loads((a.held / "val_worlds.json").read_text()))
    else:
        split = json.loads((a.held / "metrics.json").read_text())["split"]
        val = split["val_worlds"]
        # older runs list only the training worlds
        val_worlds = (
            set(val) if isinstance(val, list) else {f.world for f in ds.frames} - set(split["train_worlds"])
        )
    sub = copy.copy(ds)
    sub.frames = [replace(f, split="val") for f in ds.frames if f.world in val_worlds]
    out = {"dataset": str(a.dataset), "val_worlds": len(val_worlds), "frames": len(sub.frames), "models": {}}
    for spec in a.models:
        seg = load_segmenter(spec, backend="onnx", threads=a.threads)
        r = evaluate(seg, sub, "val", "labels", progress=True, limit=a.limit)
        out["models"][spec] = {
            "miou": r["miou"],
            "boundary_p95_px": r["boundary_px"]["p95"],
            "miss_rate": r["columns_m"]["miss_rate"],
            "false_near_rate": r["columns_m"]["false_near_rate"],
            "columns_m": r["columns_m"],
        }
        print(spec, out["models"][spec], flush=True)
    print(json.dumps(out, indent=1))
    write_json(a.json_out, out)


if __name__ == "__main__":
    main()
