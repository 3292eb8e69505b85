"""Drive one episode and, for the first blocked local plans after a time, print the robot's pose and
clearance and the costmap's clearance along the reference ahead of it, every 0.1 m (BENCHMARKS.md
round 22: the local planner refuses a gap the replanner accepts). Train-split worlds only. The
replanner runs without round 23's route check (as in round 22), unless ``--check``.

    PYTHONPATH=src python benchmarks/diagnose_blocked.py office-train-12012 --mode oracle --after 40
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from _diagnose import world_named


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("world", help="STYLE-SPLIT-SEED, e.g. office-train-12012")
    ap.add_argument("--mode", default="oracle")
    ap.add_argument("--after", type=float, default=0.0, help="report blocked plans from this time (s)")
    ap.add_argument("--count", type=int, default=3, help="how many blocked plans to report")
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--check", action="store_true", help="the replanner's route check on (round 23)")
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.navigation.stack import NavigationStack, StackConfig
    from floorline.perception.modes import make_perception
    from floorline.planning.costmap_planner import CostmapPlannerConfig
    from floorline.planning.frenet import project
    from floorline.planning.local_planner import LocalPlanner
    from floorline.rig import RigConfig

    world, seed = world_named(a.world)
    clock = {"t": 0.0, "shown": 0}
    plan, step = LocalPlanner.plan, NavigationStack.step

    def traced_plan(self, pose, field, v=0.0):  # type: ignore[no-untyped-def]
        p = plan(self, pose, field, v=v)
        if p.status == "blocked" and clock["t"] >= a.after and clock["shown"] < a.count:
            clock["shown"] += 1
            ref = self.ref
            s_r = float(ref.s_of_t(project(ref, np.asarray(pose[:2])[None]))[0])
            x, y, *_ = ref.evaluate(s_r + np.arange(0.0, 3.01, 0.1))
            ahead = field.clearance(np.column_stack([x, y]))
            here = float(field.clearance(np.asarray(pose[:2])[None])[0])
            print(f"t {clock['t']:.1f} s, pose {np.round(pose, 2).tolist()}, clearance {here:.3f} m, "
                  f"the DP needs {self.config.radius + self.config.margin:.3f} m; {p.message}")  # fmt: skip
            print("  clearance along the reference, every 0.1 m ahead:", np.round(ahead, 2).tolist())
        return p

    def timed_step(self, obs, pose, t):  # type: ignore[no-untyped-def]
        clock["t"] = t
        return step(self, obs, pose, t)

    LocalPlanner.plan = traced_plan  # type: ignore[method-assign]
    NavigationStack.step = timed_step  # type: ignore[method-assign]
    rig = RigConfig()
    stack = StackConfig(replanner=CostmapPlannerConfig(check_route=a.check))
    res = run_world(world, rig, a.mode, max_time_s=a.max_time, seed=seed,
                    perception=make_perception(a.mode, rig), stack=stack)  # fmt: skip
    s = res.summary()
    print({k: s[k] for k in ("success", "failure_cause", "time_s", "replans", "plan_statuses")})


if __name__ == "__main__":
    main()
