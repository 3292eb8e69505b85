"""How wide is each world's narrowest necessary passage? For every world of a bench run, the largest
disc radius (m) that still has a collision-free path from start to goal in the true world (every
obstacle present, ``appear_s`` ones included), and, given the run's ``episodes.jsonl``, each mode's
outcome beside it. An analysis of the worlds, not of the robot: nothing is chosen with it.

The referee (``navigation.metrics.shortest_path_length``) searches a 0.05 m grid of cell centres
whose clearance is at least the radius, 8-connected without cutting corners. Reachability on that
graph is the same as on the 4-connected grid (a diagonal step needs both of its side cells free), so
``scipy.ndimage.label`` with 4-connectivity answers "is there a path at radius r" exactly as the
referee would, and a bisection over r gives the widest radius to ``--tol``.

    MUJOCO_GL=osmesa PYTHONPATH=src python benchmarks/world_margin.py --seed 31900 --episodes 60 \
        --styles office,home,corridor,field --split test --episodes-jsonl RUN/episodes.jsonl \
        --out benchmarks/results/world-margin-31900.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import ndimage


def widest_radius(clearance: np.ndarray, start: tuple[int, int], goal: tuple[int, int], tol: float) -> float:
    """Largest r (m) with start and goal 4-connected through cells of clearance ≥ r (the referee's
    rule: a start or goal cell that is not free is replaced by the nearest free cell)."""

    def connected(r: float) -> bool:
        free = clearance >= r
        if not free.any():
            return False
        lab, _ = ndimage.label(free)
        fr, fc = np.nonzero(free)

        def snap(rc: tuple[int, int]) -> int:
            if free[rc]:
                return int(lab[rc])
            k = int(np.argmin((fr - rc[0]) ** 2 + (fc - rc[1]) ** 2))
            return int(lab[fr[k], fc[k]])

        return snap(start) == snap(goal)

    lo, hi = 0.0, float(clearance.max())
    if not connected(lo + 1e-9):
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if connected(mid) else (lo, mid)
    return lo


def _cell(p: object, origin: tuple[float, float], res: float, shape: tuple[int, int]) -> tuple[int, int]:
    """The (row, col) of the grid cell holding world point ``p`` (m), clipped to the grid."""
    x, y = np.asarray(p, dtype=float)[:2]
    return (
        int(np.clip((y - origin[1]) // res, 0, shape[0] - 1)),
        int(np.clip((x - origin[0]) // res, 0, shape[1] - 1)),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--styles", default="office,home,corridor")
    ap.add_argument("--split", default="test")
    ap.add_argument("--episodes-jsonl", type=Path, help="a bench run's rows, for the outcomes")
    ap.add_argument("--resolution", type=float, default=0.05, help="grid (m), the referee's")
    ap.add_argument("--tol", type=float, default=0.002, help="bisection tolerance (m)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    from floorline.bench.navigation import episode_specs
    from floorline.rig import RigConfig
    from floorline.sim.simulator import Simulator
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    specs = episode_specs(
        a.episodes, a.seed, ["lidar"], None, 120.0, None, tuple(a.styles.split(",")), a.split
    )
    outcomes: dict[str, dict[str, str]] = defaultdict(dict)
    if a.episodes_jsonl:
        for line in a.episodes_jsonl.read_text().splitlines():
            r = json.loads(line)
            cause = "arrived" if r["success"] else (r.get("failure_cause") or "failed")
            outcomes[r["world"]][r["mode"]] = cause
    rows = []
    for spec in specs:
        world = generate_world(spec.style, spec.seed, spec.split)
        sim = Simulator(world, rig)
        x0, y0, x1, y1 = world.bounds()
        res = a.resolution
        nx, ny = max(2, math.ceil((x1 - x0) / res)), max(2, math.ceil((y1 - y0) / res))
        gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y0 + (np.arange(ny) + 0.5) * res)
        clear = sim.clearance_many(np.column_stack([gx.ravel(), gy.ravel()]), include_hidden=True).reshape(
            ny, nx
        )

        start, goal = (_cell(p, (x0, y0), res, (ny, nx)) for p in (world.start[:2], world.goal[:2]))
        r = widest_radius(clear, start, goal, a.tol)
        rows.append({"world": world.name, "style": spec.style, "widest_radius_m": round(r, 3),
                     "outcomes": outcomes.get(world.name, {})})  # fmt: skip
        print(f"{world.name:24s} {r:6.3f}  {rows[-1]['outcomes']}", flush=True)
    radius = rig.robot.radius_m
    for limit in (radius + 0.02, radius + 0.03, radius + 0.05, radius + 0.10):
        tight = [row for row in rows if row["widest_radius_m"] < limit]
        print(f"widest passage radius < {limit:.2f} m: {len(tight)} of {len(rows)} worlds")
    if a.out:
        tmp = a.out.with_suffix(".tmp")
        tmp.write_text(json.dumps({"seed": a.seed, "episodes": a.episodes, "styles": a.styles, "split": a.split,
                                   "robot_radius_m": radius, "rows": rows}, indent=1))  # fmt: skip
        tmp.replace(a.out)


if __name__ == "__main__":
    main()
