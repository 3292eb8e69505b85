"""One episode from files: load the world and rig, build the simulator and perception, run, report.

Shared by ``floorline navigate``, ``floorline demo`` and the navigation benchmark.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from floorline.errors import InputError
from floorline.navigation.navigator import EpisodeResult, Navigator, NavigatorConfig
from floorline.navigation.perception import make_perception
from floorline.rig import RigConfig
from floorline.worlds.schema import World, load_world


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
    perception: Any = None,
) -> EpisodeResult:
    """Run one episode of ``mode`` in ``world``; ``perception`` may be passed in to reuse a loaded model."""
    from floorline.sim import Simulator

    perception = perception or make_perception(mode, rig, model=model, threads=threads)
    config = NavigatorConfig(max_time_s=max_time_s, pose_noise=pose_noise, record_every=record_every)
    sim = Simulator(world, rig, seed=seed)
    try:
        nav = Navigator(world, rig, perception, config, seed=seed)
        return nav.run(sim)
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
) -> tuple[dict[str, Any], dict[str, str]]:
    """Run and (with ``out_dir``) write the report; returns the summary JSON and the written paths."""
    world, rig = load_inputs(world_path, rig_path)
    if rerun_path is not None:  # fail before the episode, not after it
        from floorline.io.recording import _import_rerun

        _import_rerun(Path(rerun_path))
    t0 = time.perf_counter()
    result = run_world(
        world, rig, mode, model=model, max_time_s=max_time_s, seed=seed, pose_noise=pose_noise,
        record_every=record_every, threads=threads,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    summary = result.summary()
    summary.update({"mode": mode, "world": world.name, "wall_s": round(wall, 2)})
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
    outcome = (
        "reached the goal"
        if summary["success"]
        else ("COLLIDED" if summary["collision"] else "ran out of time")
    )
    return (
        f"{summary['world']} [{summary['mode']}]: {outcome} after {summary['time_s']:.1f} s simulated, "
        f"path {summary['path_length_m']:.2f} m (shortest {summary['shortest_path_m']:.2f} m), "
        f"SPL {summary['spl']:.2f}, min clearance {summary['min_clearance_m']:.2f} m, "
        f"perception {summary['perception_ms']['median']} ms/frame, planning {summary['planning_ms']['median']} ms/cycle"
    )
