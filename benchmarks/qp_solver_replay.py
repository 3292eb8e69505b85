"""Record the local planner's path QPs in lidar episodes on train-split worlds, then solve each again
with OSQP on the sparse form (the planner's default: 250 iterations, warm-started) and with DAQP on
the condensed form (``qp_solver="daqp"``), against a reference optimum (round 20, issue 10 item 7).

    PYTHONPATH=src python benchmarks/qp_solver_replay.py record OUT.pkl field:11800 office:11801
    PYTHONPATH=src python benchmarks/qp_solver_replay.py replay OUT.pkl [MORE.pkl ...]
    PYTHONPATH=src python benchmarks/qp_solver_replay.py osqp-settings OUT.pkl [MORE.pkl ...]

``osqp-settings`` solves the same QPs with OSQP under other settings (ρ, adaptive-ρ interval, Ruiz
scaling, α, the duality-gap test, tolerance, variable scale, budget).

The reference is Clarabel (an interior-point solver) when it is importable (``pip install
clarabel``; not a floorline dependency), else OSQP with 20000 iterations at 1e-7. A problem counts as
feasible when the reference solves it. Errors are the largest lateral difference (m) of a solved
path from the reference's. Timings are each call's wall time, Python overhead included.
"""

from __future__ import annotations

import collections
import os
import pickle
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np
import scipy.sparse as sp

from floorline.planning import condensed_jerk as cj
from floorline.planning import piecewise_jerk as pj


def record(out: str, specs: list[str]) -> None:
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    log: list[dict] = []

    def wrap(cls):
        orig = cls.solve

        def solve(self, l_bounds, init_state, *, l_end=0.0, w_l=None, warm_x=None):
            res = orig(self, l_bounds, init_state, l_end=l_end, w_l=w_l, warm_x=warm_x)
            log.append({"episode": spec, "n": self.n, "ds": self.ds, "weights": self.weights,
                        "limits": self.limits, "lb": np.array(l_bounds[0]), "ub": np.array(l_bounds[1]),
                        "init": tuple(float(v) for v in init_state), "l_end": l_end, "w_l": self._w_l,
                        "warm": None if warm_x is None else np.array(warm_x)})  # fmt: skip
            return res

        cls.solve = solve

    wrap(pj.PiecewiseJerkPathQP)
    wrap(cj.CondensedJerkPathQP)
    rig = RigConfig()
    for spec in specs:
        style, seed = spec.split(":")
        w = generate_world(style, int(seed), "train")
        r = run_world(
            w, rig, "lidar", max_time_s=120, seed=int(seed), perception=make_perception("lidar", rig)
        )
        print(spec, "success" if r.success else r.failure_cause, len(r.cycles), "cycles", flush=True)
    tmp = Path(out).with_suffix(".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(log, f)
    os.replace(tmp, out)
    print(len(log), "QPs ->", out)


def _sparse_problem(r: dict):
    n, ds, w, lim = r["n"], r["ds"], r["weights"], r["limits"]
    P = pj.hessian(n, ds, r["w_l"], w.dl, w.ddl, w.dddl, (w.end_l, w.end_dl, w.end_ddl), scale=ds)
    A, eq = pj._structure(n, ds)
    lv, uv = pj.row_bounds(*pj.static_row_bounds(n, ds, lim), n, (r["lb"], r["ub"]), r["init"])
    q = np.zeros(3 * n)
    q[n - 1] = -2 * ds * w.end_l * r["l_end"]
    return P, q, A, eq, lv, uv


def reference(r: dict) -> np.ndarray | None:
    """The optimal l (length n), or None when the problem is infeasible."""
    n = r["n"]
    try:
        import clarabel
    except ImportError:
        res = pj.PiecewiseJerkPathQP(n, r["ds"], pj.PathWeights(r["w_l"], *_rest(r["weights"])), r["limits"],
                                     max_iter=20000, eps=1e-7).solve((r["lb"], r["ub"]), r["init"],
                                                                     l_end=r["l_end"])  # fmt: skip
        return res.l if res.ok else None
    P, q, A, eq, lv, uv = _sparse_problem(r)
    Ae, Ai = A[eq], A[~eq]
    Aall = sp.vstack([Ae, Ai, -Ai]).tocsc()
    b = np.concatenate([uv[eq], uv[~eq], -lv[~eq]])
    s = clarabel.DefaultSettings()
    s.verbose = False
    cones = [clarabel.ZeroConeT(Ae.shape[0]), clarabel.NonnegativeConeT(2 * Ai.shape[0])]
    sol = clarabel.DefaultSolver(P, q, Aall, b, cones, s).solve()
    return np.array(sol.x)[:n] if str(sol.status) == "Solved" else None


def _rest(w: pj.PathWeights) -> tuple[float, ...]:
    return (w.dl, w.ddl, w.dddl, w.end_l, w.end_dl, w.end_ddl)


def _osqp(**kw):
    budget = kw.pop("max_iter", 250)
    return lambda r: pj.PiecewiseJerkPathQP(r["n"], r["ds"], r["weights"], r["limits"], max_iter=budget, **kw)


#: OSQP settings tried on the recorded QPs (``osqp-settings``)
OSQP_VARIANTS = {
    "rho 0.01": {"rho": 0.01},
    "rho 1": {"rho": 1.0},
    "rho 10": {"rho": 10.0},
    "adaptive rho interval auto": {"adaptive_rho_interval": 0},
    "adaptive rho interval 5": {"adaptive_rho_interval": 5},
    "Ruiz scaling 10": {"scaling": 10},
    "alpha 1": {"alpha": 1.0},
    "no duality-gap test": {"check_dualgap": 0},
    "no duality-gap test, eps 1e-3": {"check_dualgap": 0, "eps": 1e-3},
    "no duality-gap test, variable scale L = 0.6": {"check_dualgap": 0, "length_scale": 0.6},
    "no duality-gap test, variable scale L = 3": {"check_dualgap": 0, "length_scale": 3.0},
    "4000 iterations": {"max_iter": 4000},
    "4000 iterations, no duality-gap test": {"max_iter": 4000, "check_dualgap": 0},
}


def replay(paths: list[str], variants: bool = False) -> None:
    recs: list[dict] = []
    for p in paths:
        with open(p, "rb") as f:
            recs += pickle.load(f)
    refs = [reference(r) for r in recs]
    print(f"{len(recs)} QPs, {sum(x is None for x in refs)} infeasible by the reference")
    print(
        "| solver | feasible: solved | feasible: failed | infeasible: accepted | infeasible: refused | "
        "iterations median / p95 | ms median / p95 | l error p95 / max (m) |"
    )
    solvers = {
        "OSQP, sparse form, 250 iterations (the default)": _osqp(),
        "DAQP, condensed form (qp_solver=daqp)": lambda r: cj.CondensedJerkPathQP(
            r["n"], r["ds"], r["weights"], r["limits"]
        ),
    }
    if variants:
        solvers = {"OSQP, the default settings": _osqp()}
        solvers.update({f"OSQP, {k}": _osqp(**kw) for k, kw in OSQP_VARIANTS.items()})
    for name, make in solvers.items():
        tab: collections.Counter = collections.Counter()
        its, ms, err = [], [], []
        ws: dict = {}
        for r, ref in zip(recs, refs):
            key = (r["episode"], r["limits"])  # one workspace per episode and limit set, as in the planner
            if key not in ws:
                ws[key] = make(r)
            res = ws[key].solve(
                (r["lb"], r["ub"]), r["init"], l_end=r["l_end"], w_l=r["w_l"], warm_x=r["warm"]
            )
            ok = res.status_val in (pj.SOLVED, pj.SOLVED_INACCURATE)
            tab[(ref is not None, ok)] += 1
            its.append(res.iterations)
            ms.append(res.solve_ms)
            if ref is not None and ok:
                err.append(float(np.max(np.abs(res.l - ref))))
        e = np.array(err) if err else np.zeros(1)
        print(
            f"| {name} | {tab[(True, True)]} | {tab[(True, False)]} | {tab[(False, True)]} | {tab[(False, False)]} | "
            f"{np.median(its):.0f} / {np.percentile(its, 95):.0f} | {np.median(ms):.3f} / {np.percentile(ms, 95):.3f} | "
            f"{np.percentile(e, 95):.1e} / {e.max():.1e} |"
        )


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] not in ("record", "replay", "osqp-settings"):
        sys.exit(__doc__)
    if sys.argv[1] == "record":
        record(sys.argv[2], sys.argv[3:])
    else:
        replay(sys.argv[2:], variants=sys.argv[1] == "osqp-settings")
