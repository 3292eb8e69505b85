"""Choose the camera's floor threshold (``SegmenterPerception.floor_threshold``) on TRAIN-split worlds.

The network's argmax calls a pixel floor at P(drivable) ≥ 0.5. Thin parts it half-recognises (a chair
leg in the floor's own texture: P ≈ 0.7–0.9, measured on corridor-train-9402) then pass as floor and
the robot drives into them. A stricter threshold turns them into obstacles, and also turns doubtful
floor into false obstacles that can shut a door. Each candidate drives ``model`` through the same
train-split worlds; the best arrival count wins, then fewer collisions, then SPL. No test-split world
takes part.

    python benchmarks/choose_floor_threshold.py --worlds 24 --seed 9500 --thresholds 0.5,0.75,0.9 \
        --workers 2 --out benchmarks/results/floor-threshold-choice.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _pool import best_key, run_jobs, tally, write_json

STYLES = ("office", "home", "corridor", "field")


def run_one(args: tuple[str, int, float, float, str]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import SegmenterPerception
    from floorline.rig import RigConfig
    from floorline.segmentation.runtime import load_segmenter
    from floorline.worlds.generator import generate_world

    style, seed, tau, max_time, model = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    perception = SegmenterPerception(rig, load_segmenter(model, threads=1), name="model", floor_threshold=tau)
    res = run_world(world, rig, "model", max_time_s=max_time, seed=seed, perception=perception)
    return {"world": world.name, "mode": "model", "threshold": tau, "success": res.success,
            "collision": res.collision, "cause": res.failure_cause, "spl": res.spl, "time_s": res.time_s,
            "recoveries": res.recoveries, "collided_with": res.collided_with,
            "false_cells": res.false_cells, "min_clearance_m": res.min_clearance_m}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=24)
    ap.add_argument("--seed", type=int, default=9500)
    ap.add_argument("--thresholds", default="0.5,0.75,0.9")
    ap.add_argument("--model", default="default")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    taus = [float(t) for t in a.thresholds.split(",")]
    jobs = [
        (STYLES[i % len(STYLES)], a.seed + i, t, a.max_time, a.model) for i in range(a.worlds) for t in taus
    ]
    rows = run_jobs(run_one, jobs, a.workers)
    table = {str(t): tally([r for r in rows if r["threshold"] == t]) for t in taus}
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "model": a.model, "per_threshold": table,
           "chosen_threshold": float(best_key(table)),
           "rows": sorted(rows, key=lambda r: (r["threshold"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
