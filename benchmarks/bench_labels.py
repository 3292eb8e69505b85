"""Weak-label quality and throughput (issue 2, item 7).

Collects ``--worlds`` generated test-split worlds × ``--frames-per-world`` frames (default 10 × 20 =
200) with ``floorline.collect``, then, from the stored scans, labels every frame with both projection
variants (``contact``, the default, and ``lidar-height``) and scores them against the simulator's
ground truth (meanIoU from summed counts, per-column boundary error). Throughputs:

- collection: frames written per wall-clock second of the whole ``collect`` run (world building,
  trajectory, render, scan, label, ground truth, PNG/NPY writes, fsyncs);
- labelling: frames per second of ``weak_label`` alone (scans in memory, after one warm-up call).

Usage: ``.venv/bin/python benchmarks/bench_labels.py [--out out/bench_labels] [--json]``. Prints one
JSON object on stdout; also writes ``report.json`` and a contact sheet of the default labels.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


# floorline modules import mujoco lazily, but set the GL backend above before anything can.
from floorline.bench.label_report import contact_sheet, score_labels
from floorline.collect import collect, generate_worlds
from floorline.dataset import Dataset
from floorline.labeling import LabelConfig, weak_label
from floorline.rig import RigConfig


def _cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench_labels"))
    ap.add_argument("--worlds", type=int, default=10)
    ap.add_argument("--frames-per-world", type=int, default=20)
    ap.add_argument("--style", default="mixed")
    ap.add_argument("--seed", type=int, default=100)
    args = ap.parse_args(argv)

    rig = RigConfig()
    ds_path = args.out / "dataset"
    if ds_path.exists():
        shutil.rmtree(ds_path)
    args.out.mkdir(parents=True, exist_ok=True)
    pairs = generate_worlds(args.worlds, args.style, args.seed, "test")
    worlds = [w for w, _ in pairs]
    t0 = time.perf_counter()
    res = collect(
        worlds,
        rig,
        ds_path,
        frames_per_world=args.frames_per_world,
        split="test",
        seed=args.seed,
        meta={"seeds": {"worlds": [s for _, s in pairs]}},
        save_worlds=True,
    )
    collect_s = time.perf_counter() - t0

    ds = Dataset.open(ds_path)
    scans = [ds.scan(f.id) for f in ds.frames]
    gts = [ds.gt(f.id) for f in ds.frames]
    variants = {}
    for project_at in ("contact", "lidar-height"):
        cfg = LabelConfig(project_at=project_at)
        weak_label(scans[0], rig, cfg)  # warm-up: per-rig tables are built once
        t = time.perf_counter()
        labels = [weak_label(s, rig, cfg) for s in scans]
        label_s = time.perf_counter() - t
        rep = score_labels(zip(labels, gts))
        rep["labels_per_s"] = len(labels) / label_s
        variants[project_at] = rep
    sheet = contact_sheet(ds, args.out / "contact_sheet.png", n_frames=8)
    # Per-frame meanIoU of the default labels, to find the worst frames quickly.
    per_frame = [(f.id, score_labels([(ds.label(f.id), g)])["label_miou"]) for f, g in zip(ds.frames, gts)]
    worst = sorted((m, i) for i, m in per_frame if m is not None)[:8]
    result = {
        "machine": f"{os.cpu_count()}-core CPU, {_cpu_model()}",
        "python": sys.version.split()[0],
        "frames": len(ds),
        "worlds": [w.name for w in worlds],
        "collect_frames_per_s": res.written / collect_s,
        "collect_seconds": collect_s,
        "variants": variants,
        "worst_frames_default": [{"id": i, "miou": m} for m, i in worst],
        "contact_sheet": str(sheet),
    }
    (args.out / "report.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
