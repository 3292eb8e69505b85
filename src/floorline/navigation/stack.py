"""The robot's autonomy: ``NavigationStack.step(observation, pose, t) -> Command`` (DESIGN §8).

Per camera frame the stack runs, in order (Nav2's split of responsibilities):

1. **costmap**: fold the frame's rays into the layered costmap (static, obstacles, denoise, inflation);
2. **progress**: the progress checker (0.5 m in 10 s); a stall starts the recovery sequence;
3. **global**: the paper's A* on the 1 m prior grid gave the first reference; a *replan* on the
   costmap (cost-aware A*) runs at most every ``replan_period_s`` while the reference ahead crosses
   a lethal cell, and whenever the local planner has reported the way blocked for
   ``blocked_cycles_to_replan`` cycles; no route at all starts the recovery sequence;
4. **local**: the Frenet DP + piecewise-jerk QP planner on the same costmap;
5. **control**: LQR on the local plan at the control rate (:meth:`control`), or the running recovery
   behaviour's command.

The stack never touches the simulator: it sees an :class:`~floorline.perception.modes.Observation`
(rays already in the map frame), its believed pose and the time. Every behaviour change is an
:class:`Event` with its time and cause. After ``max_retries`` recoveries without progress the stack
*aborts* with the reason and commands zero from then on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.control.lqr import LQRConfig, LQRController
from floorline.control.path import TrackPath
from floorline.geometry.transforms import wrap_angle
from floorline.mapping.costmap import CostmapConfig, LayeredCostmap
from floorline.mapping.prior_map import PriorMap
from floorline.navigation.behaviors import (
    Behavior,
    ProgressChecker,
    ProgressConfig,
    RecoveryConfig,
    RecoverySequence,
)
from floorline.navigation.errors import NavigationInputError
from floorline.perception.modes import Observation
from floorline.planning.costmap_planner import CostmapPlannerConfig, NoRouteError, plan_on_costmap
from floorline.planning.errors import PlanningError
from floorline.planning.frenet import cartesian_to_frenet
from floorline.planning.global_path import plan_global
from floorline.planning.local_planner import LocalPlan, LocalPlanner, LocalPlannerConfig
from floorline.planning.reference_line import ReferenceLine
from floorline.rig import RigConfig

#: The recovery cause of a costmap without a route to the goal.
NO_ROUTE = "no route to the goal on the costmap"

#: The local plan's preferred buffer beyond the robot radius (m) where neither the caller nor the
#: sensor names one: round 3's choice on train-split worlds (BENCHMARKS.md).
DEFAULT_PREFERRED_BUFFER_M = 0.2


@dataclass(frozen=True)
class StackConfig:
    """Settings of the navigation stack (SI units).

    Attributes:
        goal_tolerance_m: the stack stops when it believes itself this close to the goal (m).
        turn_in_place_rad: without a drivable plan the robot turns on the spot towards the reference;
            only cycles with a smaller heading error than this count as blocked (rad).
        blocked_cycles_to_replan: consecutive blocked local plans that trigger a costmap replan.
        replan_period_s: at most one costmap replan per this period (s): Nav2's 1 Hz.
        lookahead_m: the reference is "blocked" when a lethal cell lies on it within this (m).
        preferred_buffer_m: clearance the local plan keeps beyond the robot radius where there is
            room (m); in gaps it narrows to the costmap's lethal margin. None: the sensor's
            (``Perception.preferred_buffer_m``, set by the episode runner), else
            ``DEFAULT_PREFERRED_BUFFER_M``. Chosen on train-split worlds.
        escape_ahead_m: the stretch of the tracked path (m) whose clearance the speed regulation may
            use instead of the robot's own, when that stretch leads away (``_regulation_clearance``).
        escape_speed_mps: when even that stretch is inside the stop distance but leads away (no
            point of it nearer the obstacles than the robot is now, its end farther), the robot
            creeps out at this speed (m/s) instead of standing (``_leads_away``).
        approach_guard_s: the approach guard's horizon (s); 0: off; None: the sensor's
            (``Perception.approach_guard_s``, set by the episode runner), else off. Before each
            command goes out, the robot's own arc under it (its speed and yaw rate held) is checked
            ``approach_guard_s`` ahead against the costmap: it may not enter the lethal radius, and a
            robot already inside it may not get closer. Where it would, the forward speed is cut to what covers the free
            part of the arc in that time, and the yaw rate is kept (a disc turns where it stands).
            Nav2's Collision Monitor "approach" model (``time_before_collision``), read on the
            costmap. The local plan keeps the lethal radius, but the robot is off its plan by its
            tracking error, and the speed floor and the escape creep move it on regardless
            (``_approach_guard``).
        rotate_engage_rad, rotate_disengage_rad, rotate_sample_m: the rotation shim (Nav2's
            RotationShimController, with its defaults ``angular_dist_threshold`` π/4,
            ``angular_disengage_threshold`` π/8 and ``forward_sampling_distance`` 0.5 m). At the
            start and after each recovery (not after a replan), a standing robot whose heading is
            more than ``rotate_engage_rad`` off the direction to the reference point
            ``rotate_sample_m`` ahead turns on the spot until it is within ``rotate_disengage_rad``,
            then the local planner and the controller take over. Without it a robot facing away
            set off along the local plan's first heading, which the Frenet frame clips to 45° off
            the reference, or swung to and fro between fresh and stitched plans (``_rotation_shim``).
            ``rotate_engage_rad`` = π (or more) switches it off, and is the default: on 15
            train-split worlds (benchmarks/choose_stack.py ``--sweep r13``, seeds 10840–10854) the
            shim at π/4 won one world (with the oracle) and lost five: one with the lidar (a plant
            above the scan plane), two with the oracle, two with the camera.
        costmap, progress, recovery: the layers' settings.
        replanner: the cost-aware replanner's settings (None: ``CostmapPlannerConfig()``; the
            episode runner fills in the sensor's, ``Perception.replanner_config``).
        planner: the local planner's settings (None: ``default_planner_config``, from the rig, the
            buffer and the costmap's lethal margin; the episode runner fills in the sensor's path-QP
            solver, ``Perception.planner_config``).
        controller: the path tracker's settings and speed policy (None: ``LQRConfig()``; the episode
            runner fills in the sensor's, ``Perception.controller_config``).
    """

    goal_tolerance_m: float = 0.3
    turn_in_place_rad: float = 0.6
    blocked_cycles_to_replan: int = 3
    replan_period_s: float = 1.0
    lookahead_m: float = 4.0
    preferred_buffer_m: float | None = None
    escape_ahead_m: float = 0.3
    escape_speed_mps: float = 0.1
    approach_guard_s: float | None = None
    rotate_engage_rad: float = math.pi
    rotate_disengage_rad: float = math.pi / 8
    rotate_sample_m: float = 0.5
    costmap: CostmapConfig | None = None
    replanner: CostmapPlannerConfig | None = None
    progress: ProgressConfig = field(default_factory=ProgressConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    planner: LocalPlannerConfig | None = None
    controller: LQRConfig | None = None

    def __post_init__(self) -> None:
        b = self.preferred_buffer_m
        if b is not None and not (math.isfinite(b) and b >= 0):
            raise NavigationInputError(
                f"must be a finite number >= 0 or None, got {b!r}", field="stack.preferred_buffer_m"
            )
        for name in ("escape_ahead_m", "escape_speed_mps", "approach_guard_s"):
            v = getattr(self, name)
            if v is None and name == "approach_guard_s":
                continue
            if not (math.isfinite(v) and v >= 0):
                raise NavigationInputError(f"must be a finite number >= 0, got {v!r}", field=f"stack.{name}")
        for name in ("rotate_engage_rad", "rotate_disengage_rad", "rotate_sample_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise NavigationInputError(f"must be a finite number > 0, got {v!r}", field=f"stack.{name}")
        if self.rotate_disengage_rad > self.rotate_engage_rad:
            raise NavigationInputError(
                f"must not exceed rotate_engage_rad ({self.rotate_engage_rad!r}), got {self.rotate_disengage_rad!r}",
                field="stack.rotate_disengage_rad",
            )


def default_planner_config(cfg: StackConfig, radius_m: float, lethal_margin_m: float) -> LocalPlannerConfig:
    """The local planner's settings the stack derives when ``cfg.planner`` is None: the robot's
    radius (m), the preferred buffer beyond it (m) and the costmap's lethal margin (m), to which the
    lateral bounds narrow in gaps."""
    buffer = DEFAULT_PREFERRED_BUFFER_M if cfg.preferred_buffer_m is None else cfg.preferred_buffer_m
    return LocalPlannerConfig(radius=radius_m, buffer=buffer, margin=lethal_margin_m)


@dataclass(frozen=True)
class Command:
    """A velocity command in ``base_link``: forward ``v`` (m/s), yaw rate ``w`` (rad/s)."""

    v: float
    w: float


@dataclass(frozen=True)
class Event:
    """Something the stack decided: ``kind`` (replan, recovery, abort, arrived, ...), when (s) and why."""

    t: float
    kind: str
    cause: str
    detail: str = ""

    def __str__(self) -> str:
        tail = f" ({self.detail})" if self.detail else ""
        return f"t={self.t:.1f}s: {self.kind}: {self.cause}{tail}"


@dataclass(frozen=True)
class StepInfo:
    """What one :meth:`NavigationStack.step` did (for the episode's per-cycle log); times in ms."""

    state: str
    behavior: str | None
    plan_status: str
    costmap_ms: float
    replan_ms: float
    plan_ms: float
    total_ms: float
    rough_path_ms: float
    bounds_ms: float
    qp_ms: float
    qp_iterations: int
    replanned: bool


class NavigationStack:
    """Costmap → planners → controller → behaviours; see the module docstring."""

    def __init__(
        self,
        prior: PriorMap,
        start_pose: ArrayLike,
        goal_xy: ArrayLike,
        rig: RigConfig,
        config: StackConfig | None = None,
        world_source: object | None = None,
    ) -> None:
        """``world_source`` (the world file, if any) names the file in input errors."""
        self.config = cfg = config if config is not None else StackConfig()
        self.rig = rig
        self.goal = np.asarray(goal_xy, dtype=float).reshape(2)
        start = np.asarray(start_pose, dtype=float).reshape(-1)
        radius = rig.robot.radius_m
        cm_cfg = cfg.costmap if cfg.costmap is not None else CostmapConfig(robot_radius_m=radius)
        self.costmap = LayeredCostmap(prior, cm_cfg, start_xy=start[:2])
        self.replanner_config = cfg.replanner if cfg.replanner is not None else CostmapPlannerConfig()
        self.planner_config = cfg.planner or default_planner_config(cfg, radius, cm_cfg.lethal_margin_m)
        # The paper's first reference: A* on the 1 m prior grid, mean filter, spline.
        self.grid = prior.planning_grid(resolution=1.0, inflate_m=radius)
        try:
            gp = plan_global(self.grid, start[:2], self.goal)
        except PlanningError as exc:
            reason = str(exc).split(": ", 1)[-1]  # drop the planner's own field prefix
            raise NavigationInputError(
                f"start {tuple(np.round(start[:2], 3).tolist())} and goal {tuple(np.round(self.goal, 3).tolist())}"
                f" are not connected: {reason}",
                path=world_source,
                field="start/goal",
            ) from exc
        self.astar_xy = gp.astar_xy
        self._set_reference(ReferenceLine.from_waypoints(gp.smoothed_xy))
        self.controller = LQRController(cfg.controller or LQRConfig())
        self.progress = ProgressChecker(cfg.progress)
        self.recovery = RecoverySequence(cfg.recovery)
        self.events: list[Event] = []
        self.state = "navigating"  # navigating | recovering | arrived | aborted
        self.abort_reason: str | None = None
        self.replans = 0
        self.plan: LocalPlan | None = None
        self._track: TrackPath | None = None
        self._behavior: Behavior | None = None
        self._behavior_cause = ""
        self._unpad_xy: NDArray[np.float64] | None = None  # where the padding was suspended
        self._last_replan_t = -math.inf
        self._last_check_t = -math.inf
        self._speed = 0.0
        self._heading_err = 0.0
        self._stuck = 0
        self.references: list[tuple[float, NDArray[np.float64]]] = [(0.0, self.reference.xy.copy())]
        self._arm_shim()

    def _arm_shim(self) -> None:
        """Arm the rotation shim (see ``_rotation_shim``): at the start and after each recovery, the
        two moments a robot stands with a heading that owes nothing to its path."""
        self._shim_armed = True
        self._shim_active = False
        self._shim_xy: NDArray[np.float64] | None = None

    # --- references ---------------------------------------------------------------------------
    def _set_reference(self, ref: ReferenceLine) -> None:
        self.reference = ref
        if getattr(self, "planner", None) is None:
            self.planner = LocalPlanner(ref, self.planner_config)
        else:
            self.planner.set_reference(ref)

    def _event(self, t: float, kind: str, cause: str, detail: str = "") -> None:
        self.events.append(Event(float(t), kind, cause, detail))

    def reference_blocked(self, pose: NDArray[np.float64]) -> bool:
        """Does the reference cross a lethal costmap cell within ``lookahead_m`` ahead of the robot?"""
        s, _ = cartesian_to_frenet(self.reference, np.asarray(pose[:2], dtype=float).reshape(1, 2))
        s0 = float(np.clip(s[0], 0.0, self.reference.length))
        s1 = min(self.reference.length, s0 + self.config.lookahead_m)
        if s1 - s0 < 0.1:
            return False
        ss = np.arange(s0 + 0.3, s1, 0.5 * self.costmap.resolution)
        if len(ss) == 0:
            return False
        x, y, _, _ = self.reference.interpolate(ss)
        return bool(
            np.any(self.costmap.clearance(np.column_stack([x, y])) < self.costmap.config.lethal_radius_m)
        )

    def replan(self, pose: NDArray[np.float64], t: float, cause: str) -> bool:
        """Cost-aware A* on the costmap from the robot to the goal; False (and an event) if none."""
        self._last_replan_t = t
        try:
            path = plan_on_costmap(self.costmap, pose[:2], self.goal, self.replanner_config)
        except (NoRouteError, PlanningError) as exc:
            self._event(t, "no_route", cause, str(exc))
            return False
        self._set_reference(path.reference)
        self.replans += 1
        self.references.append((float(t), path.reference.xy.copy()))
        self._event(t, "replan", cause, f"#{self.replans}, {path.reference.length:.1f} m")
        return True

    # --- the cycle ----------------------------------------------------------------------------
    def step(self, observation: Observation | None, pose: ArrayLike, t: float) -> tuple[Command, StepInfo]:
        """One camera-rate cycle with the robot believed at ``pose`` (x, y, yaw; m, rad, map frame)."""
        t_start = time.perf_counter()
        pose = np.asarray(pose, dtype=float).reshape(3)
        rays = observation.rays if observation is not None else None
        weights = observation.weights if observation is not None else None
        if np.all(np.isfinite(pose)):
            self.costmap.update(rays, pose[:2], weights=weights)
        t_cost = time.perf_counter()
        replan_ms = 0.0
        replanned = False
        plan_ms = 0.0
        if self.state in ("aborted", "arrived"):
            return self._finish(Command(0.0, 0.0), t_start, t_cost, 0.0, 0.0, False)
        if not np.all(np.isfinite(pose)):
            self._track = None
            return self._finish(Command(0.0, 0.0), t_start, t_cost, 0.0, 0.0, False)
        if float(np.hypot(*(pose[:2] - self.goal))) <= self.config.goal_tolerance_m:
            self.state = "arrived"
            self._event(t, "arrived", "within the goal tolerance")
            return self._finish(Command(0.0, 0.0), t_start, t_cost, 0.0, 0.0, False)
        self.recovery.note_pose(pose)
        self._restore_padding(pose, t)

        if self.state == "recovering":
            cmd = self.control(pose, t)
            return self._finish(cmd, t_start, t_cost, 0.0, 0.0, False)

        if not self.progress.check(pose, t):
            self._start_recovery(pose, t, f"no progress: less than {self.config.progress.required_movement_m} m "
                                 f"in {self.config.progress.time_allowance_s:g} s")  # fmt: skip
            cmd = self.control(pose, t)
            return self._finish(cmd, t_start, t_cost, 0.0, 0.0, False)

        # Global: replan on the costmap when the way is blocked (rate-limited; the reference itself
        # is checked at twice the replan rate, not every cycle).
        due = t - self._last_replan_t >= self.config.replan_period_s
        t_r = time.perf_counter()
        if due:
            cause = None
            if self._stuck >= self.config.blocked_cycles_to_replan:
                cause = f"local planner blocked for {self._stuck} cycles"
            elif t - self._last_check_t >= 0.5 * self.config.replan_period_s:
                self._last_check_t = t
                if self.reference_blocked(pose):
                    cause = "reference blocked in the costmap"
            if cause is not None:
                if self.replan(pose, t, cause):
                    replanned = True
                    self._stuck = 0
                else:
                    replan_ms = 1e3 * (time.perf_counter() - t_r)
                    self._start_recovery(pose, t, NO_ROUTE)
                    cmd = self.control(pose, t)
                    return self._finish(cmd, t_start, t_cost, replan_ms, 0.0, False)
        replan_ms = 1e3 * (time.perf_counter() - t_r)

        # Local plan on the same costmap.
        t_p = time.perf_counter()
        plan = self.planner.plan(pose, self.costmap, v=self._speed)
        plan_ms = 1e3 * (time.perf_counter() - t_p)
        self.plan = plan
        self._heading_err = self._reference_heading_error(pose)
        if plan.status in ("blocked", "stop") and abs(self._heading_err) < self.config.turn_in_place_rad:
            self._stuck += 1
        else:
            self._stuck = 0
        self._track = _track_path(plan)
        cmd = self.control(pose, t)
        return self._finish(cmd, t_start, t_cost, replan_ms, plan_ms, replanned)

    def _finish(self, cmd: Command, t_start: float, t_cost: float, replan_ms: float, plan_ms: float,
                replanned: bool) -> tuple[Command, StepInfo]:  # fmt: skip
        p = self.plan
        timings = p.timings if p is not None and plan_ms > 0 else {}
        info = StepInfo(
            state=self.state,
            behavior=self._behavior.name
            if self._behavior is not None
            else ("rotate_to_path" if self._shim_active else None),
            plan_status=p.status if p is not None and plan_ms > 0 else "none",
            costmap_ms=1e3 * (t_cost - t_start),
            replan_ms=replan_ms,
            plan_ms=plan_ms,
            total_ms=1e3 * (time.perf_counter() - t_start),
            rough_path_ms=float(timings.get("rough_path", 0.0)),
            bounds_ms=float(timings.get("bounds", 0.0)),
            qp_ms=float(timings.get("qp", 0.0)),
            qp_iterations=int(p.qp_iterations) if p is not None and plan_ms > 0 else 0,
            replanned=replanned,
        )
        return cmd, info

    # --- behaviours ---------------------------------------------------------------------------
    def _start_recovery(self, pose: NDArray[np.float64], t: float, cause: str) -> None:
        if self.recovery.exhausted:
            self.state = "aborted"
            self.abort_reason = f"recovery exhausted after {self.recovery.total} recoveries: {cause}"
            self._behavior = None
            self._track = None
            self._event(t, "abort", cause, self.abort_reason)
            return
        if cause == NO_ROUTE and self.config.recovery.unpad_m > 0 and self.costmap.padding_active:
            self.costmap.suspend_padding(True)
            self._unpad_xy = np.asarray(pose[:2], dtype=float).copy()
            self._event(
                t, "recovery", cause, f"thin padding suspended for {self.config.recovery.unpad_m:g} m"
            )
        name = self.recovery.next_step()
        self._behavior_cause = cause
        if name == "backup" and not self._space_behind(pose):
            self._event(t, "recovery", cause, "backup skipped: the costmap behind is not free")
            name = self.recovery.next_step()  # wait instead
        if name == "clear":
            rc = self.config.recovery
            # the first clear of a streak keeps confirmed cells; a later one forgets them too
            keep = math.inf
            if self.recovery.passes == 0 and rc.clear_keep_logodds is not None:
                keep = float(rc.clear_keep_logodds)
            forgotten = self.costmap.clear_beyond(pose[:2], rc.clear_keep_radius_m, keep_logodds=keep)
            kept = f", cells at log-odds >= {keep:g} kept" if math.isfinite(keep) else ""
            self._event(t, "recovery", cause, f"clear: {forgotten} credible cells forgotten{kept}")
            self._end_recovery(pose, t)
            return
        self._behavior = self.recovery.make(name)
        assert self._behavior is not None
        self._behavior.start(pose, t)
        self.state = "recovering"
        self._track = None
        self._event(t, "recovery", cause, name)

    def _restore_padding(self, pose: NDArray[np.float64], t: float) -> None:
        """Restore the thin-obstacle padding once the robot is ``unpad_m`` from where it was suspended."""
        if self._unpad_xy is None:
            return
        if float(np.hypot(*(pose[:2] - self._unpad_xy))) >= self.config.recovery.unpad_m:
            self.costmap.suspend_padding(False)
            self._unpad_xy = None
            self._event(t, "padding_restored", NO_ROUTE, f"{self.config.recovery.unpad_m:g} m on")

    def _end_recovery(self, pose: NDArray[np.float64], t: float) -> None:
        self._behavior = None
        self.state = "navigating"
        self._stuck = 0
        self.progress.reset(pose, t)
        self.planner.reset()
        self._arm_shim()
        if not self.replan(pose, t, f"after recovery ({self._behavior_cause})"):
            # No route after this recovery either: the next recovery starts at once.
            self._start_recovery(pose, t, NO_ROUTE)

    def _space_behind(self, pose: NDArray[np.float64]) -> bool:
        """May the robot back up ``backup_m``? Every point of the way back must keep the robot's centre
        outside the robot radius of an obstacle (Nav2's footprint check against inscribed cells), or,
        for a robot already closer than that, no closer than it is now: backing out of a tight spot is
        what the behaviour is for, and a check against the lethal radius would refuse exactly that."""
        d = self.config.recovery.backup_m
        u = np.linspace(0.05, d + 0.05, 8)[:, None]
        back = pose[:2] - u * np.array([math.cos(pose[2]), math.sin(pose[2])])
        now = float(self.costmap.clearance(np.asarray(pose[:2], dtype=float).reshape(1, 2))[0])
        need = min(self.costmap.config.robot_radius_m, now)
        return bool(np.all(self.costmap.clearance(back) >= need))

    # --- control ------------------------------------------------------------------------------
    def control(self, pose: ArrayLike, t: float) -> Command:
        """The command at the control rate between camera frames (``pose`` believed, ``t`` in s)."""
        pose = np.asarray(pose, dtype=float).reshape(3)
        if self.state in ("aborted", "arrived") or not np.all(np.isfinite(pose)):
            self._speed = 0.0
            return Command(0.0, 0.0)
        if self.state == "recovering" and self._behavior is not None:
            vw = self._behavior.command(pose, t)
            if vw is not None:
                self._speed = vw[0]
                return Command(float(vw[0]), float(vw[1]))
            self._event(t, "recovery_done", self._behavior_cause, self._behavior.name)
            self._end_recovery(pose, t)
            if self.state == "recovering" and self._behavior is not None:
                vw = self._behavior.command(pose, t) or (0.0, 0.0)
                return Command(float(vw[0]), float(vw[1]))
            return Command(0.0, 0.0)
        wmax = self.rig.robot.max_yaw_rate_rps
        w_shim = self._rotation_shim(pose)
        if w_shim is not None:
            self._speed = 0.0
            return Command(0.0, w_shim)
        if self._track is None:
            # No plan to follow: stand, and turn towards the reference (a disc turns on the spot).
            self._heading_err = self._reference_heading_error(pose)
            w = float(np.clip(-1.5 * self._heading_err, -wmax, wmax))
            self._speed = 0.0
            return Command(0.0, 0.0 if abs(self._heading_err) < 0.05 else w)
        dist_goal = float(np.hypot(*(pose[:2] - self.goal)))
        clear = self._regulation_clearance(pose, self._track)
        if clear <= self.controller.config.limits.stop_clearance_m and self._leads_away(pose, self._track):
            # creep out: the stretch is checked to get no closer, so the clearance ramp (which would
            # hold 0 m/s here) gives way to the escape speed; curvature, goal and heading limits stay
            v, w = self.controller.command(pose, self._track, clearance_m=math.inf, dist_to_goal_m=dist_goal)
            v = min(v, self.config.escape_speed_mps)
        else:
            v, w = self.controller.command(pose, self._track, clearance_m=clear, dist_to_goal_m=dist_goal)
        v = self._approach_guard(pose, v, w)
        self._speed = v
        return Command(float(v), float(w))

    def _approach_guard(self, pose: NDArray[np.float64], v: float, w: float) -> float:
        """The forward speed (m/s) the approach guard lets out for the command ``(v, w)`` at ``pose``.

        The robot's arc under the command is sampled every 1 cm (at most) out to
        ``v · approach_guard_s``. The first sample whose clearance is below ``min(now, r_lethal)``
        (``now``: the robot's own clearance; a robot inside the lethal radius may not get closer) is
        where the arc meets the obstacles. With ``d`` the distance of the last free sample before it,
        the speed becomes ``d / approach_guard_s``, so that the meeting stays that far ahead in time
        (Nav2's Collision Monitor, approach model). Exact for a unicycle: a point ``s`` along an arc
        of curvature ``κ = w / v`` from ``(x, y, ψ)`` lies at
        ``(x + (sin(ψ + κs) − sin ψ) / κ, y − (cos(ψ + κs) − cos ψ) / κ)``. Off by default: on 144
        train-split worlds it did not pay for the lidar (BENCHMARKS.md, round 30)."""
        horizon = self.config.approach_guard_s or 0.0
        if horizon <= 0 or v <= 0:
            return v
        reach = v * horizon
        s = np.arange(1, math.ceil(reach / 0.01) + 1) * (reach / math.ceil(reach / 0.01))
        x, y, psi = float(pose[0]), float(pose[1]), float(pose[2])
        kappa = w / v
        if abs(kappa * reach) < 1e-6:
            pts = np.column_stack([x + s * math.cos(psi), y + s * math.sin(psi)])
        else:
            pts = np.column_stack([
                x + (np.sin(psi + kappa * s) - math.sin(psi)) / kappa,
                y - (np.cos(psi + kappa * s) - math.cos(psi)) / kappa,
            ])  # fmt: skip
        now = float(self.costmap.clearance(np.array([[x, y]]))[0])
        # 2 mm of slack (set, not swept), so that an arc along a wall at a constant distance is not
        # stopped by round-off in the interpolated field
        limit = min(now, self.costmap.config.lethal_radius_m) - 0.002
        bad = np.flatnonzero(self.costmap.clearance(pts) < limit)
        if len(bad) == 0:
            return v
        free = float(s[bad[0] - 1]) if bad[0] > 0 else 0.0  # the last free sample's distance
        return min(v, free / horizon)

    def _rotation_shim(self, pose: NDArray[np.float64]) -> float | None:
        """The yaw rate (rad/s) of the rotation shim, or None when the path's own controller drives.

        Nav2's RotationShimController: at the start and after a recovery, a robot standing with its
        heading more than ``rotate_engage_rad`` off the way to go turns on the spot until it is within
        ``rotate_disengage_rad``; a disc robot may always turn where it stands. The way to go is the
        chord from the robot to the reference point ``rotate_sample_m`` ahead of its station, so the
        target does not move with the local plan (whose first heading follows the robot's). The shim
        is disarmed once it has turned, or once the robot has driven ``rotate_sample_m`` from where
        it first looked without needing it; the next recovery arms it again. Nav2 arms it on every
        new path; here a replan does not, because replans come while the way is blocked, where the
        local plan's way round knows better than the chord: armed on replans, a lidar robot in a
        cluttered train-split office (office-train-10830) turned to face each of four successive
        references, 100-120° apart, and arrived 19 s later.
        """
        c = self.config
        if not self._shim_armed or c.rotate_engage_rad >= math.pi:  # |err| ≤ π: never engages
            self._shim_armed = False
            return None
        xy = np.asarray(pose[:2], dtype=float)
        if self._shim_xy is None:
            self._shim_xy = xy.copy()
        s, _ = cartesian_to_frenet(self.reference, xy.reshape(1, 2))
        s_t = float(np.clip(s[0] + c.rotate_sample_m, 0.0, self.reference.length))
        tx, ty, _, _ = self.reference.interpolate(s_t)
        chord = np.array([float(tx) - xy[0], float(ty) - xy[1]])
        if float(np.hypot(*chord)) < 0.05:  # at the end of the reference: nothing to face
            self._shim_armed = self._shim_active = False
            return None
        err = float(wrap_angle(pose[2] - math.atan2(chord[1], chord[0])))
        if self._shim_active and abs(err) <= c.rotate_disengage_rad:
            self._shim_armed = self._shim_active = False
            return None
        if not self._shim_active:
            if abs(err) > c.rotate_engage_rad and abs(self._speed) < 0.05:
                self._shim_active = True
            else:
                if float(np.hypot(*(xy - self._shim_xy))) >= c.rotate_sample_m:
                    self._shim_armed = False
                return None
        wmax = self.rig.robot.max_yaw_rate_rps
        return float(np.clip(-1.5 * err, -wmax, wmax))

    def _regulation_clearance(self, pose: NDArray[np.float64], track: TrackPath) -> float:
        """The clearance (m) the controller's speed regulation sees: the robot's own; inside the
        regulation's stop distance, the least clearance over the tracked path's next
        ``escape_ahead_m`` when that is larger.

        The regulation stops the robot at ``stop_clearance_m``. Cells seen beside a robot after it
        came there can put it inside that distance; on its own clearance it would then stand for
        good beside a plan the local planner has checked, and every recovery would end there again
        (a train-split corridor, corridor-train-9752, stood 70 s so). A path that gets no closer over
        the next stretch is the way out, and is driven at the speed its clearance there allows.
        Outside the stop distance the robot's own clearance rules, as before."""
        now = float(self.costmap.clearance(pose[:2])[0])
        if now > self.controller.config.limits.stop_clearance_m:
            return now
        xy = np.column_stack([track.x, track.y])
        i = int(np.argmin(np.hypot(xy[:, 0] - pose[0], xy[:, 1] - pose[1])))
        ahead = (track.s > track.s[i]) & (track.s <= track.s[i] + self.config.escape_ahead_m)
        if not ahead.any():
            return now
        return max(now, float(np.min(self.costmap.clearance(xy[ahead]))))

    def _leads_away(self, pose: NDArray[np.float64], track: TrackPath) -> bool:
        """Does the tracked path's next ``escape_ahead_m`` lead away from the obstacles? Every point of
        it, sampled every 2 cm, is no nearer than the robot is now, and its end is at least a cell's
        quarter farther still.

        A robot deep inside the stop distance (a thin obstacle's padding, grown around it after it
        came there: office-train-10520 stood 80 s so, 1 cm short of the stop clearance 0.3 m ahead)
        has no stretch outside that distance to read. The local planner lets such a robot out along
        plans whose clearance grows back to the radius over their first 0.5 m, so a path that leads
        away is the way out."""
        now = float(self.costmap.clearance(pose[:2])[0])
        xy = np.column_stack([track.x, track.y])
        i = int(np.argmin(np.hypot(xy[:, 0] - pose[0], xy[:, 1] - pose[1])))
        s_q = track.s[i] + np.arange(1, round(self.config.escape_ahead_m / 0.02) + 1) * 0.02
        s_q = s_q[s_q <= track.s[-1] + 1e-9]
        if len(s_q) == 0:
            return False
        q = np.column_stack([np.interp(s_q, track.s, track.x), np.interp(s_q, track.s, track.y)])
        c = self.costmap.clearance(q)
        return bool(np.all(c >= now - 1e-4) and c[-1] >= now + 0.25 * self.costmap.resolution)

    def _reference_heading_error(self, pose: NDArray[np.float64]) -> float:
        """Robot yaw minus the reference line's heading at the robot's station (rad, wrapped)."""
        s, _ = cartesian_to_frenet(self.reference, np.asarray(pose[:2], dtype=float).reshape(1, 2))
        _, _, theta, _ = self.reference.interpolate(float(np.clip(s[0], 0.0, self.reference.length)))
        return float(wrap_angle(pose[2] - float(theta)))


def _track_path(plan: LocalPlan | None) -> TrackPath | None:
    if plan is None or plan.status == "stop" or len(plan.xy) < 2:
        return None
    xy = np.asarray(plan.xy, dtype=float)
    step = np.hypot(*np.diff(xy, axis=0).T)
    keep = np.concatenate([[True], step > 1e-6])
    if keep.sum() < 2:
        return None
    s = np.concatenate([[0.0], np.cumsum(step[keep[1:]])])
    return TrackPath(xy[keep, 0], xy[keep, 1], np.unwrap(plan.theta[keep]), plan.kappa[keep], s)
