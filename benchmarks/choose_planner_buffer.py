"""Choose the local planner's preferred buffer on TRAIN-split worlds (issue 10 item 5).

The first round's 0.2 m was chosen by looking at the test benchmark's own failures; this script picks
it again on train-split seeds that no benchmark reports on. Every (world, mode, buffer) episode runs
the whole stack; the buffer with the highest success (then fewest collisions, then SPL) wins.

    python benchmarks/choose_planner_buffer.py --worlds 8 --seed 9000 --buffers 0.1,0.15,0.2,0.3 \
        --modes oracle,lidar --workers 2 --out benchmarks/results/buffer-choice.json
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
    from floorline.navigation.stack import StackConfig
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, mode, buffer_m, max_time = args
    world = generate_world(style, seed, "train")
    res = run_world(world, RigConfig(), mode, max_time_s=max_time, seed=seed, threads=1,
                    stack=StackConfig(preferred_buffer_m=buffer_m))  # fmt: skip
    return {"world": world.name, "mode": mode, "buffer_m": buffer_m, "success": res.success,
            "collision": res.collision, "cause": res.failure_cause, "spl": res.spl}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--seed", type=int, default=9000)
    ap.add_argument("--buffers", default="0.1,0.15,0.2,0.3")
    ap.add_argument("--modes", default="oracle,lidar")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    buffers = [float(b) for b in a.buffers.split(",")]
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, m, b, a.max_time)
            for i in range(a.worlds) for m in a.modes.split(",") for b in buffers]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {}
    for b in buffers:
        rs = [r for r in rows if r["buffer_m"] == b]
        table[b] = {"episodes": len(rs), "success": sum(r["success"] for r in rs),
                    "collisions": sum(r["collision"] for r in rs), "spl": sum(r["spl"] for r in rs) / len(rs)}  # fmt: skip
    best = max(buffers, key=lambda b: (table[b]["success"], -table[b]["collisions"], table[b]["spl"]))
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "modes": a.modes, "per_buffer": table,
           "chosen_buffer_m": best, "rows": rows}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
