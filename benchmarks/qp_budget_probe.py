"""Of the QP solves that fail at the 250-iteration budget, how many converge with 4000, in how many
iterations and how long? The episode is unchanged: the original result is returned. Train worlds
only (a probe, round 18):

    PYTHONPATH=src python benchmarks/qp_budget_probe.py field:11407:lidar office:11408:lidar
"""

import collections
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np

from floorline.navigation.episode import run_world
from floorline.perception.modes import make_perception
from floorline.planning import piecewise_jerk as pj
from floorline.rig import RigConfig
from floorline.worlds.generator import generate_world

orig = pj.PiecewiseJerkPathQP.solve
big = {}
log = []


def solve(self, l_bounds, init_state, *, l_end=0.0, w_l=None, warm_x=None):
    res = orig(self, l_bounds, init_state, l_end=l_end, w_l=w_l, warm_x=warm_x)
    if getattr(self, "_probe_big", False):
        return res
    if res.status_val == pj.MAX_ITER_REACHED:  # at the budget and not accepted as feasible
        key = id(self)
        if key not in big:
            b = pj.PiecewiseJerkPathQP(self.n, self.ds, self.weights, self.limits, max_iter=4000)
            b._probe_big = True
            big[key] = b
        b = big[key]
        r2 = orig(b, l_bounds, init_state, l_end=l_end, w_l=self._w_l, warm_x=warm_x)
        log.append((r2.status, r2.iterations, r2.solve_ms))
    return res


pj.PiecewiseJerkPathQP.solve = solve
rig = RigConfig()
for spec in sys.argv[1:]:
    style, seed, mode = spec.split(":")
    log.clear()
    w = generate_world(style, int(seed), "train")
    r = run_world(w, rig, mode, max_time_s=120, seed=int(seed), perception=make_perception(mode, rig))
    st = collections.Counter(s for s, *_ in log)
    its = np.array([i for s, i, _ in log if s in ("solved", "solved inaccurate")])
    ms = np.array([m for s, _, m in log if s in ("solved", "solved inaccurate")])
    print(spec, r.success, len(r.cycles), "max-iter solves", len(log), dict(st))
    if len(its):
        print(
            "   converged with 4000: iterations median/p95/max",
            np.median(its),
            np.percentile(its, 95),
            its.max(),
            " ms median/p95",
            round(float(np.median(ms)), 2),
            round(float(np.percentile(ms, 95)), 2),
        )
