"""Closed-loop episodes in small worlds (simulator in the loop)."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.navigation.episode import EpisodeConfig, EpisodeRunner, load_inputs, run_world
from floorline.perception.modes import LidarPerception, OraclePerception
from floorline.sim import Simulator


@pytest.mark.parametrize("mode", ["oracle", "lidar"])
def test_reaches_goal_around_an_unseen_obstacle(room_box, mode) -> None:
    world, rig = load_inputs(room_box, None)
    result = run_world(world, rig, mode, max_time_s=40.0)
    assert result.success, result.summary()
    assert not result.collision
    assert result.min_clearance_m > 0.0
    # The box sits on the straight line from start to goal: the robot must have swerved around it.
    box_xy = np.array(world.obstacles[0].pose[:2])
    d = np.hypot(*(result.trajectory[:, :2] - box_xy).T)
    assert d.min() > 0.25 + rig.robot.radius_m - 0.02  # box half-diagonal is 0.354; its side 0.25
    assert result.shortest_path_m <= result.path_length_m + 1e-6 or result.spl <= 1.0
    assert 0.0 < result.spl <= 1.0


def test_blind_robot_cannot_avoid_what_the_plan_lacks(room_box) -> None:
    world, rig = load_inputs(room_box, None)
    result = run_world(world, rig, "blind", max_time_s=40.0)
    assert result.collision and not result.success
    # the referee names what was hit: the box on the straight line (obstacle 0), in the JSON too
    assert result.collided_with == f"{world.obstacles[0].shape} #0"
    assert result.summary()["collided_with"] == result.collided_with


def test_blocked_route_triggers_global_replan_and_the_other_way(two_routes) -> None:
    world, rig = load_inputs(two_routes, None)
    sim = Simulator(world, rig, seed=0)
    try:
        nav = EpisodeRunner(world, rig, LidarPerception(rig), EpisodeConfig(max_time_s=90.0))
        first = nav.stack.reference.xy.copy()
        assert first[:, 1].max() < 2.8  # A* on the prior map takes the short, lower way
        result = nav.run(sim)
    finally:
        sim.close()
    assert result.replans >= 1, result.summary()
    assert any(e.kind == "replan" for e in result.events)
    assert result.success and not result.collision, result.summary()
    assert result.trajectory[:, 1].max() > 4.8  # it went round the block by the upper corridor


class FlakySensors:
    """Wraps the simulator: some frames are dropped or black, some scans all-inf."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.calls = 0

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def render(self, floor: bool = True):
        self.calls += 1
        frame = self.sim.render(floor=floor)
        if self.calls % 7 == 3:
            return None
        if self.calls % 7 == 5:
            return type(frame)(rgb=np.zeros_like(frame.rgb), floor=None)
        return frame

    def scan(self):
        self.calls += 1
        r = self.sim.scan()
        return np.full_like(r, np.inf) if self.calls % 5 == 0 else r


def test_survives_dropped_and_black_frames_and_empty_scans(room_box) -> None:
    from floorline.perception.modes import SegmenterPerception

    world, rig = load_inputs(room_box, None)

    class GroundTruthSegmenter:
        """Stands in for a network: the mask from the frame itself (black frames are caught before)."""

        def __init__(self) -> None:
            self.sim = None

        def predict(self, rgb):
            from floorline.labeling.ground_truth import ground_truth_mask

            return ground_truth_mask(self.sim.render().floor)

    seg = GroundTruthSegmenter()
    sim = Simulator(world, rig, seed=0)
    seg.sim = sim
    try:
        flaky = FlakySensors(sim)
        nav = EpisodeRunner(
            world, rig, SegmenterPerception(rig, seg, name="model"), EpisodeConfig(max_time_s=40.0)
        )
        result = nav.run(flaky)
        events = " ".join(result.notes)
        assert "dropped frame" in events and "black or uniform frame" in events
        assert result.success and not result.collision, result.summary()

        flaky2 = FlakySensors(sim)
        nav2 = EpisodeRunner(world, rig, LidarPerception(rig), EpisodeConfig(max_time_s=40.0))
        result2 = nav2.run(flaky2)
        assert "all-inf scan" in " ".join(result2.notes)
        assert result2.success and not result2.collision, result2.summary()
    finally:
        sim.close()


def test_oracle_reads_only_the_simulator_mask(room_box) -> None:
    world, rig = load_inputs(room_box, None)
    sim = Simulator(world, rig, seed=0)
    try:
        obs = OraclePerception(rig).observe(sim, sim.pose())
    finally:
        sim.close()
    assert obs.mask is not None and set(np.unique(obs.mask)) <= {0, 1}
    # the box is straight ahead: the central columns end on obstacle points about 1.9 m away
    centre = obs.rays.is_obstacle[len(obs.rays.is_obstacle) // 2 - 3 : len(obs.rays.is_obstacle) // 2 + 3]
    assert centre.all()
    d = obs.rays.dist[len(obs.rays.dist) // 2]
    cam_x = world.start[0] + rig.camera.forward_m
    assert abs(d - (3.0 - 0.25 - cam_x)) < 0.05


def test_bundled_model_perception_reports_confidence_weights(room_box) -> None:
    """The real bundled network on a rendered frame: its per-ray confidence weights reach the map."""
    from floorline.perception.modes import make_perception

    world, rig = load_inputs(room_box, None)
    perception = make_perception("model", rig, model="default", threads=1)
    sim = Simulator(world, rig, seed=0)
    try:
        obs = perception.observe(sim, sim.pose())
    finally:
        sim.close()
    assert obs.rays is not None and obs.weights is not None
    assert obs.weights.shape == obs.rays.dist.shape
    assert np.all((obs.weights >= 0) & (obs.weights <= 1))
    assert np.all(obs.weights[~obs.rays.is_obstacle] == 1.0)  # clearing is never slowed
    assert obs.rays.is_obstacle.any()  # the far wall (and the box) are seen
    assert np.median(obs.weights[obs.rays.is_obstacle]) > 0.8  # ... and the network is sure of them


def test_bundled_model_mirror_averaging_on_a_rendered_frame(room_box) -> None:
    """The model mode's mirror averaging with the real bundled network: the mode's default is
    ``MODEL_MIRROR``, a caller's choice wins, and on a rendered frame the averaged mask is exactly
    mirror-equivariant while a single pass is not required to be."""
    from floorline.perception import modes
    from floorline.perception.modes import make_perception

    world, rig = load_inputs(room_box, None)
    assert make_perception("model", rig, threads=1).segmenter.mirror is modes.MODEL_MIRROR
    single = make_perception("model", rig, threads=1, mirror=False).segmenter
    averaged = make_perception("model", rig, threads=1, mirror=True).segmenter
    assert averaged.mirror and not single.mirror
    sim = Simulator(world, rig, seed=0)
    try:
        rgb = sim.render(floor=False).rgb
    finally:
        sim.close()
    mask, prob = averaged.predict_with_confidence(rgb)
    flipped_mask, flipped_prob = averaged.predict_with_confidence(np.ascontiguousarray(rgb[:, ::-1]))
    np.testing.assert_array_equal(flipped_mask[:, ::-1], mask)
    np.testing.assert_array_equal(flipped_prob[:, ::-1], prob)
    one = single.predict(rgb)
    assert 0.3 < mask.mean() < 0.95 and np.mean(mask != one) < 0.05  # the floor, and close to one pass


def test_each_sensor_sets_its_replanner_tier_and_a_callers_replanner_wins() -> None:
    """The camera segmenters route with one tier, the lidar and the oracle with two (round 16's
    train sweep) and the route check (round 23's); the episode runner hands each sensor's to the
    stack unless the caller gave one."""
    from dataclasses import replace

    from floorline.navigation.episode import EpisodeConfig, EpisodeRunner
    from floorline.navigation.stack import StackConfig
    from floorline.perception.modes import make_perception
    from floorline.planning.costmap_planner import CostmapPlannerConfig
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig, base = RigConfig(), CostmapPlannerConfig()
    assert make_perception("classic", rig).replanner_config(base).route_margin_cells == 0.0
    assert make_perception("blind", rig).replanner_config(base) == base
    for mode in ("lidar", "oracle"):  # two tiers, and the route check of round 23
        assert make_perception(mode, rig).replanner_config(base) == replace(base, check_route=True)
    assert make_perception("classic", rig).replanner_config(base).check_route is False
    world = generate_world("office", 5, "train")
    camera = make_perception("classic", rig)
    runner = EpisodeRunner(world, rig, camera)
    assert runner.stack.replanner_config.route_margin_cells == 0.0
    runner = EpisodeRunner(world, rig, make_perception("lidar", rig))
    assert runner.stack.replanner_config.route_margin_cells == base.route_margin_cells == 0.5
    assert runner.stack.replanner_config.check_route is True
    given = StackConfig(replanner=CostmapPlannerConfig(route_margin_cells=1.0))
    runner = EpisodeRunner(world, rig, camera, config=EpisodeConfig(stack=given))
    assert runner.stack.replanner_config.route_margin_cells == 1.0


def test_a_sensor_may_set_its_path_qp_solver_and_a_callers_planner_wins() -> None:
    """``Perception.qp_solver`` reaches the stack's local planner through the episode runner; None
    keeps the planner the stack derives from the rig, the buffer and the sensor's lethal margin."""
    from dataclasses import replace

    from floorline.navigation.episode import EpisodeConfig, EpisodeRunner
    from floorline.navigation.stack import StackConfig, default_planner_config
    from floorline.perception.modes import make_perception
    from floorline.planning.errors import PlanningInputError
    from floorline.planning.local_planner import LocalPlannerConfig
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    world = generate_world("office", 5, "train")
    camera = make_perception("classic", rig)
    runner = EpisodeRunner(world, rig, camera)
    derived = default_planner_config(
        runner.stack.config, rig.robot.radius_m, runner.stack.costmap.config.lethal_margin_m
    )
    assert runner.stack.planner_config == derived
    assert (
        derived.qp_solver == "osqp"
        and derived.margin == camera.costmap_config(runner.stack.costmap.config).lethal_margin_m
    )
    camera.qp_solver = "daqp"
    runner = EpisodeRunner(world, rig, camera)
    assert runner.stack.planner_config == replace(derived, qp_solver="daqp")
    # the planner that plans is built from it
    runner.stack.step(None, np.asarray(world.start, float), 0.0)
    assert runner.stack.planner.config.qp_solver == "daqp"
    given = StackConfig(planner=LocalPlannerConfig(buffer=0.05))
    runner = EpisodeRunner(world, rig, camera, config=EpisodeConfig(stack=given))
    assert runner.stack.planner_config.qp_solver == "osqp" and runner.stack.planner_config.buffer == 0.05
    camera.qp_solver = "cvxpy"
    with pytest.raises(PlanningInputError, match="qp_solver"):
        camera.planner_config(LocalPlannerConfig())


def test_a_sensor_may_set_its_preferred_buffer_and_a_callers_buffer_wins() -> None:
    """``Perception.preferred_buffer_m`` reaches the local planner's bounds through the episode
    runner; without one the stack keeps ``DEFAULT_PREFERRED_BUFFER_M``; a caller's
    ``StackConfig.preferred_buffer_m`` wins over the sensor's; a bad value is refused by name."""
    from floorline.navigation.episode import EpisodeConfig, EpisodeRunner
    from floorline.navigation.errors import NavigationInputError
    from floorline.navigation.stack import DEFAULT_PREFERRED_BUFFER_M, StackConfig
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    world = generate_world("office", 5, "train")
    lidar = make_perception("lidar", rig)
    assert lidar.preferred_buffer_m is None
    assert EpisodeRunner(world, rig, lidar).stack.planner_config.buffer == DEFAULT_PREFERRED_BUFFER_M
    camera = make_perception("classic", rig)
    assert camera.preferred_buffer_m is None  # round 27 put the camera segmenters back on the stack's
    assert EpisodeRunner(world, rig, camera).stack.planner_config.buffer == DEFAULT_PREFERRED_BUFFER_M
    camera.preferred_buffer_m = 0.35
    runner = EpisodeRunner(world, rig, camera)
    assert runner.stack.planner_config.buffer == 0.35
    runner.stack.step(None, np.asarray(world.start, float), 0.0)
    assert runner.stack.planner.config.buffer == 0.35  # the planner that plans is built from it
    given = EpisodeConfig(stack=StackConfig(preferred_buffer_m=0.1))
    assert EpisodeRunner(world, rig, camera, config=given).stack.planner_config.buffer == 0.1
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(NavigationInputError, match="preferred_buffer_m"):
            StackConfig(preferred_buffer_m=bad)
