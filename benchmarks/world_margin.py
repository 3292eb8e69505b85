"""How wide is each world's narrowest necessary passage? For every world of a bench run, the largest
disc radius (m) that still has a collision-free path from start to goal in the true world (every
obstacle present, ``appear_s`` ones included), and, given the run's ``episodes.jsonl``, each mode's
outcome beside it. An analysis of the worlds, not of the robot: nothing is chosen with it.

"Has a path at radius r": start and goal are joined through cells of the referee's grid (0.05 m, cell
centres, ``navigation.metrics.shortest_path_length``) whose true clearance is at least r. The referee
links cells 8-ways without cutting corners, which reaches what the 4-connected grid reaches (a
diagonal step needs both of its side cells free), so ``scipy.ndimage.label`` with 4-connectivity
answers it. Start and goal cells count as free at every r. (The referee instead snaps a start or goal
that is not free to the nearest free cell, wherever that is; meant for a start a hair inside the
margin, it makes "has a path" true again at large r, where both snap into the same open floor, and a
bisection on it is meaningless.) The test is monotone in r, and a bisection gives the widest radius
to ``--tol``. The true clearance is read from the simulator once per world.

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
from collections.abc import Callable
from pathlib import Path

import numpy as np
from _pool import write_json
from scipy import ndimage

RES_M = 0.05  # the referee's grid (m)


def widest_radius(has_path: Callable[[float], bool], hi: float, tol: float) -> float:
    """Largest r (m) in [0, hi] with ``has_path(r)``, to ``tol``; 0 when none (``has_path`` is
    monotone: a path for a disc is a path for any smaller one)."""
    lo = 0.0
    if not has_path(1e-9):
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if has_path(mid) else (lo, mid)
    return lo


def joined(clearance: np.ndarray, start: tuple[int, int], goal: tuple[int, int], r: float) -> bool:
    """Whether cells (row, col) ``start`` and ``goal`` are 4-connected through cells of ``clearance``
    (m) ≥ ``r``, the two of them counting as free."""
    free = clearance >= r
    free[start] = free[goal] = True
    lab, _ = ndimage.label(free)
    return bool(lab[start] == lab[goal])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--styles", default="office,home,corridor")
    ap.add_argument("--split", default="test")
    ap.add_argument("--episodes-jsonl", type=Path, help="a bench run's rows, for the outcomes")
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
        nx, ny = max(2, math.ceil((x1 - x0) / RES_M)), max(2, math.ceil((y1 - y0) / RES_M))
        gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * RES_M, y0 + (np.arange(ny) + 0.5) * RES_M)
        centres = np.column_stack([gx.ravel(), gy.ravel()])
        clear = sim.clearance_many(centres, include_hidden=True).reshape(ny, nx)
        ends = [(int(np.clip((p[1] - y0) // RES_M, 0, ny - 1)), int(np.clip((p[0] - x0) // RES_M, 0, nx - 1)))
                for p in (world.start[:2], world.goal[:2])]  # fmt: skip
        r = widest_radius(lambda r, c=clear, e=ends: joined(c, e[0], e[1], r), float(clear.max()), a.tol)
        sim.close()
        rows.append({"world": world.name, "style": spec.style, "widest_radius_m": round(r, 3),
                     "outcomes": outcomes.get(world.name, {})})  # fmt: skip
        print(f"{world.name:24s} {r:6.3f}  {rows[-1]['outcomes']}", flush=True)
    radius = rig.robot.radius_m
    for limit in (radius + 0.02, radius + 0.03, radius + 0.05, radius + 0.10):
        tight = [row for row in rows if row["widest_radius_m"] < limit]
        print(f"widest passage radius < {limit:.2f} m: {len(tight)} of {len(rows)} worlds")
    write_json(a.out, {"seed": a.seed, "episodes": a.episodes, "styles": a.styles, "split": a.split,
                       "robot_radius_m": radius, "rows": rows})  # fmt: skip


if __name__ == "__main__":
    main()
