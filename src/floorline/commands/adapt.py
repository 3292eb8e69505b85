"""``floorline adapt`` (issue 11): adapt the segmenter to one site in one command."""

from __future__ import annotations

import json
from pathlib import Path

import click

from floorline.commands._options import (
    overhangs_option,
    poles_option,
    squeeze_option,
    thin_weight_option,
)


@click.command()
@click.argument("sites", metavar="SITE...", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Run folder to write."
)
@click.option(
    "--minutes",
    type=float,
    default=5.0,
    show_default=True,
    help="Robot time of the collection run (world sites).",
)
@click.option(
    "--base",
    default="default",
    show_default=True,
    help="Starting model: default, a .onnx, a run folder or a .pt.",
)
@click.option(
    "--epochs", type=int, default=8, show_default=True, help="Fine-tune passes over the site's frames."
)
@click.option("--seed", type=int, default=0, show_default=True, help="Trajectory, lidar noise, data order.")
@click.option(
    "--replay",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Weakly-labelled dataset (ideally the base model's training data) mixed into every step.",
)
@click.option(
    "--l2sp", type=float, default=0.01, show_default=True, help="Weight of the pull towards the base weights."
)
@click.option("--lr", type=float, default=1e-3, show_default=True, help="Peak learning rate.")
@thin_weight_option
@squeeze_option
@poles_option
@overhangs_option
@click.option(
    "--floor-guard/--no-floor-guard",
    default=None,
    help="Ignore, rather than teach as floor, near-obstacle floor whose colour the frame's other floor "
    "lacks (a lamp's base below the scan plane). Default: AdaptConfig's.",
)
@click.option(
    "--holdout",
    type=float,
    default=0.25,
    show_default=True,
    help="Last fraction of robot time held out for scoring.",
)
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="rig.yaml (world sites).",
)
@click.option("--threads", type=int, default=2, show_default=True)
@click.option("--resume", is_flag=True, help="Continue an interrupted adaptation in --out.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as one JSON object on stdout.")
def adapt(
    sites: tuple[Path, ...],
    out: Path,
    minutes: float,
    base: str,
    epochs: int,
    seed: int,
    replay: Path | None,
    l2sp: float,
    lr: float,
    thin_weight: float,
    squeeze: float,
    poles: float,
    overhangs: float,
    floor_guard: bool | None,
    holdout: float,
    rig_path: Path | None,
    threads: int,
    resume: bool,
    as_json: bool,
) -> None:
    """Adapt the segmenter to SITE: collect there with the lidar, weak-label, fine-tune, export, score.

    SITE is a world file (or several of one building), which a lidar robot wanders for --minutes of
    robot time, or a dataset folder from import-bag (a real robot's data: no collection). The result
    in --out (model.pt, model.onnx, report.json, before_after.png) is a MODEL for navigate and bench.
    """
    from dataclasses import replace

    from floorline.adapt import AdaptConfig, adapt_site
    from floorline.rig import RigConfig

    cfg = AdaptConfig(
        minutes=minutes,
        base=base,
        epochs=epochs,
        seed=seed,
        l2sp=l2sp,
        lr=lr,
        thin_weight=thin_weight,
        squeeze_prob=squeeze,
        pole_prob=poles,
        overhang_prob=overhangs,
        holdout_fraction=holdout,
        threads=threads,
    )
    if floor_guard is not None:
        cfg = replace(cfg, floor_guard=floor_guard)
    rig = RigConfig.load(rig_path) if rig_path is not None else None
    report = adapt_site(list(sites), out, config=cfg, rig=rig, replay=replay, resume=resume)
    if as_json:
        click.echo(json.dumps(report.to_dict()))
