"""The navigation stack in a fake simulator (no MuJoCo): costmap, replanning, every recovery step."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from fake_sim import FakeSim, box_world

from floorline.errors import InputError
from floorline.navigation.behaviors import RecoveryConfig
from floorline.navigation.episode import EpisodeConfig, EpisodeRunner
from floorline.navigation.stack import StackConfig
from floorline.perception.modes import LidarPerception, Observation, Perception
from floorline.perception.obstacle_points import FrameObstacles
from floorline.rig import RigConfig

RIG = RigConfig()


class PhantomPerception(Perception):
    """Scripted perception: obstacle rays to a false wall across the room at ``x`` (nothing is
    there), for ``until_s`` seconds of calls (then it sees nothing at all)."""

    name = "phantom"

    def __init__(self, rig, x: float, y0: float, y1: float, until_s: float = math.inf, dt: float = 0.1):
        super().__init__(rig)
        self.pts = np.column_stack([np.full(121, x), np.linspace(y0, y1, 121)])
        self.until, self.dt, self.t = until_s, dt, 0.0

    def observe(self, source, pose):
        self.t += self.dt
        if self.t > self.until:
            return Observation(None)
        return Observation(hit_rays(pose, self.pts))


def hit_rays(pose, pts) -> FrameObstacles:
    """Obstacle rays from the robot at ``pose`` that end on the points ``pts`` (N, 2), 8 m range."""
    cam = np.asarray(pose[:2], dtype=float)
    d = np.hypot(*(pts - cam).T)
    return FrameObstacles(cam, pts, np.ones(len(d), bool), d, np.zeros(len(d)), np.arange(len(d)), 8.0)


def run(world, perception, sim, **kw):
    cfg = EpisodeConfig(**kw)
    return EpisodeRunner(world, RIG, perception, cfg).run(sim, shortest_path_m=1.0)


def test_lidar_drives_round_an_unknown_disc_on_the_costmap() -> None:
    w = box_world("corridor", 10, 4, [1, 2, 0], [9, 2])
    sim = FakeSim(w, RIG, discs=[(5.0, 2.0, 0.4)])
    res = run(w, LidarPerception(RIG), sim, max_time_s=60.0)
    assert res.success and not res.collision, res.summary()
    assert np.min(np.hypot(*(res.trajectory[:, :2] - [5.0, 2.0]).T)) > 0.4 + RIG.robot.radius_m
    # the costmap held the disc: its credible cells lie on the disc's rim
    pts = res.occupancy.cell_centers(*np.nonzero(res.occupancy.credible_mask()))
    assert len(pts) and np.all(sim.clearance_many(pts) < 0.1)
    assert res.false_cells == 0 and res.false_cells_narrow == 0  # the referee agrees: nothing false


def test_unreachable_goal_at_the_start_names_start_and_goal() -> None:
    w = box_world("split", 8, 4, [1, 2, 0], [7, 2], inner=[[4, 0, 4, 4]])
    with pytest.raises(InputError, match=r"start \(1\.0, 2\.0\).*goal \(7\.0, 2\.0\)"):
        EpisodeRunner(w, RIG, LidarPerception(RIG), EpisodeConfig())


def test_false_wall_runs_every_recovery_then_aborts_with_the_reason() -> None:
    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])
    sim = FakeSim(w, RIG)
    rec = RecoveryConfig(max_retries=5, wait_s=2.0)
    res = run(w, PhantomPerception(RIG, 4.0, 0.1, 3.9), sim, max_time_s=120.0,
              stack=StackConfig(recovery=rec))  # fmt: skip
    assert res.aborted and not res.success and not res.collision
    assert res.failure_cause == "false_obstacle"
    assert "recovery exhausted" in res.abort_reason
    # The referee's false-cell count: the phantom wall's cells at x ≈ 4, whose distance to the true
    # room (walls at y = 0 and y = 4, x = 0 and x = 8) is min(y, 4 − y); the narrow ones lie within
    # 0.6 m of the side walls, where the phantom meets them.
    pts = res.occupancy.cell_centers(*np.nonzero(res.occupancy.credible_mask()))
    phantom = pts[np.abs(pts[:, 0] - 4.0) < 0.2]
    side = np.minimum(phantom[:, 1], 4.0 - phantom[:, 1])
    assert res.false_cells >= 0.9 * len(phantom) > 0
    assert res.false_cells_narrow == pytest.approx(np.sum(side <= 0.6), abs=3)
    assert 0 < res.false_cells_narrow < res.false_cells
    steps = [e.detail.split(":")[0] for e in res.events if e.kind == "recovery"]
    assert steps[:5] == ["clear", "spin", "backup", "wait", "clear"], steps
    # Each timed behaviour did what it says, measured on the driven trajectory.
    t, tr = res.traj_t, res.trajectory
    done = {e.detail: e.t for e in res.events if e.kind == "recovery_done"}
    began = {e.detail.split(":")[0]: e.t for e in res.events if e.kind == "recovery"}
    spin = (t >= began["spin"]) & (t <= done["spin"])
    assert np.unwrap(tr[spin, 2])[-1] - np.unwrap(tr[spin, 2])[0] == pytest.approx(2 * math.pi, abs=0.1)
    back = (t >= began["backup"]) & (t <= done["backup"])
    p0, p1 = tr[back][0], tr[back][-1]
    assert -(p1[:2] - p0[:2]) @ [math.cos(p0[2]), math.sin(p0[2])] == pytest.approx(0.3, abs=0.02)
    wait = (t >= began["wait"]) & (t <= done["wait"])
    assert np.ptp(tr[wait, :2], axis=0).max() < 1e-9 and done["wait"] - began["wait"] >= 2.0 - 0.06
    assert res.recoveries == 5


def test_no_stall_longer_than_the_progress_window_without_a_recovery() -> None:
    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])
    res = run(w, PhantomPerception(RIG, 4.0, 0.1, 3.9), FakeSim(w, RIG), max_time_s=90.0)
    allowance = StackConfig().progress.time_allowance_s
    anchor_t, anchor_xy = 0.0, np.asarray(res.cycles[0].pose[:2])
    recovering = {round(e.t, 3) for e in res.events if e.kind in ("recovery", "abort")}
    for c in res.cycles:
        xy = np.asarray(c.pose[:2])
        if np.hypot(*(xy - anchor_xy)) >= 0.5 or c.state != "navigating" or round(c.t, 3) in recovering:
            anchor_t, anchor_xy = c.t, xy
        assert c.t - anchor_t <= allowance + 0.25, f"stood still from {anchor_t:.1f} s to {c.t:.1f} s"


def test_clear_forgets_a_transient_false_wall_and_the_robot_arrives() -> None:
    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])
    res = run(w, PhantomPerception(RIG, 4.0, 0.1, 3.9, until_s=1.5), FakeSim(w, RIG), max_time_s=60.0)
    assert res.success, res.summary()
    kinds = [(e.kind, e.detail.split(":")[0]) for e in res.events]
    assert ("recovery", "clear") in kinds
    assert any(k == "replan" for k, _ in kinds)


class ScriptedPerception(Perception):
    """Obstacle rays to scripted points (nothing is there): ``segments`` lists (t0, t1, points), each
    seen in every frame whose time lies in [t0, t1) (s)."""

    name = "scripted"

    def __init__(self, rig, segments, dt: float = 0.1):
        super().__init__(rig)
        self.segments, self.dt, self.t = segments, dt, 0.0

    def observe(self, source, pose):
        self.t += self.dt
        pts = [np.asarray(p, float) for t0, t1, p in self.segments if t0 <= self.t < t1]
        if not pts:
            return Observation(None)
        return Observation(hit_rays(pose, np.vstack(pts)))


@pytest.mark.parametrize("keep", [math.inf, 2.5])
def test_the_first_clear_may_keep_confirmed_cells(keep: float) -> None:
    # A post off the route, seen for the first 3 s (its cells saturate), then a false wall across
    # the room seen for 0.8 s (credible after 0.4 s, far from confirmed): the first clear forgets the wall,
    # and, with the keep level, only the wall.
    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])
    post = np.column_stack([np.full(5, 1.0), np.linspace(0.45, 0.6, 5)])
    wall = np.column_stack([np.full(121, 4.0), np.linspace(0.1, 3.9, 121)])
    perception = ScriptedPerception(RIG, [(0.0, 3.0, post), (3.0, 3.8, wall)])
    rec = RecoveryConfig(clear_keep_logodds=keep)
    res = run(w, perception, FakeSim(w, RIG), max_time_s=60.0, stack=StackConfig(recovery=rec))
    assert res.success, res.summary()
    clears = [e.detail for e in res.events if e.kind == "recovery" and e.detail.startswith("clear")]
    assert clears and ("kept" in clears[0]) == math.isfinite(keep)
    left = res.occupancy.cell_centers(*np.nonzero(res.occupancy.credible_mask()))
    near_post = (
        np.hypot(*(left[:, None, :] - post[None]).transpose(2, 0, 1)).min(1) < 0.1 if len(left) else []
    )
    assert (np.sum(near_post) > 0) == math.isfinite(keep)  # the post stays only with the keep level
    assert not np.any(np.abs(left[:, 0] - 4.0) < 0.1) if len(left) else True  # the wall is gone


def test_a_later_clear_in_the_same_streak_forgets_confirmed_cells_too() -> None:
    from floorline.navigation.behaviors import RecoverySequence

    seq = RecoverySequence(RecoveryConfig(max_retries=9))
    names = []
    for _ in range(9):
        names.append((seq.next_step(), seq.passes))
    assert names[0] == ("clear", 0) and names[4] == ("clear", 1) and names[8] == ("clear", 2)
    assert all(p == 0 for _, p in names[:4])


def test_the_stack_never_imports_the_simulator() -> None:
    code = (
        "import sys, floorline.navigation.stack, floorline.navigation.behaviors, floorline.mapping.costmap; "
        "assert 'mujoco' not in sys.modules and 'floorline.sim' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_faults_in_the_loop_reach_the_stack_and_nothing_crashes() -> None:
    from floorline.navigation.fault_hooks import FaultHooks

    w = box_world("corridor", 10, 4, [1, 2, 0], [9, 2])
    sim = FakeSim(w, RIG, discs=[(5.0, 2.0, 0.4)])
    hooks = FaultHooks.load("all", seed=3)
    runner = EpisodeRunner(w, RIG, LidarPerception(RIG), EpisodeConfig(max_time_s=60.0), seed=3, faults=hooks)
    res = runner.run(sim, shortest_path_m=8.0)
    assert res.success or res.failure_cause in ("planner", "controller", "missed_obstacle", "false_obstacle",
                                                "recovery_exhausted")  # fmt: skip
    # odometry drift: the believed pose left the true one somewhere, and the log counts the faults
    err = [np.hypot(c.pose[0] - c.belief[0], c.pose[1] - c.belief[1]) for c in res.cycles]
    assert max(err) > 1e-3
    assert res.faults and "lidar" in res.faults[0]
    # latency: some cycles planned on no fresh observation
    assert any(c.note == "no observation" for c in res.cycles)


def test_identity_fault_spec_changes_nothing() -> None:
    from floorline.navigation.fault_hooks import FaultHooks

    assert FaultHooks.load("none", seed=0) is None


def test_backup_may_leave_a_tight_spot_but_never_backs_into_a_wall() -> None:
    from floorline.mapping.prior_map import PriorMap
    from floorline.navigation.stack import NavigationStack

    w = box_world("room", 8, 4, [4, 2, 0], [7, 2])
    stack = NavigationStack(PriorMap.from_world(w), w.start, w.goal, RIG)
    radius = stack.costmap.config.robot_radius_m
    # the south wall's surface is at y = 0.05; at y = 0.2 the robot's centre is nearer than its radius
    xy = np.array([[4.0, 0.2]])
    assert float(stack.costmap.clearance(xy)[0]) < radius
    facing_wall = np.array([4.0, 0.2, -math.pi / 2])  # backing up goes north, away from it
    back_to_wall = np.array([4.0, 0.2, math.pi / 2])  # backing up goes into it
    assert stack._space_behind(facing_wall)
    assert not stack._space_behind(back_to_wall)
    # in the open the check is the robot radius all the way back
    assert stack._space_behind(np.array([4.0, 2.0, 0.0]))
    assert not stack._space_behind(np.array([0.5, 2.0, 0.0]))  # 0.3 m back would reach the west wall


def test_each_sensor_sets_its_speed_floor_unless_the_caller_does() -> None:
    from floorline.control import LQRConfig, SpeedLimits

    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])

    def floor(perception, **kw) -> float:
        runner = EpisodeRunner(w, RIG, perception, EpisodeConfig(**kw))
        return runner.stack.controller.config.limits.regulated_min_speed_mps

    assert floor(LidarPerception(RIG)) == LidarPerception.regulated_min_speed_mps > 0
    assert floor(PhantomPerception(RIG, 4.0, 0.1, 3.9)) == 0.0  # the base class: no floor
    mine = StackConfig(controller=LQRConfig(limits=SpeedLimits(regulated_min_speed_mps=0.05)))
    assert floor(LidarPerception(RIG), stack=mine) == 0.05


def test_each_sensor_sets_its_approach_guard_unless_the_caller_does() -> None:
    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])

    def guard(perception, **kw) -> float:
        return EpisodeRunner(w, RIG, perception, EpisodeConfig(**kw)).stack.config.approach_guard_s or 0.0

    assert guard(PhantomPerception(RIG, 4.0, 0.1, 3.9)) == 0.0  # the base class: off
    mine = LidarPerception(RIG)
    mine.approach_guard_s = 0.7
    assert guard(mine) == 0.7
    assert guard(mine, stack=StackConfig(approach_guard_s=0.0)) == 0.0  # the caller's wins


def test_inside_the_stop_distance_the_robot_drives_out_along_a_path_that_leads_away() -> None:
    from floorline.control.path import TrackPath
    from floorline.mapping.prior_map import PriorMap
    from floorline.navigation.stack import NavigationStack

    w = box_world("room", 8, 4, [4, 2, 0], [7, 2])
    stack = NavigationStack(PriorMap.from_world(w), w.start, w.goal, RIG)
    stop = stack.controller.config.limits.stop_clearance_m
    # the south wall's surface is at y = 0.05 (in 5 cm static cells): at y = 0.22 the robot is inside
    # the stop distance
    pose = np.array([4.0, 0.22, 0.0])
    assert float(stack.costmap.clearance(pose[None, :2])[0]) <= stop

    def command(heading: float):
        s = np.linspace(0.0, 2.0, 41)
        x, y = pose[0] + s * math.cos(heading), pose[1] + s * math.sin(heading)
        stack._track = TrackPath(x, y, np.full_like(s, heading), np.zeros_like(s), s)
        return stack.control(np.array([pose[0], pose[1], heading]), 0.0)

    assert command(math.radians(35)).v > 0  # away from the wall: the clearance ahead rules
    assert command(0.0).v == 0.0  # along it, no farther from it: the stop holds
    assert command(math.radians(-35)).v == 0.0  # towards it
    # outside the stop distance nothing changes: the robot's own clearance rules
    pose = np.array([4.0, 0.5, 0.0])
    assert command(0.0).v > 0


def test_deep_inside_the_stop_distance_the_robot_creeps_out_along_a_path_that_leads_away() -> None:
    # office-train-10520: a thin obstacle's padding grew round the robot after it came there. Even
    # 0.3 m along its way out the clearance is still inside the stop distance, so reading that stretch
    # (the round-9 rule) still gives 0 m/s; a path that leads away is now crept along.
    from floorline.control.path import TrackPath
    from floorline.mapping.prior_map import PriorMap
    from floorline.navigation.stack import NavigationStack

    w = box_world("room", 8, 4, [4, 2, 0], [7, 2])
    stack = NavigationStack(PriorMap.from_world(w), w.start, w.goal, RIG)
    stop = stack.controller.config.limits.stop_clearance_m
    pose = np.array([4.0, 0.12, 0.0])  # 7 cm from the south wall's surface cells

    def track(heading: float) -> TrackPath:
        s = np.linspace(0.0, 2.0, 41)
        x, y = pose[0] + s * math.cos(heading), pose[1] + s * math.sin(heading)
        return TrackPath(x, y, np.full_like(s, heading), np.zeros_like(s), s)

    def command(heading: float):
        stack._track = track(heading)
        return stack.control(np.array([pose[0], pose[1], heading]), 0.0)

    shallow = math.radians(15)
    ahead = track(shallow)
    near = ahead.s <= stack.config.escape_ahead_m
    assert float(np.max(stack.costmap.clearance(np.column_stack([ahead.x, ahead.y])[near]))) < stop
    v = command(shallow).v
    assert 0.0 < v <= stack.config.escape_speed_mps + 1e-12  # out, slowly
    assert command(0.0).v == 0.0  # along the wall: no farther from it, the stop holds
    assert command(-shallow).v == 0.0  # towards it
    assert not stack._leads_away(np.array([pose[0], pose[1], 0.0]), track(0.0))


def _wall_stack(guard_s: float):
    """A stack in an 8 m x 4 m room whose south wall's cell centres lie at y = 0.025 m (5 cm static
    cells), with the approach guard's horizon ``guard_s``."""
    from floorline.mapping.prior_map import PriorMap
    from floorline.navigation.stack import NavigationStack

    w = box_world("room", 8, 4, [4, 2, 0], [7, 2])
    return NavigationStack(
        PriorMap.from_world(w), w.start, w.goal, RIG, StackConfig(approach_guard_s=guard_s)
    )


def _straight_track(pose, heading: float):
    from floorline.control.path import TrackPath

    s = np.linspace(0.0, 2.0, 41)
    x, y = pose[0] + s * math.cos(heading), pose[1] + s * math.sin(heading)
    return TrackPath(x, y, np.full_like(s, heading), np.zeros_like(s), s)


def test_the_approach_guard_slows_a_robot_to_keep_its_meeting_with_the_lethal_radius_ahead() -> None:
    # Heading straight at the wall from y = 0.7 m: the arc meets the lethal radius where the centre
    # is r_lethal from the wall's cell centres, (0.7 − 0.025) − r_lethal along it; the guard's speed
    # covers that in its horizon (to the 1 cm the arc is sampled at).
    south = -math.pi / 2
    pose = np.array([4.0, 0.7, south])
    off, on = _wall_stack(0.0), _wall_stack(1.0)
    free = (0.7 - 0.025) - on.costmap.config.lethal_radius_m
    for stack in (off, on):
        stack._track = _straight_track(pose, south)
    v_off = off.control(pose, 0.0).v
    cmd = on.control(pose, 0.0)
    assert v_off > free / 1.0 + 0.02  # unguarded, the robot would reach the lethal radius within 1 s
    assert free - 0.011 <= cmd.v <= free + 1e-9
    assert cmd.w == pytest.approx(off.control(pose, 0.0).w)  # the yaw rate is kept
    # far from everything, or heading along the wall, the guard changes nothing
    for p, heading in (((4.0, 2.0), south), ((4.0, 0.6), 0.0)):
        q = np.array([p[0], p[1], heading])
        for stack in (off, on):
            stack._track = _straight_track(q, heading)
        v = on.control(q, 0.0).v
        assert v > 0 and v == pytest.approx(off.control(q, 0.0).v)


def _arc_clearance(stack, pose, v: float, w: float, horizon_s: float) -> float:
    """Least costmap clearance (m) along the unicycle's path under ``(v, w)`` for ``horizon_s``,
    integrated in 1 ms steps (a second computation, not the guard's closed form)."""
    x, y, yaw = (float(c) for c in pose)
    pts = []
    for _ in range(round(horizon_s / 1e-3)):
        x, y, yaw = x + v * math.cos(yaw) * 1e-3, y + v * math.sin(yaw) * 1e-3, yaw + w * 1e-3
        pts.append((x, y))
    return float(np.min(stack.costmap.clearance(np.asarray(pts))))


def test_the_approach_guard_stops_an_escape_creep_whose_own_arc_gets_closer() -> None:
    # office-train-12940 (round 30's reading): inside the stop distance the escape creep reads the
    # tracked path, which leads away, but the robot stood off that path, heading for the wall, and
    # crept into it. The guard reads the robot's own arc, which may get no closer (to 2 mm); the yaw
    # rate that turns the robot towards the path stays.
    pose = np.array([4.0, 0.21, math.radians(-15)])  # 0.185 m from the wall's cell centres
    off, on = _wall_stack(0.0), _wall_stack(0.5)
    now = float(on.costmap.clearance(pose[None, :2])[0])
    assert now < on.costmap.config.lethal_radius_m
    track = _straight_track(np.array([3.9, 0.22]), math.radians(5))  # leads away: the creep's cue
    for stack in (off, on):
        stack._track = track
    crept = off.control(pose, 0.0)
    assert crept.v == pytest.approx(off.config.escape_speed_mps)  # unguarded: the escape creep ...
    assert _arc_clearance(off, pose, crept.v, crept.w, 0.5) < now - 0.003  # ... towards the wall
    guarded = on.control(pose, 0.0)
    assert guarded.v < 0.25 * crept.v
    assert guarded.w == pytest.approx(crept.w) and guarded.w > 0  # turning away from the wall
    assert _arc_clearance(on, pose, guarded.v, guarded.w, 0.5) >= now - 0.0025
    # the same robot facing away from the wall creeps out unhindered
    away = np.array([4.0, 0.21, math.radians(35)])
    for stack in (off, on):
        stack._track = _straight_track(away, math.radians(35))
    v = on.control(away, 0.0).v
    assert v > 0 and v == pytest.approx(off.control(away, 0.0).v)


def test_when_only_the_padding_shuts_every_route_it_is_suspended_then_restored_further_on() -> None:
    # corridor-train-10510: the lidar sees four table legs as lone (thin) cells and pads each to a
    # disc, a guess of a base below the scan plane. Here one leg stands in the middle of a 1.3 m
    # corridor: padded, neither side fits the robot; plain, both do.
    from floorline.mapping.costmap import CostmapConfig
    from floorline.mapping.prior_map import PriorMap
    from floorline.navigation.stack import NO_ROUTE, NavigationStack

    w = box_world("corridor", 8, 1.3, [1.0, 0.65, 0.0], [7.0, 0.65])
    costmap = CostmapConfig(robot_radius_m=RIG.robot.radius_m, denoise_min_group=1, thin_pad_m=0.22,
                            thin_wall_m=0.10, thin_window_m=0.65)  # fmt: skip
    stack = NavigationStack(PriorMap.from_world(w), w.start, w.goal, RIG, StackConfig(costmap=costmap))
    cm = stack.costmap
    r, c = cm.obstacles.cell_of(np.array([[4.0, 0.65]]))
    cm.obstacles.logodds[r, c] = cm.obstacles.config.l_max
    pose = np.array([3.3, 0.65, 0.0])  # the leg within the clear step's keep radius
    cm.update(None, pose[:2])
    assert cm.padding_active
    assert not stack.replan(pose, 1.0, "test")  # padded: no route
    stack._start_recovery(pose, 1.0, NO_ROUTE)
    assert not cm.padding_active
    kinds = [(e.kind, e.detail) for e in stack.events]
    assert ("recovery", "thin padding suspended for 2 m") in kinds
    assert stack.replans == 1 and stack.state == "navigating"  # the replan after the clear step found one
    # the new reference passes the leg with the lethal radius, not the padded one
    leg = cm.obstacles.cell_centers(r, c)[0]
    d = np.hypot(*(stack.reference.xy - leg).T)
    # (the spline through the A* cells may cut a corner by a few cm)
    assert cm.config.lethal_radius_m - 0.03 <= d.min() < cm.config.lethal_radius_m + cm.config.thin_pad_m
    # restored once the robot is 2 m on, not before
    stack._restore_padding(np.array([5.0, 0.65, 0.0]), 5.0)
    assert not cm.padding_active
    stack._restore_padding(np.array([5.4, 0.65, 0.0]), 6.0)
    assert cm.padding_active
    assert stack.events[-1].kind == "padding_restored"


@pytest.mark.parametrize(
    "kw",
    [
        {"escape_speed_mps": -0.1},
        {"escape_speed_mps": math.nan},
        {"escape_ahead_m": math.inf},
        {"approach_guard_s": -0.5},
        {"approach_guard_s": math.nan},
    ],
)
def test_stack_config_refuses_a_bad_escape_setting(kw: dict) -> None:
    with pytest.raises(InputError, match=next(iter(kw))):
        StackConfig(**kw)


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan])
def test_recovery_config_refuses_a_bad_unpad_distance(bad: float) -> None:
    with pytest.raises(InputError, match="unpad_m"):
        RecoveryConfig(unpad_m=bad)


def _facing(yaw_deg: float, **stack_kw):
    """A lidar run in an empty 10 m × 4 m room along y = 2 from x = 2 to x = 9, starting at yaw_deg."""
    w = box_world("room", 10, 4, [2, 2, yaw_deg], [9, 2])
    return run(w, LidarPerception(RIG), FakeSim(w, RIG), max_time_s=40.0, stack=StackConfig(**stack_kw))


SHIM = {"rotate_engage_rad": math.pi / 4}  # Nav2's default; off by default here (StackConfig)


def test_a_robot_facing_away_turns_on_the_spot_before_it_sets_off() -> None:
    res = _facing(-120.0, **SHIM)
    assert res.success and not res.collision, res.summary()
    xy = np.array([c.pose[:2] for c in res.cycles])
    yaw = np.unwrap([c.pose[2] for c in res.cycles])
    turning = [c.behavior == "rotate_to_path" for c in res.cycles]
    n = turning.index(False)  # the shim's cycles come first
    assert n >= 5 and not any(turning[n:])
    # while it turns it stays where it is, and turns one way only, towards the path (+x: yaw 0)
    assert np.all(np.hypot(*(xy[: n + 1] - [2.0, 2.0]).T) < 1e-6)
    assert np.all(np.diff(yaw[: n + 1]) > 0)
    # it hands over within π/8 of the direction to the reference 0.5 m ahead, here the +x axis
    assert abs(yaw[n]) <= math.pi / 8 + 0.15  # one cycle's turn at most past the threshold
    # so it keeps to the reference line y = 2; without the shim it set off 45° off it, along the
    # local plan's first heading (the Frenet frame clips |l′| to 1), and strayed far from the line
    off = _facing(-120.0, rotate_engage_rad=math.pi)  # no shim (also the default)
    assert off.success
    stray = float(np.max(np.abs(res.trajectory[:, 1] - 2.0)))
    stray_off = float(np.max(np.abs(off.trajectory[:, 1] - 2.0)))
    assert stray < 0.3 < 1.0 < stray_off, (stray, stray_off)
    assert not any(c.behavior == "rotate_to_path" for c in off.cycles)


@pytest.mark.parametrize("yaw_deg", [150.0, -150.0, 135.0, -135.0])
def test_a_robot_facing_backwards_turns_the_short_way_without_chattering(yaw_deg: float) -> None:
    """Facing more than 90° from the reference, the robot's heading has no Frenet l′ (tan aliases it
    onto a forward one, and the plan started straight behind the robot, where the controller's turn
    direction was left to rounding: from 150° and -135° it turned back and forth). The plan starts
    turned towards the robot's side instead, so the robot turns the short way, one way only, and
    sets off (default stack, no shim). The reference leaves the start some 13° off +x, so nearer
    ±180° the short way is the reference's to choose, and those angles are not asked about."""
    res = _facing(yaw_deg)
    assert res.success and not res.collision, res.summary()
    yaw = np.unwrap([c.pose[2] for c in res.cycles])
    err = np.abs(yaw)  # the reference runs along +x (yaw 0)
    n = int(np.argmax(err < math.pi / 2))  # the first cycle within 90° of it
    assert 0 < n
    turn = np.diff(yaw[: n + 1])
    # the short way (towards yaw 0 through the smaller angle) and never back
    assert np.all(np.sign(turn[np.abs(turn) > 1e-9]) == -np.sign(yaw_deg)), turn
    # 7 m at 0.5 m/s and one turn (a bound, not the discriminator: the reversals above are)
    assert res.time_s < 25.0


def test_a_robot_roughly_facing_the_path_sets_off_at_once() -> None:
    res = _facing(30.0, **SHIM)
    assert res.success
    assert not any(c.behavior == "rotate_to_path" for c in res.cycles)
    assert float(np.hypot(*(res.cycles[3].pose[:2] - np.array([2.0, 2.0])))) > 0.02  # moving by 0.3 s


@pytest.mark.parametrize(
    "kw",
    [{"rotate_engage_rad": 0.0}, {"rotate_sample_m": math.nan}, {"rotate_disengage_rad": math.inf},
     {"rotate_engage_rad": 0.2, "rotate_disengage_rad": 0.3}],
)  # fmt: skip
def test_stack_config_refuses_a_bad_rotation_shim(kw: dict) -> None:
    with pytest.raises(InputError, match="rotate_"):
        StackConfig(**kw)


def test_recovery_config_refuses_a_nan_keep_level() -> None:
    with pytest.raises(InputError, match="clear_keep_logodds"):
        RecoveryConfig(clear_keep_logodds=math.nan)
    assert RecoveryConfig(clear_keep_logodds=math.inf).clear_keep_logodds == math.inf


def test_each_sensor_sets_its_first_clear_keep_level_unless_the_caller_does() -> None:
    from floorline.perception.modes import OraclePerception

    w = box_world("room", 8, 4, [1, 2, 0], [7, 2])

    def keep(perception, **kw):
        runner = EpisodeRunner(w, RIG, perception, EpisodeConfig(**kw))
        return runner.stack.config.recovery.clear_keep_logodds

    assert keep(LidarPerception(RIG)) == LidarPerception.clear_keep_logodds == 2.5
    assert keep(OraclePerception(RIG)) == OraclePerception.clear_keep_logodds == 2.5
    assert keep(PhantomPerception(RIG, 4.0, 0.1, 3.9)) is None  # the base class: Nav2's clear
    mine = StackConfig(recovery=RecoveryConfig(clear_keep_logodds=math.inf))
    assert keep(LidarPerception(RIG), stack=mine) == math.inf
