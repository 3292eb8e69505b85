"""Drive one episode and, at each clearing recovery, read the credible cells near one obstacle before
and after the clear, with their log-odds (BENCHMARKS.md round 22: ``make demo``'s rock was in the
map). Ground truth (the obstacle's position) is read for this report only; nothing is chosen on it.

    PYTHONPATH=src python benchmarks/diagnose_clear.py office-test-4 24 --seed 0

The demo drives ``office-test-4`` with the bundled model and episode seed 0; its collision is with
obstacle #24 (a rock).
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from _diagnose import world_named


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("world", help="STYLE-SPLIT-SEED, e.g. office-test-4")
    ap.add_argument("obstacle", type=int, help="index of the obstacle in World.obstacles")
    ap.add_argument("--mode", default="model")
    ap.add_argument("--seed", type=int, default=0, help="episode seed (the demo's: 0)")
    ap.add_argument("--radius", type=float, default=0.5, help="cells within this of its centre (m)")
    ap.add_argument("--max-time", type=float, default=120.0)
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.mapping.costmap import LayeredCostmap
    from floorline.navigation.episode import run_world
    from floorline.rig import RigConfig

    world, _ = world_named(a.world, train_only=False)
    centre = np.asarray(world.obstacles[a.obstacle].pose[:2], dtype=float)
    original = LayeredCostmap.clear_beyond

    def near(cm: LayeredCostmap) -> np.ndarray:
        pts = cm.credible_points()
        pts = pts[np.hypot(*(pts - centre).T) < a.radius] if len(pts) else pts
        r, c = cm.obstacles.cell_of(pts)
        return cm.obstacles.logodds[r, c]

    def clear_beyond(self, robot_xy, keep_radius_m, keep_logodds=float("inf")):  # type: ignore[no-untyped-def]
        before = near(self)
        n = original(self, robot_xy, keep_radius_m, keep_logodds)
        after = near(self)
        away = float(np.hypot(*(np.asarray(robot_xy, dtype=float) - centre)))
        print(f"clear at {np.round(robot_xy, 2).tolist()} ({away:.2f} m from the obstacle's centre): "
              f"{n} cells forgotten; its cells before {len(before)} (log-odds "
              f"{np.round(np.sort(before), 2).tolist()}), after {len(after)}")  # fmt: skip
        return n

    LayeredCostmap.clear_beyond = clear_beyond  # type: ignore[method-assign]
    res = run_world(world, RigConfig(), a.mode, model="default", max_time_s=a.max_time, seed=a.seed)
    print(outcome(res.summary()))


def outcome(summary: dict) -> str:
    keys = ("success", "collision", "failure_cause", "time_s", "replans", "recoveries", "collided_with")
    return ", ".join(f"{k} {summary[k]}" for k in keys)


if __name__ == "__main__":
    main()
