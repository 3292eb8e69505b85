"""Choose the controller's regulated speed floor (``SpeedLimits.regulated_min_speed_mps``) on TRAIN-split
worlds.

Near an obstacle the clearance ramp slows the robot towards zero: 1 cm above the stop clearance it
creeps at about 1 cm/s, and the progress checker (0.5 m in 10 s) reads that as a stall. Nav2's
Regulated Pure Pursuit keeps a floor under its regulation (``regulated_linear_scaling_min_speed``).
Each candidate floor drives the same train-split worlds; the best arrival count wins, then fewer
collisions, then SPL. No test-split world takes part.

    python benchmarks/choose_regulated_speed.py --worlds 80 --seed 9300 --floors 0,0.1,0.25 \
        --modes lidar --workers 2 --out benchmarks/results/regulated-speed-choice.json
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
    from floorline.control import LQRConfig, SpeedLimits
    from floorline.navigation.episode import run_world
    from floorline.navigation.stack import StackConfig
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, mode, floor, max_time = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    stack = StackConfig(
        controller=LQRConfig(limits=SpeedLimits(regulated_min_speed_mps=floor))
    )  # explicit: wins
    res = run_world(world, rig, mode, max_time_s=max_time, seed=seed, perception=make_perception(mode, rig, threads=1),
                    stack=stack)  # fmt: skip
    return {"world": world.name, "mode": mode, "floor_mps": floor, "success": res.success,
            "collision": res.collision, "cause": res.failure_cause, "spl": res.spl, "time_s": res.time_s,
            "recoveries": res.recoveries, "collided_with": res.collided_with,
            "min_clearance_m": res.min_clearance_m}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=80)
    ap.add_argument("--seed", type=int, default=9300)
    ap.add_argument("--floors", default="0,0.1,0.25")
    ap.add_argument("--modes", default="lidar")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    floors = [float(f) for f in a.floors.split(",")]
    modes = a.modes.split(",")
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, m, f, a.max_time)
            for i in range(a.worlds) for m in modes for f in floors]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table: dict[str, dict] = {}
    for m in modes:
        for f in floors:
            rs = [r for r in rows if r["floor_mps"] == f and r["mode"] == m]
            causes: dict[str, int] = {}
            for r in rs:
                if r["cause"]:
                    causes[r["cause"]] = causes.get(r["cause"], 0) + 1
            table[f"{m}@{f}"] = {"episodes": len(rs), "success": sum(r["success"] for r in rs),
                                 "collisions": sum(r["collision"] for r in rs),
                                 "spl": round(sum(r["spl"] for r in rs) / len(rs), 3), "causes": causes}  # fmt: skip

    def score(f: float) -> tuple:
        rs = [table[f"{m}@{f}"] for m in modes]
        return (sum(t["success"] for t in rs), -sum(t["collisions"] for t in rs), sum(t["spl"] for t in rs))

    best = max(floors, key=score)
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "modes": modes, "per_floor": table,
           "chosen_floor_mps": best, "rows": sorted(rows, key=lambda r: (r["mode"], r["floor_mps"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
