"""Write the training worlds of DATASET (``split_by_world``, as ``floorline train`` holds them out) as a
dataset of their own, so that a fine-tune sees exactly the worlds a training run would train on and
the held-out worlds stay unseen for selection.

    python scripts/split_dataset_worlds.py DATASET OUT [--val-fraction 0.2] [--seed 0]

OUT holds links to DATASET's images, labels, ground truth and scans, and its own frames.jsonl (ids
renumbered 0, 1, ...) and meta.json; OUT/val_worlds.json lists the held-out worlds. Files are written
through a temporary name and renamed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--val-fraction", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    from floorline.errors import InputError
    from floorline.segmentation.data import split_by_world

    src = a.dataset / "frames.jsonl"
    if not src.is_file():
        print(f"error: {src}: no such file (not a dataset folder)", file=sys.stderr)
        raise SystemExit(2)
    from floorline.dataset import Dataset

    try:
        ds = Dataset.open(a.dataset)
        split = split_by_world(ds.frames, a.val_fraction, a.seed)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc
    keep = set(split.train_worlds)
    a.out.mkdir(parents=True, exist_ok=True)
    for name in ("camera.yaml", "rig.yaml", "images", "labels", "gt", "scans", "worlds"):
        link, target = a.out / name, (a.dataset / name).resolve()
        if target.exists() and not link.exists():
            os.symlink(target, link)
    rows = []
    for line in src.read_text().splitlines():
        rec = json.loads(line)
        if rec["world"] in keep:
            rec["id"] = len(rows)
            rows.append(json.dumps(rec))
    meta = json.loads((a.dataset / "meta.json").read_text())
    meta.pop("counts", None)
    meta["derived_from"] = {"dataset": str(a.dataset), "train_worlds_of": "split_by_world",
                            "val_fraction": a.val_fraction, "seed": a.seed}  # fmt: skip
    _write(a.out / "meta.json", json.dumps(meta, indent=1))
    _write(a.out / "val_worlds.json", json.dumps(sorted(split.val_worlds), indent=1))
    _write(a.out / "frames.jsonl", "\n".join(rows) + "\n")
    print(f"wrote {a.out}: {len(rows)} frames of {len(keep)} worlds ({len(split.val_worlds)} held out)")


if __name__ == "__main__":
    main()
