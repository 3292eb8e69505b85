"""Drive one episode and print, for every costmap replan, the tier whose search found the route (the
clearance it asked of every cell) and the least clearance along the new reference, sampled every
2 cm past its first 0.1 m; at the first replan that finds no route, whether start and goal are
joined through cells of at least T clearance, for T from 0.20 m to 0.255 m (the gap's bottleneck at
cell centres). BENCHMARKS.md round 23. Train-split worlds only.

    PYTHONPATH=src python benchmarks/diagnose_replan.py office-train-12012 --mode oracle
    PYTHONPATH=src python benchmarks/diagnose_replan.py office-train-12012 --mode oracle --check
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
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--check", action="store_true", help="the replanner's route check on")
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from scipy import ndimage

    from floorline.navigation.episode import run_world
    from floorline.navigation.stack import NavigationStack, StackConfig
    from floorline.perception.modes import make_perception
    from floorline.planning import costmap_planner as cp
    from floorline.rig import RigConfig

    world, seed = world_named(a.world)
    seen: dict[str, float | bool] = {"need": float("nan"), "bottleneck_shown": False}
    search, replan = cp._search, NavigationStack.replan

    def traced_search(w, s, g, lethal, *args, **kw):  # type: ignore[no-untyped-def]
        route = search(w, s, g, lethal, *args, **kw)
        if route is not None:
            seen["need"] = lethal
        return route

    def traced_replan(self, pose, t, cause):  # type: ignore[no-untyped-def]
        ok = replan(self, pose, t, cause)
        if ok:
            ref = self.reference
            s = np.arange(0.0, ref.length, 0.02)
            x, y, _, _ = ref.interpolate(s)
            c = self.costmap.clearance(np.column_stack([x, y]))
            j = int(np.argmin(c[5:])) + 5 if len(c) > 5 else 0
            print(f"t {t:.1f} s: replan, tier asked {seen['need']:.3f} m, {ref.length:.1f} m long, least "
                  f"clearance {c[j]:.3f} m at {s[j]:.2f} m; {cause}")  # fmt: skip
        elif not seen["bottleneck_shown"]:
            seen["bottleneck_shown"] = True
            clear = self.costmap.clearance_grid()
            (sr,), (sc,) = self.costmap.cell_of(np.asarray(pose[:2])[None])
            (gr,), (gc,) = self.costmap.cell_of(self.goal[None])
            print(f"t {t:.1f} s: no route ({self.events[-1].detail})")
            for T in np.round(np.arange(0.20, 0.2551, 0.005), 3):
                # 1e-6 m of slack: a cell 5 cells from an obstacle reads 0.25 in float32
                lab, _ = ndimage.label(clear >= T - 1e-6, structure=np.ones((3, 3)))
                joined = bool(lab[sr, sc] != 0 and lab[sr, sc] == lab[gr, gc])
                print(f"  cells of clearance >= {T:.3f} m join start and goal: {joined}")
        return ok

    cp._search = traced_search
    NavigationStack.replan = traced_replan  # type: ignore[method-assign]
    rig = RigConfig()
    stack = StackConfig(replanner=cp.CostmapPlannerConfig(check_route=a.check))
    res = run_world(world, rig, a.mode, max_time_s=a.max_time, seed=seed,
                    perception=make_perception(a.mode, rig), stack=stack)  # fmt: skip
    s = res.summary()
    print({k: s[k] for k in ("success", "failure_cause", "time_s", "replans", "plan_statuses")})
    if s["abort_reason"]:
        print("abort:", s["abort_reason"])


if __name__ == "__main__":
    main()
