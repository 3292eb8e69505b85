"""``floorline demo``: the whole system on a default world, camera only, with the bundled model."""

from __future__ import annotations

import time
from pathlib import Path

import click

from floorline.commands._options import FiniteFloat

#: The demo world: a generated office of the *test* split (textures and objects the bundled model never
#: saw in training), with furniture and clutter the floor plan does not show on the way to the goal.
DEMO_STYLE, DEMO_SEED = "office", 4


@click.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path),
    default=Path("out/demo"),
    show_default=True,
    help="Report folder.",
)
@click.option(
    "--model", default="default", show_default=True, help="Model (default: the bundled ONNX model)."
)
@click.option(
    "--max-time", type=FiniteFloat(min=1.0), default=120.0, show_default=True, help="Time limit (s)."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def demo(out_dir: Path, model: str, max_time: float, as_json: bool) -> None:
    """Generate the demo world, drive it with the camera and the bundled model, write the report."""
    from floorline.io.outputs import check_out_folder
    from floorline.navigation.episode import outcome_line, run_episode
    from floorline.worlds.generator import generate_world
    from floorline.worlds.schema import save_world
    from floorline.worlds.topview import render_topview

    check_out_folder(out_dir)  # before the run, not after it
    t0 = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    world = generate_world(DEMO_STYLE, DEMO_SEED, "test")
    world_path = save_world(world, out_dir / "world.yaml")
    render_topview(world, out_dir / "world.png")
    if not as_json:
        click.echo(
            f"demo world {world.name}: {len(world.obstacles)} obstacles off the floor plan, "
            f"start {world.start[:2]} -> goal {world.goal}; driving with the camera only (model: {model}) ...",
            err=True,
        )
    summary, _paths = run_episode(
        world_path, "model", model=model, max_time_s=max_time, record_every=3, out_dir=out_dir
    )
    summary["total_wall_s"] = round(time.perf_counter() - t0, 1)
    if as_json:
        from floorline.io.jsonsafe import dumps

        click.echo(dumps(summary))
        return
    click.echo(f"{outcome_line(summary)}; {summary['total_wall_s']} s wall")
    click.echo(f"report: {out_dir}/ (topview.png, run.gif, frames/, summary.json)")
