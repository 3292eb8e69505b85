"""``floorline plan``: the global reference and the local plans along the route (DESIGN §5.5, §7).

The robot drives the route with the ``oracle`` perception (the simulator's ground-truth mask through the
same column scan and occupancy map as the product), so what is measured is the planner itself.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from floorline.commands._options import FiniteFloat


def _stats(values: list[float]) -> dict[str, float | None]:
    a = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if a.size == 0:
        return {"median": None, "p95": None}
    return {"median": round(float(np.median(a)), 4), "p95": round(float(np.percentile(a, 95)), 4)}


@click.command()
@click.argument("world_path", metavar="WORLD", type=click.Path(path_type=Path))
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(path_type=Path),
    default=None,
    help="rig.yaml (default rig if absent).",
)
@click.option(
    "--max-time", type=FiniteFloat(min=1.0), default=120.0, show_default=True, help="Time limit (s)."
)
@click.option(
    "--out", "out_dir", type=click.Path(path_type=Path), default=None, help="Folder for the figures."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def plan(world_path, rig_path, max_time, out_dir, as_json) -> None:
    """Plan WORLD's route: A* + spline reference, then local plans with oracle perception."""
    from floorline.io.jsonsafe import dumps
    from floorline.io.outputs import atomic_write_text, check_out_folder, writing

    if out_dir is not None:
        check_out_folder(out_dir)  # before the run, not after it
    from floorline.navigation.episode import EpisodeConfig, EpisodeRunner, load_inputs
    from floorline.perception.modes import make_perception
    from floorline.planning.global_path import plan_global
    from floorline.sim import Simulator

    world, rig = load_inputs(world_path, rig_path)
    runner = EpisodeRunner(
        world,
        rig,
        make_perception("oracle", rig),
        EpisodeConfig(max_time_s=max_time, keep_plans=True, record_every=1),
    )
    nav = runner.stack
    gp = plan_global(nav.grid, np.asarray(world.start[:2]), nav.goal)
    reference0 = nav.reference
    sim = Simulator(world, rig, seed=0)
    try:
        result = runner.run(sim)
    finally:
        sim.close()
    # The planner's own promise: every drivable plan keeps the robot's disc off what its costmap held
    # (what perception had not seen yet it cannot avoid; the driven path shows that).
    plan_clear = [c.plan_clearance_m for c in result.cycles if c.plan_clearance_m is not None]
    worst = float(min(plan_clear)) if plan_clear else np.inf
    cyc = [
        {"occupancy": c.costmap_ms, "rough_path": c.rough_path_ms, "bounds": c.bounds_ms, "qp": c.qp_ms,
         "total": c.total_ms, "replan": c.replan_ms, "qp_iterations": c.qp_iterations}
        for c in result.cycles if c.plan_ms > 0
    ]  # fmt: skip
    out = {
        "world": world.name,
        "reference_length_m": round(float(reference0.length), 3),
        "cycles": len(cyc),
        "collision_free": bool(not result.collision and result.min_clearance_m >= 0.0),
        "driven_min_clearance_m": round(float(result.min_clearance_m), 4),
        "plan_min_distance_to_given_obstacles_m": round(float(worst), 4) if np.isfinite(worst) else None,
        "plan_min_costmap_clearance_m": round(float(worst), 4) if np.isfinite(worst) else None,
        "robot_radius_m": rig.robot.radius_m,
        "reached_goal": bool(result.success),
        "stage_ms": {
            k: _stats([c[k] for c in cyc])
            for k in ("occupancy", "rough_path", "bounds", "qp", "replan", "total")
        },
        "qp_iterations": {"median": float(np.median([c["qp_iterations"] for c in cyc])) if cyc else None},
        "statuses": result.plan_statuses,
        "replans": result.replans,
    }
    if out_dir is not None:
        from floorline.io.report import (
            plot_global_reference,
            plot_local_plan,
            plot_obstacles_and_map,
            plot_topview,
        )

        out_dir = Path(out_dir)
        with writing(out_dir):
            out_dir.mkdir(parents=True, exist_ok=True)
        plot_global_reference(
            out_dir / "global_reference.png", world, gp.astar_xy, gp.smoothed_xy, reference0.xy, nav.grid
        )
        pts = [r.obstacle_xy for r in result.recorded]
        all_pts = np.vstack(pts) if pts else np.zeros((0, 2))
        plot_obstacles_and_map(out_dir / "obstacles_occupancy.png", world, all_pts, result.occupancy)
        # The cycle that swerves furthest from the reference shows the avoidance best.
        best, swerve = None, -1.0
        for pose, lp, ref in result.local_plans:
            if lp.drivable and len(lp.s) > 5:
                w = float(np.max(np.abs(lp.l)))
                if w > swerve:
                    best, swerve = (pose, lp, ref), w
        if best is not None:
            # What the costmap held near that pose: credible obstacle cells and the walls' cells.
            cm = nav.costmap
            walls = cm.static_points()
            near = np.hypot(*(walls - best[0][:2]).T) < 8.0
            pts_ = np.vstack([cm.credible_points(), walls[near]])
            plot_local_plan(out_dir / "local_plan.png", best[2], best[0], best[1], pts_, rig.robot.radius_m)
        plot_topview(
            out_dir / "topview.png",
            world,
            result,
            title=f"{world.name}: oracle perception, local plans executed",
        )
        atomic_write_text(out_dir / "plan.json", dumps(out, indent=2))
    if as_json:
        click.echo(dumps(out))
    else:
        sm = out["stage_ms"]
        click.echo(
            f"{world.name}: reference {out['reference_length_m']} m, {out['cycles']} cycles, "
            f"collision-free {out['collision_free']}, total {sm['total']['median']} ms median "
            f"(QP {sm['qp']['median']} ms, {out['qp_iterations']['median']} iterations)"
        )
