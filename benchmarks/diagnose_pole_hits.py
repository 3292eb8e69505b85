"""Drive a ``model`` (or ``--mode``) episode again and read the map when the robot touched an object:
how far the robot's centre was from the object's centre (a pole kind's pole), the nearest credible
obstacle cell to it, and how many lay within 0.3 m (BENCHMARKS.md round 21's diagnosis table).
Ground truth is read for this report only; nothing is chosen on it. The table read round 20's
camera, before its K1 doubled: ``--k-hit 0.4``.

    PYTHONPATH=src python benchmarks/diagnose_pole_hits.py --k-hit 0.4 field-train-11877 corridor-train-11880
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np


def drive_again(name: str, mode: str = "model", k_hit: float | None = None):  # type: ignore[no-untyped-def]
    """Drive the world ``name`` (STYLE-SPLIT-SEED) again in ``mode`` as the benchmark does (120 s);
    returns the world, the runner (its stack and costmap as they ended), the result and the last
    true pose."""
    from floorline.navigation.episode import EpisodeConfig, EpisodeRunner
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.sim import Simulator
    from floorline.worlds.generator import generate_world

    style, split, seed = name.split("-")
    world = generate_world(style, int(seed), split)
    rig = RigConfig()
    perception = make_perception(mode, rig, model="default", threads=1)
    if k_hit is not None:
        perception.k_hit = k_hit
    runner = EpisodeRunner(world, rig, perception, EpisodeConfig(max_time_s=120.0), seed=int(seed))
    sim = Simulator(world, rig, seed=int(seed))
    try:
        res = runner.run(sim)
        pose = sim.pose()
    finally:
        sim.close()
    return world, runner, res, pose


def diagnose(name: str, k_hit: float | None = None, mode: str = "model") -> dict:
    world, runner, res, pose = drive_again(name, mode, k_hit)
    hit = res.summary().get("collided_with")
    out: dict = {
        "world": name,
        "mode": mode,
        "success": res.success,
        "collided_with": hit,
        "time_s": res.time_s,
    }
    if hit and "#" in hit:
        ob = world.obstacles[int(hit.split("#")[1])]
        centre = np.asarray(ob.pose[:2], dtype=float)
        cells = runner.stack.costmap.credible_points()
        d = np.hypot(*(cells - centre).T) if len(cells) else np.array([np.inf])
        out.update(kind=ob.shape, size=ob.size, robot_to_centre_m=float(np.hypot(*(pose[:2] - centre))),
                   nearest_credible_to_centre_m=float(d.min()), credible_within_0p3=int((d < 0.3).sum()))  # fmt: skip
    return out


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser()
    ap.add_argument("worlds", nargs="+", help="world names as STYLE-SPLIT-SEED, e.g. field-train-11877")
    ap.add_argument("--k-hit", type=float, default=None, help="the camera's K1 (default: the sensor's own)")
    ap.add_argument("--mode", default="model", help="perception mode (model, lidar, oracle, ...)")
    a = ap.parse_args()
    for name in a.worlds:
        print(json.dumps(diagnose(name, a.k_hit, a.mode)), flush=True)


if __name__ == "__main__":
    main()
