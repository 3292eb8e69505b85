"""Choose the camera modes' overhang height (``Perception.overhang_height_m``) on TRAIN-split worlds.

A camera places an obstacle where the floor meets its outline. For an object that overhangs its
floor contact (a seat over its legs, a ball, a rock) that floor point lies behind the object's
surface, and the robot meets the object sooner than the map says (issue 11 item 4). With an
overhang height z the obstacle is placed where the junction ray is z above the floor instead
(``frame_obstacles``). ``oracle`` masks isolate the geometry from segmentation errors; the value
chosen here is used by every camera mode. No test-split world takes part.

    python benchmarks/choose_overhang_height.py --worlds 12 --seed 9200 --heights 0,0.04,0.08,0.12 \
        --workers 2 --out benchmarks/results/overhang-choice.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _pool import run_jobs, write_json

STYLES = ("office", "home", "corridor", "field")


def run_one(args: tuple[str, int, str, float, float]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, mode, z, max_time = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    perception = make_perception(mode, rig, threads=1)
    perception.overhang_height_m = z
    res = run_world(world, rig, mode, max_time_s=max_time, seed=seed, perception=perception)
    return {"world": world.name, "mode": mode, "overhang_m": z, "success": res.success,
            "collision": res.collision, "cause": res.failure_cause, "spl": res.spl,
            "min_clearance_m": res.min_clearance_m}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=12)
    ap.add_argument("--seed", type=int, default=9200)
    ap.add_argument("--heights", default="0,0.04,0.08,0.12")
    ap.add_argument("--modes", default="oracle")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=90.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    heights = [float(h) for h in a.heights.split(",")]
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, m, z, a.max_time)
            for i in range(a.worlds) for m in a.modes.split(",") for z in heights]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {}
    for z in heights:
        rs = [r for r in rows if r["overhang_m"] == z]
        table[z] = {"episodes": len(rs), "success": sum(r["success"] for r in rs),
                    "collisions": sum(r["collision"] for r in rs),
                    "spl": round(sum(r["spl"] for r in rs) / len(rs), 3)}  # fmt: skip
    best = max(heights, key=lambda z: (table[z]["success"], -table[z]["collisions"], table[z]["spl"]))
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "modes": a.modes, "per_height": table,
           "chosen_overhang_m": best, "rows": sorted(rows, key=lambda r: (r["overhang_m"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
