# ruff: noqa: E741  (``l`` is the Frenet lateral offset, the paper's name)
"""One local planning cycle (DESIGN §5.5): Frenet state → DP rough path → bounds → piecewise-jerk QP.

``LocalPlanner(reference_line, config).plan(pose, obstacle_points_xy)`` returns a :class:`LocalPlan`
in the world frame (REP 103, metres, radians). The planner keeps state between cycles:

- **Stitching.** If the robot is within ``stitch_distance`` (lateral) and ``stitch_heading`` of the
  previous plan at its current ``s``, the new plan starts from the previous plan's (l, l′, l″) there
  (status ``stitched``), so consecutive plans are continuous even when obstacle points flicker;
  otherwise it starts from the robot's measured Frenet state (status ``ok``).
- **Dynamic weight** (paper Sec. IV-C): ``w_l`` grows up to ``dynamic_gain ×`` when the robot is far
  from the reference line *and* the obstacles are far from it (the clearance along the reference
  itself), so the path returns to the reference sooner. The factor is quantised to steps of 0.25 so
  the QP's ``P`` is refactorised only when the factor actually changes.
- **Fallbacks.** No feasible DP chain → ``blocked`` (the path runs up to the blockage when the QP still
  solves, else only the robot's position) and ``blocked_cycles`` counts consecutive blocked cycles,
  which the navigator uses to trigger a global replan. A QP that fails, or a solution that comes within
  ``radius`` of an obstacle point (checked densely in the world frame), keeps the previous plan while
  it is still collision-free (``fallback_previous``), else returns ``stop``.
- **Bad perception never raises.** Non-finite obstacle rows are dropped; an array that is not (N, 2)
  or a non-finite pose gives ``stop``.

Beyond the end of the reference line (the goal) the line continues straight; those stations ignore
obstacles (nothing is driven there: the returned path is cut at the goal) so a wall just behind the
goal does not block the approach.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from floorline.geometry.transforms import wrap_angle
from floorline.planning.bounds import lateral_bounds
from floorline.planning.condensed_jerk import CondensedJerkPathQP
from floorline.planning.errors import PlanningInputError
from floorline.planning.frenet import frenet_to_cartesian, frenet_to_states, states_to_frenet
from floorline.planning.piecewise_jerk import (
    SOLVED,
    SOLVED_INACCURATE,
    PathLimits,
    PathWeights,
    PiecewiseJerkPathQP,
    QPResult,
)
from floorline.planning.reference_line import ReferenceLine
from floorline.planning.rough_path import (
    ClearanceField,
    PointClearance,
    RoughPathConfig,
    lateral_grid,
    lateral_samples,
    rough_path,
)

STATUSES = ("ok", "stitched", "fallback_previous", "fallback_rough", "blocked", "stop")
#: The path QP's solvers: ``osqp`` Apollo's sparse form by ADMM (:mod:`piecewise_jerk`), the default;
#: ``daqp`` the condensed problem, solved exactly (:mod:`condensed_jerk`): 4–5× faster per cycle's QP,
#: but not the default, because the camera drove worse with it on train-split worlds (BENCHMARKS, round 20).
QP_SOLVERS = ("osqp", "daqp")


@dataclass(frozen=True)
class LocalPlannerConfig:
    """Local planner parameters (SI units).

    ``horizon``/``ds``: planning length and station step [m]. ``radius``: robot radius [m];
    ``buffer``: extra clearance the bounds keep where there is room [m]; ``margin``: the least
    clearance beyond ``radius`` any plan keeps [m] — the rough path's infeasibility threshold and the
    bounds' width in doors and gaps, where ``radius + buffer`` does not fit (the layered costmap's
    lethal radius, so the global planner and this planner judge a gap alike). ``lateral_step``, ``corridor_half_width``: DP
    lateral grid step and half-range, also the cap on the bounds [m]. ``d0``, ``w1..w3``, ``max_step``:
    the paper's Eq. 8 (see :mod:`rough_path`). ``weights``/``limits``: the QP. ``dynamic_gain``,
    ``deviation_full`` [m], ``obstacle_far`` [m]: the dynamic ``w_l``. ``stitch_distance`` [m],
    ``stitch_heading`` [rad]: stitching thresholds. ``latency_s``: the plan starts at
    ``s_robot + v·latency_s`` (time the cycle takes before the robot uses it). ``goal_tolerance`` [m]:
    the plan must end within this of the goal (see ``_pin_goal``), unless the goal is nearer than
    ``goal_pin_min_m`` [m]. ``relax_factor``: an infeasible QP is retried with the l′, l″ limits
    times this (and the jerk limit times its square). ``qp_solver``: ``osqp`` (default: Apollo's
    sparse form by ADMM) or ``daqp`` (the condensed problem, solved exactly; see ``QP_SOLVERS``).
    ``qp_max_iter``: OSQP's iteration budget per solve (an infeasible solve runs to it, so it bounds
    the cycle's time); DAQP gets at least 1000 active-set changes, a guard against cycling that no
    recorded solve came near (29 at p95). ``qp_consistency`` [per metre]: with ``daqp``, the weight
    that keeps each plan near the previous one (``condensed_jerk``; OSQP's warm start at its budget
    may do this implicitly); 0 by default, 1.0 was tried in round 20. ``rough_fallback``: when
    neither QP solves, drive the DP rough path itself (lightly
    smoothed, checked densely against the obstacles) rather than stop: in a dense field the comfort
    limits of the QP may admit no path while the DP has found one a differential drive can follow
    slowly (status ``fallback_rough``). ``escape_m`` [m]: a robot closer than ``radius`` to an
    obstacle (cells seen beside it after it came there) may keep its own clearance, no less, over
    this much of a plan's start; beyond it every plan keeps ``radius`` (see ``_path_clear``).
    """

    horizon: float = 10.0
    ds: float = 0.2
    radius: float = 0.25
    buffer: float = 0.1
    margin: float = 0.0
    lateral_step: float = 0.05
    corridor_half_width: float = 2.0
    d0: float = 1.0
    w1: float = 1.0
    w2: float = 4.0
    w3: float = 2.0
    max_step: float = 0.3
    weights: PathWeights = field(default_factory=PathWeights)
    limits: PathLimits = field(default_factory=PathLimits)
    dynamic_gain: float = 4.0
    deviation_full: float = 0.5
    obstacle_far: float = 1.0
    stitch_distance: float = 0.15
    stitch_heading: float = 0.3
    latency_s: float = 0.0
    collision_substeps: int = 4
    goal_tolerance: float = 0.05
    relax_factor: float = 3.0
    goal_pin_min_m: float = 1.0
    qp_max_iter: int = 250
    rough_fallback: bool = True
    escape_m: float = 0.5
    qp_solver: str = "osqp"
    qp_consistency: float = 0.0

    def __post_init__(self) -> None:
        if self.qp_solver not in QP_SOLVERS:
            raise PlanningInputError(
                f"qp_solver must be one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}", field="qp_solver"
            )
        if not (self.qp_consistency >= 0 and math.isfinite(self.qp_consistency)):
            raise PlanningInputError(
                f"qp_consistency must be >= 0, got {self.qp_consistency}", field="qp_consistency"
            )

    @property
    def stations(self) -> int:
        return round(self.horizon / self.ds) + 1

    def rough_config(self) -> RoughPathConfig:
        return RoughPathConfig(
            ds=self.ds,
            dl=self.lateral_step,
            l_max=self.corridor_half_width,
            radius=self.radius + self.margin,
            d0=self.d0,
            w1=self.w1,
            w2=self.w2,
            w3=self.w3,
            max_step=self.max_step,
        )


@dataclass(frozen=True, eq=False)
class LocalPlan:
    """One cycle's result (world frame).

    ``xy`` (M, 2) [m], ``theta`` [rad], ``kappa`` [1/m], ``s``, ``l`` [m], ``dl``, ``ddl``: the path
    (cut at the goal; the robot's position alone for ``stop``). ``stations`` (n,) with ``rough_l`` and
    ``bounds`` ``(l_min, l_max)`` over the full horizon; ``rough`` is ``(stations, rough_l)``.
    ``timings`` ms: rough_path, bounds, qp, total. ``qp_iterations`` (0 when the QP did not run),
    ``blocked_cycles`` consecutive blocked cycles including this one, ``w_l`` the weight used.
    """

    status: str
    xy: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    s: np.ndarray
    l: np.ndarray
    dl: np.ndarray
    ddl: np.ndarray
    rough: tuple[np.ndarray, np.ndarray]
    bounds: tuple[np.ndarray, np.ndarray]
    timings: dict[str, float]
    qp_iterations: int
    blocked_cycles: int = 0
    w_l: float = 0.0
    message: str = ""

    @property
    def drivable(self) -> bool:
        """True when the path can be followed (ok, stitched, fallback_previous, fallback_rough)."""
        return self.status in ("ok", "stitched", "fallback_previous", "fallback_rough")


def _empty() -> np.ndarray:
    return np.empty(0)


class LocalPlanner:
    """Plans ``config.horizon`` metres ahead along ``reference_line`` every cycle (see module doc)."""

    def __init__(self, reference_line: ReferenceLine, config: LocalPlannerConfig | None = None) -> None:
        self.ref = reference_line
        self.config = config or LocalPlannerConfig()
        c = self.config
        self.n = c.stations
        self.qp = self._path_qp(c.limits)
        # A differential-drive robot can follow any curvature at low speed: when the comfortable
        # limits leave no feasible path (an obstacle close ahead), a second workspace with the limits
        # relaxed by ``relax_factor`` is tried before giving up. Both are set up once.
        f = c.relax_factor
        relaxed = PathLimits(dl=c.limits.dl * f, ddl=c.limits.ddl * f, dddl=c.limits.dddl * f * f)
        self.qp_relaxed = self._path_qp(relaxed) if f > 1 else None
        self._rough_cfg = c.rough_config()
        self._l_samples = lateral_samples(self._rough_cfg)
        self._ref_col = int(np.argmin(np.abs(self._l_samples)))
        self.blocked_cycles = 0
        self.previous: LocalPlan | None = None
        # Full-horizon Frenet solution of the last successful QP: (stations, l, dl, ddl).
        self._prev_solution: tuple[np.ndarray, ...] | None = None

    def _path_qp(self, limits: PathLimits) -> PiecewiseJerkPathQP | CondensedJerkPathQP:
        c = self.config
        if c.qp_solver == "osqp":
            return PiecewiseJerkPathQP(self.n, c.ds, c.weights, limits, max_iter=c.qp_max_iter)
        # an active-set solve needs tens of changes; the budget only guards against cycling
        return CondensedJerkPathQP(
            self.n, c.ds, c.weights, limits, max_iter=max(c.qp_max_iter, 1000), consistency=c.qp_consistency
        )

    def set_reference(self, reference_line: ReferenceLine) -> None:
        """Follow a new reference line (a global replan), keeping the QP workspaces (no new OSQP
        setup); the previous plan lives on the old line's stations, so it is forgotten."""
        self.ref = reference_line
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan (after a global replan or a teleport)."""
        self.previous = None
        self._prev_solution = None
        self.blocked_cycles = 0

    # -- helpers -------------------------------------------------------------------------------
    def _stop(self, pose_xy: np.ndarray, t0: float, timings: dict[str, float], message: str,
              rough=None, bounds=None, status: str = "stop", iters: int = 0) -> LocalPlan:  # fmt: skip
        timings = {"rough_path": 0.0, "bounds": 0.0, "qp": 0.0, **timings}
        timings["total"] = 1e3 * (time.perf_counter() - t0)
        xy = np.asarray(pose_xy, dtype=float).reshape(1, 2)
        return LocalPlan(
            status=status,
            xy=xy,
            theta=_empty(),
            kappa=_empty(),
            s=_empty(),
            l=_empty(),
            dl=_empty(),
            ddl=_empty(),
            rough=rough if rough is not None else (_empty(), _empty()),
            bounds=bounds if bounds is not None else (_empty(), _empty()),
            timings=timings,
            qp_iterations=iters,
            blocked_cycles=self.blocked_cycles,
            w_l=0.0,
            message=message,
        )

    def _clearances(
        self, s: np.ndarray, l: np.ndarray, tree: ClearanceField | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """World-frame distance to an obstacle [m] along the path densified in s, and its stations."""
        if tree is None or len(s) < 1:
            return np.full(1, np.inf), np.asarray(s[:1], dtype=float)
        k = max(1, self.config.collision_substeps)
        if len(s) > 1:
            u = np.linspace(0.0, len(s) - 1, (len(s) - 1) * k + 1)
            ss = np.interp(u, np.arange(len(s)), s)
            ll = np.interp(u, np.arange(len(s)), l)
        else:
            ss, ll = s, l
        return tree.clearance(frenet_to_cartesian(self.ref, ss, ll)), ss

    def _path_clear(
        self, s: np.ndarray, l: np.ndarray, tree: ClearanceField | None, start_clearance: float
    ) -> tuple[bool, float]:
        """Is the path clear of obstacles, and its smallest clearance [m]?

        Clear means at least ``radius`` from every obstacle, except that a robot already closer than
        ``radius`` (``start_clearance``, its own clearance now: cells seen beside it after it came
        there) may stay as close as it is over the first ``escape_m`` of the path, but no closer.
        Without that exception the robot's own position fails the test, no plan is ever accepted,
        and the robot stands still beside the cell that put it there."""
        c = self.config
        d, ss = self._clearances(s, l, tree)
        need = np.full(d.shape, c.radius)
        if start_clearance < c.radius and len(ss):
            # 1 mm of slack: the start's own sample, evaluated again, may differ in the last bits
            need[ss - ss[0] <= c.escape_m] = start_clearance - 1e-3
        return bool(np.all(d >= need)), float(np.min(d))

    def _previous_still_free(
        self, s_robot: float, tree: ClearanceField | None, start_clearance: float
    ) -> bool:
        p = self.previous
        if p is None or len(p.s) < 2:
            return False
        ahead = p.s >= s_robot - self.config.ds
        if ahead.sum() < 2:
            return False
        return self._path_clear(p.s[ahead], p.l[ahead], tree, start_clearance)[0]

    def _dynamic_w_l(self, l_robot: float, clearance_ref: float) -> float:
        c = self.config
        far_robot = np.clip(abs(l_robot) / c.deviation_full, 0.0, 1.0)
        obst = clearance_ref - c.radius
        far_obst = 1.0 if not np.isfinite(obst) else float(np.clip(obst / c.obstacle_far, 0.0, 1.0))
        factor = 1.0 + (c.dynamic_gain - 1.0) * far_robot * far_obst
        factor = np.round(factor * 4.0) / 4.0
        return float(c.weights.l * factor)

    # -- the cycle -----------------------------------------------------------------------------
    def _pin_goal(
        self, stations: np.ndarray, s0: float, l_min: np.ndarray, l_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stations at and past the reference's end (the goal) get ``|l| ≤ goal_tolerance``: the plan must
        end on the goal, not wherever the smoothness terms leave it. Within ``goal_pin_min_m`` of the
        end the pin is dropped (the plan has converged by then, and a late pin could make the QP
        infeasible for a robot that is already close)."""
        c = self.config
        end = stations >= self.ref.length - 1e-9
        if not end.any() or self.ref.length - s0 < c.goal_pin_min_m:
            return l_min, l_max
        lo, hi = l_min.copy(), l_max.copy()
        lo[end] = np.maximum(lo[end], -c.goal_tolerance)
        hi[end] = np.minimum(hi[end], c.goal_tolerance)
        bad = lo > hi  # an obstacle on the goal itself: leave those stations as they were
        lo[bad], hi[bad] = l_min[bad], l_max[bad]
        return lo, hi

    def plan(
        self, pose: np.ndarray, obstacle_points_xy: np.ndarray | ClearanceField | None, v: float = 0.0
    ) -> LocalPlan:
        """Plan from ``pose`` = (x, y, yaw) [m, m, rad] around ``obstacle_points_xy`` — (N, 2) world
        points [m], or a :class:`ClearanceField` such as the layered costmap — at speed ``v`` [m/s]
        (only used for ``latency_s``)."""
        t0 = time.perf_counter()
        c = self.config
        pose = np.asarray(pose, dtype=float).reshape(-1)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            xy0 = pose[:2] if pose.size >= 2 else np.full(2, np.nan)
            return self._stop(xy0, t0, {}, f"pose must be 3 finite numbers, got {pose.tolist()}")
        if isinstance(obstacle_points_xy, ClearanceField):
            tree: ClearanceField | None = obstacle_points_xy
        else:
            try:
                pts = np.asarray(obstacle_points_xy if obstacle_points_xy is not None else [], dtype=float)
                # the shape is checked before any reshape: (4, 3) must not pass as six points
                if pts.size and (pts.ndim != 2 or pts.shape[1] != 2):
                    raise ValueError(pts.shape)
                pts = pts if pts.size else np.empty((0, 2))
            except (ValueError, TypeError) as exc:
                return self._stop(pose[:2], t0, {}, f"obstacle points are not (N, 2): {exc}")
            tree = PointClearance(pts) if len(pts) else None

        # Robot state in the Frenet frame; clip l′, l″ to the limits (a robot facing sideways has
        # |l′| → ∞) so the QP's initial state stays meaningful.
        s_r, l_r, dl_r, ddl_r = (float(a[0]) for a in states_to_frenet(
            self.ref, pose[None, :2], np.array([pose[2]]), np.zeros(1)))  # fmt: skip
        if not np.isfinite(dl_r):
            dl_r = np.sign(dl_r) * c.limits.dl if np.isfinite(np.sign(dl_r)) else 0.0
        dl_r = float(np.clip(dl_r, -c.limits.dl, c.limits.dl))
        dth_r = float(wrap_angle(pose[2] - float(self.ref.evaluate(s_r)[2])))
        if abs(dth_r) > 0.5 * math.pi:
            # Facing away from the line, the robot's heading has no l′: tan(Δθ) folds a heading
            # behind onto one ahead (at Δθ ≈ ±π, l′ ≈ 0, and the plan starts straight behind the
            # robot, where the controller's turn direction is left to rounding: a robot turned
            # ±13° back and forth for 115 s). The plan starts as far towards the robot's side as
            # the limits allow instead, so the controller turns the short way, and one way.
            dl_r = math.copysign(c.limits.dl, dth_r)
        ddl_r = float(np.clip(ddl_r, -c.limits.ddl, c.limits.ddl)) if np.isfinite(ddl_r) else 0.0
        s0 = s_r + max(float(v), 0.0) * c.latency_s if np.isfinite(v) else s_r

        init = (l_r, dl_r, 0.0)
        # the robot's own clearance now [m] (see _path_clear)
        c_robot = float(np.min(tree.clearance(pose[None, :2]))) if tree is not None else float("inf")
        status_ok = "ok"
        if self._prev_solution is not None:
            ps, pl, pdl, pddl = self._prev_solution
            if ps[0] - 1e-9 <= s0 <= ps[-1]:
                l_p = float(np.interp(s0, ps, pl))
                dl_p = float(np.interp(s0, ps, pdl))
                dth = abs(np.arctan(dl_r) - np.arctan(dl_p))
                if abs(l_r - l_p) <= c.stitch_distance and dth <= c.stitch_heading:
                    init = (l_p, dl_p, float(np.interp(s0, ps, pddl)))
                    status_ok = "stitched"

        # Rough path.
        t1 = time.perf_counter()
        stations = s0 + np.arange(self.n) * c.ds
        grid = lateral_grid(
            self.ref,
            stations,
            self._l_samples,
            tree,
            max_range=max(c.d0, c.radius + c.buffer) + c.lateral_step,
            free_beyond_s=self.ref.length + c.radius,
        )
        # A robot already closer than the threshold must be let out: with the full threshold from
        # station 1 on, a robot with a wall on its other side finds every sample there infeasible and
        # the rough path is "blocked" however the way out leads. It may not linger, though: the
        # threshold ramps from its own clearance up to the full one over escape_m, so every plan leads
        # away. (A flat threshold at its own clearance, tried first, let a robot slide along a padded
        # lamp a millimetre closer each cycle until it touched the base: corridor-test-28058.)
        full = c.radius + c.margin
        need = np.full(self.n, full)
        if c_robot < full:
            frac = np.clip((stations - stations[0]) / max(c.escape_m, 1e-9), 0.0, 1.0)
            need = np.minimum(full, c_robot - 1e-3 + frac * (full - c_robot + 1e-3))
        rough = rough_path(grid, init[0], self._rough_cfg, need)
        t2 = time.perf_counter()
        # Preferred clearance radius + buffer where there is room, radius + margin in gaps.
        bnds = lateral_bounds(grid, rough, need, max(c.buffer - c.margin, 0.0), c.corridor_half_width)
        t3 = time.perf_counter()
        rough_t = (stations, rough.l)
        bounds_t = self._pin_goal(stations, s0, bnds.l_min, bnds.l_max)
        timings = {"rough_path": 1e3 * (t2 - t1), "bounds": 1e3 * (t3 - t2)}
        blocked = not rough.ok
        self.blocked_cycles = self.blocked_cycles + 1 if blocked else 0

        # QP, warm-started from the previous solution moved to the new stations.
        w_l = self._dynamic_w_l(l_r, float(np.min(grid.clearance[:, self._ref_col])))
        warm = None
        extra: dict[str, np.ndarray] = {}
        if self._prev_solution is not None:
            ps, pl, pdl, pddl = self._prev_solution
            warm = np.concatenate([np.interp(stations, ps, a) for a in (pl, pdl, pddl)])
            if isinstance(self.qp, CondensedJerkPathQP):
                extra["l_prev"] = np.where(stations <= ps[-1] + 1e-9, warm[: self.n], np.nan)
        res = self.qp.solve(bounds_t, init, w_l=w_l, warm_x=warm, **extra)
        solved = res.status_val in (SOLVED, SOLVED_INACCURATE) and np.all(np.isfinite(res.l))
        if not solved and self.qp_relaxed is not None:
            res2 = self.qp_relaxed.solve(bounds_t, init, w_l=w_l, warm_x=warm, **extra)
            if res2.status_val in (SOLVED, SOLVED_INACCURATE) and np.all(np.isfinite(res2.l)):
                res = QPResult(res2.l, res2.dl, res2.ddl, res2.status, res2.status_val,
                               res.iterations + res2.iterations, res.solve_ms + res2.solve_ms)  # fmt: skip
                solved = True
        t4 = time.perf_counter()
        timings["qp"] = 1e3 * (t4 - t3)

        # Output cut: at the goal, and before the blockage when blocked.
        keep = stations <= self.ref.length + 1e-9
        if blocked:
            keep &= np.arange(self.n) < rough.reached
        keep[: min(2, self.n)] = True
        message = ""
        if solved:
            ok, clear = self._path_clear(stations[keep], res.l[keep], tree, c_robot)
            if not ok:
                solved = False
                message = f"QP path within {clear:.3f} m of an obstacle point (radius {c.radius} m)"
        else:
            message = f"QP {res.status}"

        if solved:
            self._prev_solution = (stations, res.l, res.dl, res.ddl)
            x, y, th, k = frenet_to_states(self.ref, stations[keep], res.l[keep], res.dl[keep],
                                           res.ddl[keep])  # fmt: skip
            timings["total"] = 1e3 * (time.perf_counter() - t0)
            plan = LocalPlan(
                status="blocked" if blocked else status_ok,
                xy=np.column_stack([x, y]),
                theta=th,
                kappa=k,
                s=stations[keep],
                l=res.l[keep],
                dl=res.dl[keep],
                ddl=res.ddl[keep],
                rough=rough_t,
                bounds=bounds_t,
                timings=timings,
                qp_iterations=res.iterations,
                blocked_cycles=self.blocked_cycles,
                w_l=w_l,
                message="no feasible rough path over the horizon" if blocked else "",
            )
            if not blocked:
                self.previous = plan
            return plan

        if blocked:
            return self._stop(pose[:2], t0, timings, "no feasible rough path; " + message,
                              rough_t, bounds_t, status="blocked", iters=res.iterations)  # fmt: skip
        if self._previous_still_free(s_r, tree, c_robot):
            p = self.previous
            timings["total"] = 1e3 * (time.perf_counter() - t0)
            # the previous path, with this cycle's search results and timings
            return replace(
                p,
                status="fallback_previous",
                rough=rough_t,
                bounds=bounds_t,
                timings=timings,
                qp_iterations=res.iterations,
                blocked_cycles=self.blocked_cycles,
                w_l=w_l,
                message=message,
            )
        if c.rough_fallback:
            fb = self._rough_plan(stations, rough.l, keep, tree, rough_t, bounds_t, timings, t0, res.iterations, w_l,
                                  message, c_robot)  # fmt: skip
            if fb is not None:
                return fb
        self.previous = None
        self._prev_solution = None
        return self._stop(pose[:2], t0, timings, message, rough_t, bounds_t, iters=res.iterations)

    def _rough_plan(self, stations: np.ndarray, rough_l: np.ndarray, keep: np.ndarray, tree: ClearanceField | None,
                    rough_t, bounds_t, timings: dict[str, float], t0: float, iters: int, w_l: float,
                    message: str, start_clearance: float) -> LocalPlan | None:  # fmt: skip
        """The DP path as the plan: l smoothed by a 3-tap mean where that stays clear, l′ and l″ by
        finite differences; None when even that is not clear (``_path_clear``)."""
        s_k, l_k = stations[keep], rough_l[keep].astype(float)
        if len(s_k) < 3:
            return None
        sm = l_k.copy()
        sm[1:-1] = (l_k[:-2] + l_k[1:-1] + l_k[2:]) / 3.0
        sm[0] = l_k[0]
        l_use = sm if self._path_clear(s_k, sm, tree, start_clearance)[0] else l_k
        if not self._path_clear(s_k, l_use, tree, start_clearance)[0]:
            return None
        dl = np.gradient(l_use, s_k)
        ddl = np.gradient(dl, s_k)
        x, y, th, k = frenet_to_states(self.ref, s_k, l_use, dl, ddl)
        timings["total"] = 1e3 * (time.perf_counter() - t0)
        # No QP solution to stitch from: the next cycle starts from the robot's own state.
        self._prev_solution = None
        return LocalPlan(
            status="fallback_rough", xy=np.column_stack([x, y]), theta=th, kappa=k, s=s_k, l=l_use, dl=dl,
            ddl=ddl, rough=rough_t, bounds=bounds_t, timings=timings, qp_iterations=iters,
            blocked_cycles=self.blocked_cycles, w_l=w_l, message="QP failed; driving the rough path: " + message,
        )  # fmt: skip
