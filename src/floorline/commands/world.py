"""``floorline world generate`` and ``floorline world show`` (DESIGN §7)."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.group()
def world() -> None:
    """Make and inspect world files (world.yaml, DESIGN §4.1)."""


@world.command()
@click.option(
    "--style",
    type=click.Choice(["office", "home", "corridor", "field"]),
    required=True,
    help="Layout style (field: a BARN-like obstacle field).",
)
@click.option(
    "--seed", type=click.IntRange(min=0), required=True, help="Random seed (same seed, same world)."
)
@click.option(
    "--split",
    type=click.Choice(["train", "test"]),
    default="train",
    show_default=True,
    help="Texture/colour/object partition: test worlds look unseen.",
)
@click.option(
    "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="world.yaml to write."
)
@click.option("--force", is_flag=True, help="Overwrite an existing --out file.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
def generate(style: str, seed: int, split: str, out: Path, force: bool, as_json: bool) -> None:
    """Generate a procedural world and save it (meshes are written beside it)."""
    from floorline.io.outputs import check_out_file, writing
    from floorline.worlds.generator import generate_world
    from floorline.worlds.schema import save_world

    check_out_file(out, force=force)  # as the bag commands: an existing world needs --force
    w = generate_world(style, seed, split)
    with writing(out):
        save_world(w, out)
    summary = {
        "world": str(out),
        "name": w.name,
        "obstacles": len(w.obstacles),
        "appearing": sum(o.appear_s is not None for o in w.obstacles),
        "wall_segments": len(w.walls.segments) if w.walls else 0,
        "bounds": list(w.bounds()),
        "start": [w.start[0], w.start[1]],
        "goal": list(w.goal),
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(
            f"wrote {out} ({w.name}: {summary['obstacles']} obstacles, {summary['wall_segments']} wall segments)",
            err=True,
        )


@world.command()
@click.argument("world_file", metavar="WORLD", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="PNG to write.")
def show(world_file: Path, out: Path) -> None:
    """Draw a top view of WORLD (walls, obstacles, start, goal, scale bar) to a PNG."""
    from floorline.io.outputs import check_out_file, writing
    from floorline.worlds.schema import load_world
    from floorline.worlds.topview import render_topview

    w = load_world(world_file)
    check_out_file(out, force=True)
    with writing(out):
        render_topview(w, out)
    click.echo(f"wrote {out}", err=True)
