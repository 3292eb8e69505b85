"""The episode runner and referee (DESIGN §8, after dm_control/Gymnasium: the environment owns the
simulator, the agent sees observations).

:class:`EpisodeRunner` owns the simulator. Per camera frame it reads the sensors through the
perception mode (the robot's *believed* pose; ground truth only for ``oracle``'s mask), hands the
observation to the :class:`~floorline.navigation.stack.NavigationStack`, and executes the commands at
the control rate. It referees with the simulator's ground truth: success (within
``goal_tolerance_m`` of the goal), collision (the robot disc touches anything), the time limit, the
minimum clearance and SPL, and classifies every failure by its cause:

- ``missed_obstacle``: a collision where the costmap did not hold the obstacle (perception missed it);
- ``controller``: a collision although the costmap held the obstacle;
- ``false_obstacle``: the robot ended blocked (aborted or out of time) with credible costmap cells
  where the true world has nothing near the robot or its way;
- ``recovery_exhausted``: aborted after its recoveries with no false obstacle to blame;
- ``planner``: out of time with no false obstacle in the way.

Every cycle leaves a typed :class:`CycleRecord`. Faults (issue 12) are injected here, between the
simulator and the stack, so the stack meets them as a real robot would.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.control.lqr import LQRConfig
from floorline.errors import InputError
from floorline.geometry.transforms import wrap_angle
from floorline.mapping.costmap import CostmapConfig
from floorline.mapping.occupancy import OccupancyGrid
from floorline.mapping.prior_map import PriorMap
from floorline.navigation.metrics import shortest_path_length, spl
from floorline.navigation.stack import Event, NavigationStack, StackConfig, StepInfo, default_planner_config
from floorline.perception.modes import Observation, Perception, make_perception
from floorline.planning.costmap_planner import CostmapPlannerConfig
from floorline.planning.local_planner import LocalPlan
from floorline.planning.reference_line import ReferenceLine
from floorline.rig import RigConfig
from floorline.worlds.schema import World, load_world

FAILURE_CAUSES = ("missed_obstacle", "false_obstacle", "planner", "controller", "recovery_exhausted")


class SimulatorLike(Protocol):
    """What the runner needs from a simulator (``floorline.sim.Simulator`` and the tests' fakes)."""

    def reset(self, pose: ArrayLike | None = None) -> None: ...

    def pose(self) -> NDArray[np.float64]: ...

    def step(self, v: float, omega: float, dt: float) -> bool: ...

    def clearance(self, xy: ArrayLike | None = None) -> float: ...

    def clearance_many(self, xy: ArrayLike, include_hidden: bool = False) -> NDArray[np.float64]: ...

    def in_collision(self) -> bool: ...

    def render(self, floor: bool = True) -> Any: ...

    def scan(self) -> NDArray[np.float32]: ...


@dataclass(frozen=True)
class EpisodeConfig:
    """Episode settings.

    Attributes:
        max_time_s: time limit (s of simulated time).
        control_hz: control rate (Hz); perception and planning run at the camera rate.
        goal_tolerance_m: success radius around the goal (m).
        pose_noise: 1-σ Gaussian jitter of the believed pose (m, m, rad); each ≥ 0 and finite.
        record_every: keep every k-th camera frame for the report (0: none).
        keep_plans: keep every cycle's LocalPlan with the pose it was planned from.
        stack: the navigation stack's settings.
        false_obstacle_m: a credible cell farther than this from every true surface is false (m).
        narrow_m: a false cell this close to a true surface narrows a passage (m; report only).
    """

    max_time_s: float = 120.0
    control_hz: float = 20.0
    goal_tolerance_m: float = 0.3
    pose_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    record_every: int = 0
    keep_plans: bool = False
    stack: StackConfig = field(default_factory=StackConfig)
    false_obstacle_m: float = 0.15
    narrow_m: float = 0.6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_time_s) and self.max_time_s > 0):
            raise InputError(
                f"must be a positive finite number of seconds, got {self.max_time_s}", field="--max-time"
            )
        noise = np.asarray(self.pose_noise, dtype=float)
        if noise.shape != (3,) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise InputError(
                f"needs three finite numbers >= 0, got {list(self.pose_noise)}", field="--pose-noise"
            )


@dataclass(frozen=True)
class CycleRecord:
    """One camera-rate cycle. Poses (x, y, yaw) in the map frame (m, rad); times in ms.

    ``step`` is what the stack reported (:class:`~floorline.navigation.stack.StepInfo`: state,
    behaviour, plan status, stage times, QP iterations); its fields read as the record's own
    (``record.costmap_ms``).
    """

    t: float
    pose: tuple[float, float, float]
    belief: tuple[float, float, float]
    perception_ms: float
    step: StepInfo
    plan_clearance_m: float | None
    note: str | None = None

    def __getattr__(self, name: str) -> Any:
        # only called for names the record itself lacks: the stack's step fields (guarded so that
        # copying or unpickling, which probe before ``step`` exists, never recurse)
        step = self.__dict__.get("step")
        if name.startswith("__") or step is None:
            raise AttributeError(name)
        return getattr(step, name)


@dataclass
class RecordedFrame:
    """A camera frame kept for the report."""

    t: float
    pose: NDArray[np.float64]
    rgb: NDArray[np.uint8] | None
    mask: NDArray[np.uint8] | None
    obstacle_xy: NDArray[np.float64]
    plan_xy: NDArray[np.float64]


def _stats(v: list[float]) -> dict[str, float | None]:
    a = np.asarray([x for x in v if math.isfinite(x)], dtype=float)
    if len(a) == 0:
        return {"median": None, "p95": None}
    return {"median": round(float(np.median(a)), 3), "p95": round(float(np.percentile(a, 95)), 3)}


def _finite(x: float, nd: int) -> float | None:
    return round(float(x), nd) if math.isfinite(x) else None


@dataclass
class EpisodeResult:
    """Outcome and measurements of one episode (field names follow DESIGN §7's ``navigate`` JSON)."""

    success: bool
    collision: bool
    timeout: bool
    aborted: bool
    failure_cause: str | None
    abort_reason: str | None
    time_s: float
    path_length_m: float
    shortest_path_m: float
    spl: float
    min_clearance_m: float
    frames: int
    trajectory: NDArray[np.float64]
    traj_t: NDArray[np.float64]
    commands: NDArray[np.float64]
    reference_xy: NDArray[np.float64]
    astar_xy: NDArray[np.float64]
    references: list[tuple[float, NDArray[np.float64]]]
    replans: int
    recoveries: int
    events: list[Event]
    notes: list[str]
    occupancy: OccupancyGrid
    recorded: list[RecordedFrame]
    plan_statuses: dict[str, int]
    plans: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]
    cycles: list[CycleRecord]
    local_plans: list[tuple[NDArray[np.float64], LocalPlan, ReferenceLine]] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    #: What a collision touched, by the referee's ground truth: "wall", or an obstacle's shape and
    #: index in the world file ("lamp #6"); None without a collision or when the simulator cannot say.
    collided_with: str | None = None
    #: Credible obstacle cells of the final costmap with no true surface within
    #: ``EpisodeConfig.false_obstacle_m`` (ground truth; for scoring only), and those of them within
    #: ``narrow_m`` of a true surface, where a false cell narrows a door or a gap; None when the
    #: simulator cannot say.
    false_cells: int | None = None
    false_cells_narrow: int | None = None

    @property
    def perception_ms(self) -> list[float]:
        return [c.perception_ms for c in self.cycles]

    @property
    def planning_ms(self) -> list[float]:
        return [c.total_ms for c in self.cycles]

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (DESIGN §7 ``navigate``): only finite numbers, None where undefined."""
        return {
            "success": self.success,
            "collision": self.collision,
            "timeout": self.timeout,
            "aborted": self.aborted,
            "failure_cause": self.failure_cause,
            "abort_reason": self.abort_reason,
            "time_s": round(self.time_s, 3),
            "path_length_m": round(self.path_length_m, 3),
            "shortest_path_m": _finite(self.shortest_path_m, 3),
            "spl": round(self.spl, 4),
            "min_clearance_m": _finite(self.min_clearance_m, 4),
            "frames": self.frames,
            "perception_ms": _stats(self.perception_ms),
            "planning_ms": _stats(self.planning_ms),
            "replans": self.replans,
            "recoveries": self.recoveries,
            "plan_statuses": self.plan_statuses,
            "events": [
                {"t": round(e.t, 2), "kind": e.kind, "cause": e.cause, "detail": e.detail}
                for e in self.events[:200]
            ],
            "notes": self.notes[:50],
            "faults": self.faults[:50],
            "collided_with": self.collided_with,
            "false_cells": self.false_cells,
            "false_cells_narrow": self.false_cells_narrow,
        }


class EpisodeRunner:
    """Runs one episode of ``perception`` in ``sim`` from the world's start to its goal."""

    def __init__(
        self,
        world: World,
        rig: RigConfig,
        perception: Perception,
        config: EpisodeConfig | None = None,
        seed: int = 0,
        faults: Any = None,
    ) -> None:
        self.world = world
        self.rig = rig
        self.perception = perception
        self.config = config if config is not None else EpisodeConfig()
        self.seed = int(seed)
        self._rng = np.random.default_rng(abs(self.seed))
        self.faults = faults
        self.goal = np.asarray(world.goal, dtype=float)
        start = np.asarray([world.start[0], world.start[1], world.start[2]], dtype=float)
        self.prior = PriorMap.from_world(world)
        # The stack stops once it *believes* itself well inside the success circle.
        stack_cfg = self.config.stack
        stack_cfg = replace(
            stack_cfg, goal_tolerance_m=0.5 * min(stack_cfg.goal_tolerance_m, self.config.goal_tolerance_m)
        )
        # Each sensor configures its obstacle layer (Nav2: per observation source), unless the caller
        # gave a costmap configuration of its own, which then wins.
        cm_cfg = stack_cfg.costmap
        if cm_cfg is None:
            cm_cfg = perception.costmap_config(CostmapConfig(robot_radius_m=rig.robot.radius_m))
            stack_cfg = replace(stack_cfg, costmap=cm_cfg)
        if stack_cfg.controller is None:  # likewise the controller's speed policy
            stack_cfg = replace(stack_cfg, controller=perception.controller_config(LQRConfig()))
        if stack_cfg.replanner is None:  # and the replanner's first tier
            stack_cfg = replace(stack_cfg, replanner=perception.replanner_config(CostmapPlannerConfig()))
        if stack_cfg.preferred_buffer_m is None and perception.preferred_buffer_m is not None:
            stack_cfg = replace(stack_cfg, preferred_buffer_m=float(perception.preferred_buffer_m))
        if stack_cfg.approach_guard_s is None and perception.approach_guard_s is not None:
            stack_cfg = replace(stack_cfg, approach_guard_s=float(perception.approach_guard_s))
        if stack_cfg.planner is None:  # and the local planner's buffer and QP solver
            base_lp = default_planner_config(stack_cfg, rig.robot.radius_m, cm_cfg.lethal_margin_m)
            stack_cfg = replace(stack_cfg, planner=perception.planner_config(base_lp))
        # and the first clear's keep level, unless the caller's recovery settings name one
        stack_cfg = replace(stack_cfg, recovery=perception.recovery_config(stack_cfg.recovery))
        self.stack = NavigationStack(self.prior, start, self.goal, rig, stack_cfg, world_source=world.source)

    # --- sensing through faults ---------------------------------------------------------------
    def _believed(self, true_pose: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        p = true_pose.copy()
        if self.faults is not None:
            p = np.asarray(self.faults.odometry_pose(p, t), dtype=float)
        noise = np.asarray(self.config.pose_noise, dtype=float)
        if noise.any():
            p = p + self._rng.normal(0.0, 1.0, 3) * noise
            p[2] = wrap_angle(p[2])
        return p

    def _observe(
        self, sim: SimulatorLike, belief: NDArray[np.float64], t: float, notes: list[str]
    ) -> Observation | None:
        source: Any = sim if self.faults is None else self.faults.wrap_sensors(sim, t)
        try:
            obs = self.perception.observe(source, belief)
        except Exception as exc:  # a perception failure must not end the episode
            notes.append(f"t={t:.1f}s: perception failed ({type(exc).__name__}: {exc}); frame skipped")
            return None
        if obs.note:
            notes.append(f"t={t:.1f}s: {obs.note}")
        if self.faults is not None:
            obs = self.faults.delay_observation(obs, t)
        return obs

    # --- the loop -----------------------------------------------------------------------------
    def run(self, sim: SimulatorLike, shortest_path_m: float | None = None) -> EpisodeResult:
        """Drive until success, collision, abort or the time limit."""
        cfg = self.config
        stack = self.stack
        cam_dt = 1.0 / self.rig.camera.rate_hz
        n_ctrl = max(1, round(cfg.control_hz * cam_dt))
        ctrl_dt = cam_dt / n_ctrl
        sim.reset()
        traj = [sim.pose().copy()]
        traj_t = [0.0]
        commands: list[tuple[float, float]] = []
        plans: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []
        notes: list[str] = []
        recorded: list[RecordedFrame] = []
        statuses: dict[str, int] = {}
        cycles: list[CycleRecord] = []
        local_plans: list[tuple[NDArray[np.float64], LocalPlan, ReferenceLine]] = []
        min_clear = math.inf
        collision = success = False
        collision_known = False
        collided_with: str | None = None
        frames = 0
        t = 0.0
        while t < cfg.max_time_s:
            pose_true = sim.pose().copy()
            if np.hypot(*(pose_true[:2] - self.goal)) <= cfg.goal_tolerance_m:
                success = True
                break
            belief = self._believed(pose_true, t)
            t_p = time.perf_counter()
            obs = self._observe(sim, belief, t, notes)
            perception_ms = obs.ms if obs is not None else 1e3 * (time.perf_counter() - t_p)
            frames += 1
            cmd, info = stack.step(obs, belief, t)
            plan = stack.plan if info.plan_ms > 0 else None
            plan_clear = None
            if plan is not None:
                statuses[plan.status] = statuses.get(plan.status, 0) + 1
                if plan.drivable and len(plan.xy):
                    plans.append((t, plan.xy.copy(), plan.theta.copy()))
                    plan_clear = float(np.min(stack.costmap.clearance(plan.xy)))
                if cfg.keep_plans:
                    local_plans.append((belief.copy(), plan, stack.reference))
            cycles.append(
                CycleRecord(
                    t=t,
                    pose=tuple(float(v) for v in pose_true),  # type: ignore[arg-type]
                    belief=tuple(float(v) for v in belief),  # type: ignore[arg-type]
                    perception_ms=float(perception_ms),
                    step=info,
                    plan_clearance_m=plan_clear,
                    note=obs.note if obs is not None else "no observation",
                )
            )
            if cfg.record_every and (frames - 1) % cfg.record_every == 0:
                rays = obs.rays if obs is not None else None
                recorded.append(
                    RecordedFrame(
                        t,
                        pose_true,
                        obs.rgb if obs is not None else None,
                        obs.mask if obs is not None else None,
                        rays.obstacle_xy if rays is not None else np.zeros((0, 2)),
                        plan.xy.copy() if plan is not None and len(plan.xy) else np.zeros((0, 2)),
                    )
                )
            if stack.state == "aborted":
                break
            for k in range(n_ctrl):
                if k > 0:
                    cmd = stack.control(self._believed(sim.pose(), t), t)
                v, w = cmd.v, cmd.w
                if self.faults is not None:
                    v, w = self.faults.command(v, w, t)
                collided = sim.step(v, w, ctrl_dt)
                t += ctrl_dt
                traj.append(sim.pose().copy())
                traj_t.append(t)
                commands.append((cmd.v, cmd.w))
                min_clear = min(min_clear, sim.clearance() - self.rig.robot.radius_m)
                if collided or sim.in_collision():
                    collision = True
                    p = sim.pose()
                    collision_known = bool(
                        stack.costmap.clearance(p[:2])[0] < stack.costmap.config.lethal_radius_m + 0.05
                    )
                    collided_with = self._what_was_hit(sim)
                    break
                if np.hypot(*(sim.pose()[:2] - self.goal)) <= cfg.goal_tolerance_m:
                    success = True
                    break
            if collision or success:
                break
        trajectory = np.asarray(traj)
        length = (
            float(np.sum(np.hypot(*np.diff(trajectory[:, :2], axis=0).T))) if len(trajectory) > 1 else 0.0
        )
        if shortest_path_m is None:
            shortest_path_m = self.shortest_path(sim)
        aborted = stack.state == "aborted" and not (success or collision)
        cause = None
        credible = self._credible_clearance(sim)  # once, for the failure cause and the false cells
        if not success:
            if collision:
                cause = "controller" if collision_known else "missed_obstacle"
            elif self._false_obstacles_in_way(sim, credible):
                cause = "false_obstacle"
            else:
                cause = "recovery_exhausted" if aborted else "planner"
        commands.append((0.0, 0.0))  # the last pose has no command after it
        false_cells, false_narrow = self._false_cells(credible)
        return EpisodeResult(
            success=success,
            collision=collision,
            timeout=not (success or collision or aborted),
            aborted=aborted,
            failure_cause=cause,
            abort_reason=stack.abort_reason if aborted else None,
            time_s=t,
            path_length_m=length,
            shortest_path_m=float(shortest_path_m),
            spl=spl(success, float(shortest_path_m), length),
            min_clearance_m=min_clear,
            frames=frames,
            trajectory=trajectory,
            traj_t=np.asarray(traj_t),
            commands=np.asarray(commands),
            reference_xy=stack.reference.xy,
            astar_xy=stack.astar_xy,
            references=stack.references,
            replans=stack.replans,
            recoveries=stack.recovery.total,
            events=list(stack.events),
            notes=notes,
            occupancy=stack.costmap.obstacles,
            recorded=recorded,
            plan_statuses=statuses,
            plans=plans,
            cycles=cycles,
            local_plans=local_plans,
            collided_with=collided_with,
            faults=list(self.faults.log_lines()) if self.faults is not None else [],
            false_cells=false_cells,
            false_cells_narrow=false_narrow,
        )

    def _what_was_hit(self, sim: SimulatorLike) -> str | None:
        """The referee's name for what the robot touched (ground truth; for the report only)."""
        nearest = getattr(sim, "nearest_obstacle", None)  # fakes in tests need not implement it
        if nearest is None:
            return None
        _, index = nearest()
        if index == -1:
            return "wall"
        if 0 <= index < len(self.world.obstacles):
            ob = self.world.obstacles[index]
            kind = f"mesh:{Path(ob.file).stem}" if ob.shape == "mesh" and ob.file else ob.shape
            return f"{kind} #{index}"
        return None

    def _credible_clearance(
        self, sim: SimulatorLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The final costmap's credible cell centres (N, 2) and their true clearances (m, ground truth);
        None when the simulator cannot say."""
        clearance = getattr(sim, "clearance_many", None)
        if clearance is None:
            return None
        pts = self.stack.costmap.credible_points()
        d = np.asarray(clearance(pts), dtype=float) if len(pts) else np.zeros(0)
        return pts, d

    def _false_cells(
        self, credible: tuple[NDArray[np.float64], NDArray[np.float64]] | None
    ) -> tuple[int | None, int | None]:
        """(false, narrow) counts of the credible cells: false when no true surface lies within
        ``false_obstacle_m``; narrow when one lies within ``narrow_m`` as well (inside a 1.2 m door
        every point does), where a false cell shuts a passage sooner than in the open."""
        if credible is None:
            return None, None
        _, d = credible
        false = d > self.config.false_obstacle_m
        return int(np.sum(false)), int(np.sum(false & (d <= self.config.narrow_m)))

    def _false_obstacles_in_way(
        self, sim: SimulatorLike, credible: tuple[NDArray[np.float64], NDArray[np.float64]] | None
    ) -> bool:
        """Did false obstacles block the robot? Credible cells with no true surface within
        ``false_obstacle_m`` are false; they are to blame when they lie within 1.5 m of the robot, or
        when the costmap has no route to the goal with them and has one without them (the
        counterfactual, on a copy of the costmap)."""
        import copy

        from floorline.planning.costmap_planner import NoRouteError, plan_on_costmap

        if credible is None:
            return False
        cm = self.stack.costmap
        pts, d = credible
        false_pts = pts[d > self.config.false_obstacle_m]
        if len(false_pts) == 0:
            return False
        robot = sim.pose()[:2]
        if bool(np.any(np.hypot(*(false_pts - robot).T) <= 1.5)):
            return True

        def has_route(costmap: Any) -> bool:
            try:
                plan_on_costmap(costmap, robot, self.goal)
            except NoRouteError:
                return False
            return True

        if has_route(cm):
            return False
        clean = copy.deepcopy(cm)
        r, c = clean.obstacles.cell_of(false_pts)
        clean.obstacles.logodds[r, c] = 0.0
        clean.update(None, robot)
        return has_route(clean)

    def shortest_path(self, sim: SimulatorLike) -> float:
        """Shortest collision-free path (m) in the true world (every obstacle present) to the success
        circle (see ``metrics``)."""
        return -self.config.goal_tolerance_m + shortest_path_length(
            lambda xy: sim.clearance_many(xy, include_hidden=True),
            self.world.bounds(),
            self.world.start[:2],
            self.goal,
            self.rig.robot.radius_m,
        )


# --- one episode from files -------------------------------------------------------------------------
def load_inputs(world: str | Path | World, rig_path: str | Path | None) -> tuple[World, RigConfig]:
    """The world (a path or a ``World``) and the rig (a path, or the default rig)."""
    rig = RigConfig.load(rig_path) if rig_path is not None else RigConfig()
    if isinstance(world, World):
        return world, rig
    p = Path(world)
    if not p.is_file():
        raise InputError("world file not found", path=p)
    return load_world(p, robot_radius=rig.robot.radius_m), rig


def run_world(
    world: World,
    rig: RigConfig,
    mode: str,
    *,
    model: str | None = "default",
    max_time_s: float = 120.0,
    seed: int = 0,
    pose_noise: tuple[float, float, float] = (0.0, 0.0, 0.0),
    record_every: int = 0,
    threads: int = 2,
    perception: Perception | None = None,
    faults: str | None = None,
    stack: StackConfig | None = None,
    keep_plans: bool = False,
    mirror: bool | None = None,
) -> EpisodeResult:
    """Run one episode of ``mode`` in ``world``; ``perception`` may be passed in to reuse a loaded model.
    ``faults``: a fault preset name or YAML file (issue 12), None for none. ``mirror``: the model mode's
    mirror averaging (None: ``perception.modes.MODEL_MIRROR``)."""
    from floorline.navigation.fault_hooks import FaultHooks
    from floorline.sim import Simulator

    hooks = FaultHooks.load(faults, seed) if faults else None
    config = EpisodeConfig(
        max_time_s=max_time_s, pose_noise=pose_noise, record_every=record_every, keep_plans=keep_plans,
        stack=stack if stack is not None else StackConfig(),
    )  # fmt: skip
    perception = perception or make_perception(mode, rig, model=model, threads=threads, mirror=mirror)
    runner = EpisodeRunner(world, rig, perception, config, seed=seed, faults=hooks)
    sim = Simulator(world, rig, seed=abs(int(seed)))
    try:
        return runner.run(sim)
    finally:
        sim.close()


def run_episode(
    world_path: str | Path | World,
    mode: str,
    *,
    model: str | None = "default",
    rig_path: str | Path | None = None,
    max_time_s: float = 120.0,
    seed: int = 0,
    pose_noise: tuple[float, float, float] = (0.0, 0.0, 0.0),
    record_every: int = 0,
    threads: int = 2,
    out_dir: str | Path | None = None,
    rerun_path: str | Path | None = None,
    progress: bool = True,
    faults: str | None = None,
    mirror: bool | None = None,
) -> tuple[dict[str, Any], dict[str, str]]:
    """Run and (with ``out_dir``) write the report; returns the summary JSON and the written paths."""
    world, rig = load_inputs(world_path, rig_path)
    if faults:  # a bad spec fails before the episode
        from floorline.navigation.faults import load_fault_spec

        load_fault_spec(faults)
    if rerun_path is not None:  # fail before the episode, not after it
        from floorline.io.recording import _import_rerun

        _import_rerun(Path(rerun_path))
    t0 = time.perf_counter()
    result = run_world(
        world, rig, mode, model=model, max_time_s=max_time_s, seed=seed, pose_noise=pose_noise,
        record_every=record_every, threads=threads, faults=faults, mirror=mirror,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    summary = result.summary()
    summary.update({"mode": mode, "world": world.name, "wall_s": round(wall, 2), "fault_spec": faults})
    paths: dict[str, str] = {}
    if out_dir is not None:
        from floorline.io.report import write_navigation_report

        paths = write_navigation_report(out_dir, world, rig, result, mode)
    if rerun_path is not None:
        from floorline.io.recording import record_episode

        record_episode(rerun_path, world, rig, result)
        paths["rerun"] = str(rerun_path)
    return summary, paths


def outcome_line(summary: dict[str, Any]) -> str:
    """One line for people: the outcome and the figures of a ``navigate`` summary."""
    if summary["success"]:
        outcome = "reached the goal"
    elif summary["collision"]:
        outcome = "COLLIDED"
    elif summary.get("aborted"):
        outcome = f"ABORTED ({summary.get('abort_reason')})"
    else:
        outcome = "ran out of time"
    if not summary["success"] and summary.get("failure_cause"):
        outcome += f" [cause: {summary['failure_cause']}]"
    shortest = summary["shortest_path_m"]
    clear = summary["min_clearance_m"]
    return (
        f"{summary['world']} [{summary['mode']}]: {outcome} after {summary['time_s']:.1f} s simulated, "
        f"path {summary['path_length_m']:.2f} m (shortest {shortest if shortest is None else f'{shortest:.2f}'} m), "
        f"SPL {summary['spl']:.2f}, min clearance {clear if clear is None else f'{clear:.2f}'} m, "
        f"replans {summary.get('replans', 0)}, recoveries {summary.get('recoveries', 0)}, "
        f"perception {summary['perception_ms']['median']} ms/frame, planning {summary['planning_ms']['median']} ms/cycle"
    )
