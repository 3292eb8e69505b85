"""The closed loop (DESIGN §5.6): perception → occupancy → local plan → control → simulator.

Rates: perception and a planning cycle at the camera rate (``rig.camera.rate_hz``), control at
``control_hz`` in between. The robot's pose comes from the simulator, optionally with Gaussian noise
(``pose_noise``), as a localisation module would deliver it; ground truth is read for the outcome only
(collision, clearance, success) and by the ``oracle`` perception.

The global reference is A* on the 1 m prior map (walls only), mean-filtered and splined. When the
local planner reports the way blocked for ``replan_after_blocked`` consecutive cycles, the prior map
plus the credible obstacles is re-planned (as Nav2 users expect), and the robot takes the other way.
The loop never crashes on perception: dropped or black frames, all-inf scans and infeasible plans are
recorded as events and the robot keeps the previous plan or stops.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from floorline.control.lqr import LQRController
from floorline.control.path import TrackPath
from floorline.geometry.transforms import wrap_angle
from floorline.mapping.occupancy import OccupancyConfig, OccupancyGrid
from floorline.mapping.prior_map import PriorMap
from floorline.navigation.errors import NavigationError
from floorline.navigation.metrics import shortest_path_length, spl
from floorline.navigation.perception import Observation, Perception
from floorline.planning.errors import PlanningError
from floorline.planning.global_path import plan_global
from floorline.planning.local_planner import LocalPlan, LocalPlanner, LocalPlannerConfig
from floorline.planning.reference_line import ReferenceLine
from floorline.rig import RigConfig
from floorline.worlds.schema import World


@dataclass(frozen=True)
class NavigatorConfig:
    """Loop settings.

    Attributes:
        max_time_s: episode time limit (s of simulated time).
        control_hz: control rate (Hz); perception and planning run at the camera rate.
        goal_tolerance_m: success radius around the goal (m).
        pose_noise: 1-σ noise of the believed pose (m, m, rad).
        replan_after_blocked: consecutive blocked cycles that trigger a global replan.
        turn_in_place_rad: without a drivable plan the robot turns on the spot towards the reference;
            only cycles with a smaller heading error than this count as blocked.
        local_window_m: credible obstacles farther than this from the robot are not given to the planner.
        prior_walls_in_planner: give the prior map's wall points to the local planner too (the floor
            plan is known; perception then only has to find what the plan lacks).
        record_every: keep every k-th camera frame for the report (0: none).
        planner_buffer_m: clearance the lateral bounds keep beyond the robot radius (m). 0.2 rather
            than the planner's 0.1: camera obstacle points are floor junctions, and an object that
            overhangs its contact with the floor (a ball, a rock, a lamp's base) reaches closer than
            its junction; measured on six oracle failures of the benchmark, 0.2 m turned four into
            successes. A 0.9 m door still leaves 0.1 m.
        keep_plans: keep every cycle's LocalPlan (with the pose and the obstacle points the planner got).
    """

    max_time_s: float = 120.0
    control_hz: float = 20.0
    goal_tolerance_m: float = 0.3
    pose_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    replan_after_blocked: int = 4
    turn_in_place_rad: float = 0.6
    local_window_m: float = 6.0
    prior_walls_in_planner: bool = True
    record_every: int = 0
    keep_plans: bool = False
    planner_buffer_m: float = 0.2
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    planner: LocalPlannerConfig | None = None


@dataclass
class RecordedFrame:
    """A camera frame kept for the report."""

    t: float
    pose: NDArray[np.float64]
    rgb: NDArray[np.uint8] | None
    mask: NDArray[np.uint8] | None
    obstacle_xy: NDArray[np.float64]
    plan_xy: NDArray[np.float64]


@dataclass
class EpisodeResult:
    """Outcome and measurements of one episode (field names follow DESIGN §7's ``navigate`` JSON)."""

    success: bool
    collision: bool
    timeout: bool
    time_s: float
    path_length_m: float
    shortest_path_m: float
    spl: float
    min_clearance_m: float
    frames: int
    perception_ms: list[float]
    planning_ms: list[float]
    trajectory: NDArray[np.float64]
    reference_xy: NDArray[np.float64]
    astar_xy: NDArray[np.float64]
    replans: int
    events: list[str]
    occupancy: OccupancyGrid
    recorded: list[RecordedFrame]
    plan_statuses: dict[str, int]
    traj_t: NDArray[np.float64]
    commands: NDArray[np.float64]
    plans: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]
    cycles: list[dict[str, Any]] = field(default_factory=list)
    local_plans: list[tuple[NDArray[np.float64], LocalPlan, NDArray[np.float64] | None]] = field(
        default_factory=list
    )

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (DESIGN §7 ``navigate``)."""

        def stats(v: list[float]) -> dict[str, float | None]:
            if not v:
                return {"median": None, "p95": None}
            a = np.asarray(v)
            return {"median": round(float(np.median(a)), 3), "p95": round(float(np.percentile(a, 95)), 3)}

        return {
            "success": self.success,
            "collision": self.collision,
            "timeout": self.timeout,
            "time_s": round(self.time_s, 3),
            "path_length_m": round(self.path_length_m, 3),
            "shortest_path_m": round(self.shortest_path_m, 3),
            "spl": round(self.spl, 4),
            "min_clearance_m": round(self.min_clearance_m, 4),
            "frames": self.frames,
            "perception_ms": stats(self.perception_ms),
            "planning_ms": stats(self.planning_ms),
            "replans": self.replans,
            "plan_statuses": self.plan_statuses,
            "events": self.events[:50],
        }


class Navigator:
    """Runs one episode of ``perception`` in ``sim`` from the world's start to its goal."""

    def __init__(
        self,
        world: World,
        rig: RigConfig,
        perception: Perception,
        config: NavigatorConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.rig = rig
        self.perception = perception
        self.config = config or NavigatorConfig()
        self._rng = np.random.default_rng(seed)
        self.prior = PriorMap.from_world(world)
        self.grid = self.prior.planning_grid(resolution=1.0, inflate_m=rig.robot.radius_m)
        self.goal = np.asarray(world.goal, dtype=float)
        self.occupancy = OccupancyGrid.from_bounds(_padded_bounds(world), self.config.occupancy)
        self._wall_points = wall_boundary_points(self.prior)
        self.controller = LQRController()
        self.replans = 0
        self._speed = 0.0
        self._set_reference(self.grid, np.asarray(world.start[:2], dtype=float))

    # --- global reference -------------------------------------------------------------------------
    def _set_reference(self, grid: Any, start_xy: NDArray[np.float64]) -> None:
        try:
            gp = plan_global(grid, start_xy, self.goal)
        except PlanningError as exc:
            raise NavigationError(f"no global path: {exc}") from exc
        self.astar_xy = gp.astar_xy
        self.reference = ReferenceLine.from_waypoints(gp.smoothed_xy)
        cfg = self.config.planner or LocalPlannerConfig(
            radius=self.rig.robot.radius_m, buffer=self.config.planner_buffer_m
        )
        self.planner = LocalPlanner(self.reference, cfg)

    def _replan(self, pose: NDArray[np.float64], obstacles: NDArray[np.float64]) -> bool:
        """Global replan on the prior map plus credible obstacles; False if none exists (keep the old one)."""
        grid = self.prior.add_obstacles(obstacles, radius_m=0.05).planning_grid(
            resolution=1.0, inflate_m=self.rig.robot.radius_m
        )
        try:
            self._set_reference(grid, pose[:2])
        except NavigationError:
            return False
        self.replans += 1
        return True

    # --- the loop ---------------------------------------------------------------------------------
    def believed_pose(self, true_pose: NDArray[np.float64]) -> NDArray[np.float64]:
        noise = np.asarray(self.config.pose_noise, dtype=float)
        if not noise.any():
            return true_pose.copy()
        p = true_pose + self._rng.normal(0.0, 1.0, 3) * noise
        p[2] = wrap_angle(p[2])
        return p

    def planner_obstacles(self, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        """Credible obstacle points (and the prior map's walls) near the robot, (N, 2) map frame."""
        pts = self.occupancy.credible_points()
        if self.config.prior_walls_in_planner and len(self._wall_points):
            pts = np.vstack([pts, self._wall_points]) if len(pts) else self._wall_points
        if len(pts) == 0:
            return pts.reshape(0, 2)
        near = np.hypot(pts[:, 0] - pose[0], pts[:, 1] - pose[1]) <= self.config.local_window_m
        return pts[near]

    def run(self, sim: Any, shortest_path_m: float | None = None) -> EpisodeResult:
        """Drive until success, collision or the time limit. ``sim`` follows ``floorline.sim.Simulator``."""
        cfg = self.config
        cam_dt = 1.0 / self.rig.camera.rate_hz
        n_ctrl = max(1, round(cfg.control_hz * cam_dt))
        ctrl_dt = cam_dt / n_ctrl
        sim.reset()
        traj = [sim.pose().copy()]
        traj_t = [0.0]
        commands: list[tuple[float, float]] = []
        plans: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []
        events: list[str] = []
        perception_ms: list[float] = []
        planning_ms: list[float] = []
        recorded: list[RecordedFrame] = []
        statuses: dict[str, int] = {}
        min_clear = math.inf
        collision = success = False
        frames = 0
        plan: LocalPlan | None = None
        stuck = 0
        cycles: list[dict[str, Any]] = []
        local_plans: list[tuple[NDArray[np.float64], LocalPlan, NDArray[np.float64] | None]] = []
        t = 0.0
        while t < cfg.max_time_s:
            pose_true = sim.pose().copy()
            if np.hypot(*(pose_true[:2] - self.goal)) <= cfg.goal_tolerance_m:
                success = True
                break
            pose = self.believed_pose(pose_true)
            obs = self._perceive(sim, pose, events, t)
            frames += 1
            t_occ = time.perf_counter()
            if obs.rays is not None:
                self.occupancy.update(obs.rays)
            occupancy_ms = (time.perf_counter() - t_occ) * 1e3
            perception_ms.append(obs.ms)
            t0 = time.perf_counter()
            obstacles = self.planner_obstacles(pose)
            plan = self.planner.plan(pose, obstacles, v=self._speed)
            statuses[plan.status] = statuses.get(plan.status, 0) + 1
            heading_err = self._reference_heading_error(pose)
            # Stuck: no drivable plan although the robot faces along the reference (a robot facing
            # away first turns on the spot; that is no blockage).
            if plan.status in ("blocked", "stop") and abs(heading_err) < cfg.turn_in_place_rad:
                stuck += 1
            else:
                stuck = 0
            if stuck >= cfg.replan_after_blocked:
                stuck = 0
                credible = self.occupancy.credible_points()
                if self._replan(pose, credible):
                    events.append(
                        f"t={t:.1f}s: way blocked for {cfg.replan_after_blocked} cycles, global replan #{self.replans}"
                    )
                    plan = self.planner.plan(pose, self.planner_obstacles(pose), v=0.0)
                    heading_err = self._reference_heading_error(pose)
                else:
                    events.append(f"t={t:.1f}s: way blocked and no other route on the prior map")
            planning_ms.append((time.perf_counter() - t0) * 1e3)
            if plan is not None and len(plan.xy):
                plans.append((t, plan.xy.copy(), plan.theta.copy()))
            cycles.append(
                {
                    "t": t,
                    "status": plan.status,
                    "occupancy": occupancy_ms,
                    **{k: plan.timings.get(k, float("nan")) for k in ("rough_path", "bounds", "qp", "total")},
                    "qp_iterations": plan.qp_iterations,
                }
            )
            if cfg.keep_plans:
                local_plans.append((pose.copy(), plan, obstacles))
            if cfg.record_every and (frames - 1) % cfg.record_every == 0:
                recorded.append(
                    RecordedFrame(
                        t,
                        pose_true,
                        obs.rgb,
                        obs.mask,
                        obs.rays.obstacle_xy if obs.rays is not None else np.zeros((0, 2)),
                        plan.xy.copy() if plan is not None and len(plan.xy) else np.zeros((0, 2)),
                    )
                )
            track = self._track_path(plan)
            for _ in range(n_ctrl):
                p = sim.pose()
                if track is None:
                    # No plan to follow: stand, and turn towards the reference (a disc robot turns
                    # on the spot without touching anything).
                    v = 0.0
                    w = float(
                        np.clip(
                            -1.5 * heading_err,
                            -self.rig.robot.max_yaw_rate_rps,
                            self.rig.robot.max_yaw_rate_rps,
                        )
                    )
                    if abs(heading_err) < 0.05:
                        w = 0.0
                else:
                    belief = self.believed_pose(p)
                    dist_goal = float(np.hypot(*(belief[:2] - self.goal)))
                    # Clearance as the robot knows it (its map and the floor plan), never the simulator's.
                    known = obstacles
                    clear = float(np.min(np.hypot(*(known - belief[:2]).T))) if len(known) else math.inf
                    v, w = self.controller.command(belief, track, clearance_m=clear, dist_to_goal_m=dist_goal)
                self._speed = v
                collided = sim.step(v, w, ctrl_dt)
                t += ctrl_dt
                traj.append(sim.pose().copy())
                traj_t.append(t)
                commands.append((v, w))
                min_clear = min(min_clear, sim.clearance() - self.rig.robot.radius_m)
                if collided or sim.in_collision():
                    collision = True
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
        shortest = float(shortest_path_m)
        commands.append((0.0, 0.0))  # the last pose has no command after it
        return EpisodeResult(
            success=success,
            collision=collision,
            timeout=not (success or collision),
            time_s=t,
            path_length_m=length,
            shortest_path_m=shortest,
            spl=spl(success, shortest, length),
            min_clearance_m=min_clear,
            frames=frames,
            perception_ms=perception_ms,
            planning_ms=planning_ms,
            trajectory=trajectory,
            reference_xy=self.reference.xy,
            astar_xy=self.astar_xy,
            replans=self.replans,
            events=events,
            occupancy=self.occupancy,
            recorded=recorded,
            plan_statuses=statuses,
            traj_t=np.asarray(traj_t),
            commands=np.asarray(commands),
            plans=plans,
            cycles=cycles,
            local_plans=local_plans,
        )

    def shortest_path(self, sim: Any) -> float:
        """Shortest collision-free path (m) in the true world, every obstacle present (see ``metrics``),
        to the success circle: the path to the goal less ``goal_tolerance_m`` (exact for a final approach
        in a straight line, the usual case), so that a robot stopping on the circle is not scored as
        shorter than optimal."""
        return -self.config.goal_tolerance_m + shortest_path_length(
            lambda xy: sim.clearance_many(xy, include_hidden=True),
            self.world.bounds(),
            self.world.start[:2],
            self.goal,
            self.rig.robot.radius_m,
        )

    def _perceive(self, sim: Any, pose: NDArray[np.float64], events: list[str], t: float) -> Observation:
        try:
            obs = self.perception.observe(sim, pose)
        except Exception as exc:  # a perception failure must not end the episode
            events.append(f"t={t:.1f}s: perception failed ({type(exc).__name__}: {exc}); frame skipped")
            return Observation(None, note="perception failed")
        if obs.note:
            events.append(f"t={t:.1f}s: {obs.note}")
        return obs

    def _reference_heading_error(self, pose: NDArray[np.float64]) -> float:
        """Robot yaw minus the reference line's heading at the robot's station (rad, wrapped)."""
        from floorline.planning.frenet import cartesian_to_frenet

        s, _ = cartesian_to_frenet(self.reference, np.asarray(pose[:2], dtype=float).reshape(1, 2))
        _, _, theta, _ = self.reference.interpolate(float(np.clip(s[0], 0.0, self.reference.length)))
        return float(wrap_angle(pose[2] - float(theta)))

    def _track_path(self, plan: LocalPlan | None) -> TrackPath | None:
        if plan is None or plan.status == "stop" or len(plan.xy) < 2:
            return None
        xy = np.asarray(plan.xy, dtype=float)
        step = np.hypot(*np.diff(xy, axis=0).T)
        keep = np.concatenate([[True], step > 1e-6])
        if keep.sum() < 2:
            return None
        s = np.concatenate([[0.0], np.cumsum(step[keep[1:]])])
        return TrackPath(xy[keep, 0], xy[keep, 1], np.unwrap(plan.theta[keep]), plan.kappa[keep], s)


def wall_boundary_points(prior: PriorMap, stride: int = 2) -> NDArray[np.float64]:
    """(N, 2) centres of the prior map's wall cells that touch free space (every ``stride``-th), map frame.

    The local planner gets these besides the perceived obstacles: the floor plan is known, so the
    camera only has to find what the plan lacks.
    """
    from scipy import ndimage

    fine = prior.fine_grid()
    blocked = fine.blocked
    edge = blocked & ~ndimage.binary_erosion(blocked, border_value=1)
    rows, cols = np.nonzero(edge)
    keep = ((rows + cols) % stride) == 0
    return fine.cell_centers(rows[keep], cols[keep])


def _padded_bounds(world: World, pad_m: float = 1.0) -> tuple[float, float, float, float]:
    xmin, ymin, xmax, ymax = world.bounds()
    return (xmin - pad_m, ymin - pad_m, xmax + pad_m, ymax + pad_m)
