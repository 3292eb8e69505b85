"""``floorline bench segmentation|planner|navigation``: the measured tables of BENCHMARKS.md."""

from __future__ import annotations

from pathlib import Path

import click

from floorline.commands._options import FiniteFloat, check_modes, mirror_option
from floorline.errors import InputError
from floorline.io.jsonsafe import dumps


@click.group()
def bench() -> None:
    """Benchmarks (timings and quality); each prints a Markdown table and, with --json, one JSON object."""


@bench.command()
@click.option(
    "--cycles", type=click.IntRange(min=10), default=200, show_default=True, help="Planning cycles."
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--scene",
    type=click.Choice(["discs", "field"]),
    default="discs",
    show_default=True,
    help="discs: the local planner alone around discs; field: the whole stack with lidar in field worlds.",
)
@click.option(
    "--worlds", type=click.IntRange(min=1), default=4, show_default=True, help="Field worlds (--scene field)."
)
@click.option("--split", type=click.Choice(["train", "test"]), default="test", show_default=True,
              help="Split of the field worlds (--scene field).")  # fmt: skip
@click.option("--qp-solver", type=click.Choice(["osqp", "daqp"]), default=None,
              help="Path-QP solver of the field episodes (--scene field); default: the lidar's own.")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def planner(cycles: int, seed: int, scene: str, worlds: int, split: str, qp_solver: str | None,
            as_json: bool) -> None:  # fmt: skip
    """Per-stage planner times at a 10 m horizon, Δs = 0.2 m, beside a cold Apollo-style OSQP solve;
    with ``--scene field``, the whole stack's planning cycle in obstacle fields (lidar)."""
    if scene == "field":
        from floorline.bench.planner_timing import field_markdown, run_field_benchmark

        result = run_field_benchmark(worlds=worlds, seed=seed, split=split, progress=not as_json,
                                     qp_solver=qp_solver)  # fmt: skip
        cmd = f"floorline bench planner --scene field --worlds {worlds} --seed {seed} --split {split}"
        if qp_solver is not None:
            cmd += f" --qp-solver {qp_solver}"
        click.echo(dumps(result) if as_json else field_markdown(result, cmd))
        return
    from floorline.bench.planner_timing import markdown_section, run_planner_benchmark

    result = run_planner_benchmark(cycles=cycles, seed=seed)
    if as_json:
        click.echo(dumps(result))
    else:
        click.echo(markdown_section(result, f"floorline bench planner --cycles {cycles} --seed {seed}"))


@bench.command()
@click.option(
    "--episodes",
    type=click.IntRange(min=1),
    default=30,
    show_default=True,
    help="Worlds (episodes per mode).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="First world seed (test split).")
@click.option(
    "--modes",
    default="model,classic,oracle,lidar,blind",
    show_default=True,
    help="Comma-separated modes; with --protocol site, zero-shot adds the unadapted model.",
)
@click.option("--model", default="default", show_default=True, help="Model for the model mode.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True, help="Processes.")
@click.option(
    "--max-time",
    type=FiniteFloat(min=1.0),
    default=120.0,
    show_default=True,
    help="Time limit per episode (s).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Folder: episodes.jsonl, summary.json, failures/.",
)
@click.option(
    "--executor",
    type=click.Choice(["local", "ray"]),
    default="local",
    show_default=True,
    help="local: --workers processes here; ray: one Ray task per episode (pip install 'floorline[ray]').",
)
@click.option(
    "--ray-address",
    default=None,
    help="Ray cluster (auto, HOST:PORT, ray://HOST:10001); default: a local Ray instance of --workers CPUs.",
)
@click.option(
    "--resume", is_flag=True, help="Keep the rows already in --out and run only the missing episodes."
)
@click.option(
    "--styles",
    default="office,home,corridor,field",
    show_default=True,
    help="World styles taken in turn (office, home, corridor, field).",
)
@click.option(
    "--split",
    type=click.Choice(["test", "train"]),
    default="test",
    show_default=True,
    help="test: report; train: choose parameters (never on the test split).",
)
@click.option("--faults", default=None, help="Fault injection for every episode: a preset or a YAML file.")
@click.option(
    "--protocol",
    type=click.Choice(["zero-shot", "site"]),
    default="zero-shot",
    show_default=True,
    help="site: model mode adapts in the same building with its clutter re-arranged, then drives the original.",
)
@click.option(
    "--adapt-minutes",
    type=FiniteFloat(min=0.1),
    default=2.0,
    show_default=True,
    help="Robot time of the site collection per world (--protocol site).",
)
@mirror_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def navigation(episodes, seed, modes, model, workers, max_time, out_dir, executor, ray_address, resume, styles,
               split, faults, protocol, adapt_minutes, mirror, as_json) -> None:  # fmt: skip
    """Closed-loop episodes on unseen test-split worlds, one row per perception mode."""
    from floorline.bench.navigation import ACCEPTED_STYLES, ZERO_SHOT_MODE
    from floorline.io.outputs import check_out_folder
    from floorline.perception.modes import MODES

    mode_list = check_modes(modes, (*MODES, ZERO_SHOT_MODE))  # lidar,,lidar counted lidar twice

    style_list = tuple(check_modes(styles, ACCEPTED_STYLES, field="--styles"))
    if mirror is not None and not {"model", ZERO_SHOT_MODE} & set(mode_list):
        raise InputError("mirror averaging is for the model mode's network; --modes has no model",
                         field="--mirror")  # fmt: skip
    if faults:
        from floorline.navigation.faults import load_fault_spec

        load_fault_spec(faults)  # a bad spec fails before the benchmark
    if out_dir is not None:
        check_out_folder(out_dir)  # before the benchmark, not after hours of it
    from floorline.bench.navigation import markdown_table, run_benchmark

    result = run_benchmark(episodes, seed, mode_list, model=model, workers=workers, max_time_s=max_time,
                           out_dir=out_dir, progress=not as_json, executor=executor, ray_address=ray_address,
                           resume=resume, styles=style_list, split=split, faults=faults, protocol=protocol,
                           adapt_minutes=adapt_minutes, mirror=mirror)  # fmt: skip
    if as_json:
        result.pop("rows", None)
        click.echo(dumps(result))
    else:
        click.echo(markdown_table(result))


@bench.command()
@click.option(
    "--dataset",
    "dataset_path",
    type=click.Path(path_type=Path),
    required=True,
    help="Test-split dataset (unseen worlds).",
)
@click.option("--models", default="fast=default", show_default=True,
              help="Comma list NAME=MODEL (MODEL: run folder, .pt, .onnx, default, init:ARCH[@W]); 'classic' is added.")  # fmt: skip
@click.option(
    "--runs", type=click.IntRange(min=3), default=20, show_default=True, help="Timed runs per backend."
)
@click.option(
    "--frames", type=click.IntRange(min=1), default=None, help="Evaluate on at most this many frames."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def segmentation(dataset_path, models, runs, frames, as_json) -> None:
    """The paper's table: parameters, ms per 640×480 frame (torch, onnxruntime), meanIoU, boundary error."""
    from floorline.bench.segmentation_table import markdown_table, run_segmentation_table

    specs = []
    for item in models.split(","):
        if not item.strip():
            continue
        name, _, spec = item.partition("=")
        specs.append((name.strip(), (spec or name).strip()))
    result = run_segmentation_table(dataset_path, specs, runs=runs, max_frames=frames)
    if as_json:
        click.echo(dumps(result))
    else:
        click.echo(markdown_table(result))
