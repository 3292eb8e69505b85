"""Does the segmenter's confidence in the map (issue 11 item 5) cut false blockages without more
collisions? ``model`` drives the same worlds twice in one sweep: with confidence weighting (each
obstacle ray's log-odds increment scaled by how sure the network is, the default) and without.

Per setting: arrivals, collisions, false-obstacle failures (the referee's cause: the robot ended blocked
with false credible cells in its way), and the final costmaps' false cells (credible, no true surface
within 0.15 m), all and those within 0.6 m of a true surface, where they narrow a door or a gap.

Test-split worlds from a seed range never used to choose anything report the effect; the setting was
not chosen on them.

    python benchmarks/compare_confidence.py --worlds 16 --seed 22100 --workers 2 \
        --out benchmarks/results/confidence-r5.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _pool import run_jobs, write_json

STYLES = ("office", "home", "corridor", "field")


def run_one(args: tuple[str, int, str, bool, float]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, split, weighting, max_time = args
    world = generate_world(style, seed, split)
    rig = RigConfig()
    perception = make_perception("model", rig, threads=1)
    perception.confidence_weighting = weighting
    res = run_world(world, rig, "model", max_time_s=max_time, seed=seed, perception=perception)
    return {"world": world.name, "confidence_weighting": weighting, "success": res.success,
            "collision": res.collision, "cause": res.failure_cause, "spl": res.spl,
            "collided_with": res.collided_with, "false_cells": res.false_cells,
            "false_cells_narrow": res.false_cells_narrow}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=16)
    ap.add_argument("--seed", type=int, default=22100)
    ap.add_argument("--split", default="test")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, a.split, w, a.max_time)
            for i in range(a.worlds) for w in (True, False)]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {}
    for w in (True, False):
        rs = [r for r in rows if r["confidence_weighting"] == w]
        table["weighted" if w else "unweighted"] = {
            "episodes": len(rs), "success": sum(r["success"] for r in rs),
            "collisions": sum(r["collision"] for r in rs),
            "false_obstacle_failures": sum(r["cause"] == "false_obstacle" for r in rs),
            "false_cells": sum(r["false_cells"] or 0 for r in rs),
            "false_cells_narrow": sum(r["false_cells_narrow"] or 0 for r in rs),
            "spl": round(sum(r["spl"] for r in rs) / len(rs), 3),
        }  # fmt: skip
    out = {"split": a.split, "seed": a.seed, "worlds": a.worlds, "per_setting": table,
           "rows": sorted(rows, key=lambda r: (r["world"], not r["confidence_weighting"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
