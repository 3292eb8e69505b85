"""``oracle`` with the base lethal radius and stop clearance (0.23 m / 0.22 m) on train-split worlds.

Round 14 gave the oracle a wider lethal radius (0.25 m) and stop clearance (0.24 m); this runs the
same code with both set back to the base, one episode per world, to pair with a
``floorline bench navigation --split train --modes oracle`` run on the same seeds:

    python benchmarks/oracle_base_radius.py --style field --seeds 10960-10979 --workers 2
"""

from __future__ import annotations

import argparse
import os

from _pool import episode_row, run_jobs


def one(args: tuple[str, int, float]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, max_time = args
    world, rig = generate_world(style, seed, "train"), RigConfig()
    perception = make_perception("oracle", rig)
    perception.lethal_margin_m = None  # None: the base costmap's and controller's values
    perception.stop_clearance_m = None
    res = run_world(world, rig, "oracle", max_time_s=max_time, seed=seed, perception=perception)
    return dict(episode_row(world.name, "base radius", res), replans=res.replans, recoveries=res.recoveries)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--style", default="field")
    ap.add_argument("--seeds", default="10960-10979", help="first-last, inclusive (train split)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.seeds.split("-"))
    run_jobs(one, [(a.style, s, a.max_time) for s in range(lo, hi + 1)], a.workers)


if __name__ == "__main__":
    main()
