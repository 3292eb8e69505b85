"""``floorline collect``, ``floorline label`` and ``floorline dataset report`` (DESIGN §7)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from floorline.errors import InputError


def _label_config(project_at: str | None, max_gap: int | None, base=None):  # returns a LabelConfig
    """A ``LabelConfig`` with the options given on the command line (the rest from ``base`` or defaults)."""
    from dataclasses import replace

    from floorline.labeling import LabelConfig

    cfg = base if base is not None else LabelConfig()
    kw = {}
    if project_at is not None:
        kw["project_at"] = project_at
    if max_gap is not None:
        if max_gap < 0:
            raise InputError(f"must be >= 0, got {max_gap}", field="--max-gap")
        kw["max_gap"] = max_gap
    return replace(cfg, **kw) if kw else cfg


@click.command()
@click.argument("worlds", nargs=-1, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--generate", type=int, default=None, help="Generate N worlds instead of reading WORLD files.")
@click.option(
    "--style",
    default="mixed",
    show_default=True,
    help="office, home, corridor, field, a comma list, or mixed (office, home, corridor).",
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seeds generated worlds and trajectories."
)
@click.option("--frames-per-world", type=int, default=20, show_default=True)
@click.option(
    "--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Dataset folder."
)
@click.option("--rig", "rig_path", type=click.Path(dir_okay=False, path_type=Path), default=None)
@click.option("--split", type=click.Choice(["train", "val", "test"]), default="train", show_default=True)
@click.option("--resume", is_flag=True, help="Continue an interrupted collection in --out.")
@click.option("--project-at", type=click.Choice(["contact", "lidar-height"]), default=None)
@click.option("--max-gap", type=int, default=None, help="Widest gap (columns) filled between lidar hits.")
@click.option(
    "--rerun",
    "rerun_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also log the collected frames (images, weak labels, scans, poses) to a rerun .rrd file.",
)
@click.option(
    "--executor",
    type=click.Choice(["local", "ray"]),
    default="local",
    show_default=True,
    help="local: --workers processes here; ray: one Ray task per world (pip install 'floorline[ray]').",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Worlds collected at once (local processes, or the CPUs of a Ray instance started here).",
)
@click.option(
    "--ray-address", default=None, help="Ray cluster (auto, HOST:PORT, ray://HOST:10001) for --executor ray."
)
@click.option(
    "--no-shared-disk",
    is_flag=True,
    help="Workers send their shards back to this process (default: found out per task).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def collect(
    worlds: tuple[Path, ...],
    generate: int | None,
    style: str,
    seed: int,
    frames_per_world: int,
    out: Path,
    rig_path: Path | None,
    split: str,
    resume: bool,
    project_at: str | None,
    max_gap: int | None,
    rerun_path: Path | None,
    executor: str,
    workers: int,
    ray_address: str | None,
    no_shared_disk: bool,
    as_json: bool,
) -> None:
    """Drive the robot through WORLD files (or --generate N worlds) and write a weakly-labelled dataset.

    With --workers N > 1 or --executor ray every world is one task that writes its own shard, and the
    shards are merged into --out in world order (the same dataset a single process writes). A world
    whose task fails is reported and the command exits 1; --resume then reruns only the missing worlds.
    """
    if rerun_path is not None:  # fail before the collection, not after it
        from floorline.io.recording import _import_rerun

        _import_rerun(rerun_path)
    from floorline.collect import collect as run_collect
    from floorline.collect import generate_worlds
    from floorline.rig import RigConfig

    if ray_address is not None and executor != "ray":
        raise InputError("only --executor ray connects to a cluster", field="--ray-address")
    if worlds and generate is not None:
        raise InputError("give WORLD files or --generate N, not both", field="--generate")
    if not worlds and generate is None:
        raise InputError("give WORLD files or --generate N", field="WORLD")
    from floorline.io.outputs import check_out_folder

    if frames_per_world < 1:
        raise InputError(f"must be at least 1, got {frames_per_world}", field="--frames-per-world")
    rig = RigConfig.load(rig_path) if rig_path is not None else RigConfig()
    cfg = _label_config(project_at, max_gap)
    check_out_folder(out)
    meta: dict = {}
    if worlds:
        from floorline.worlds.schema import load_world

        loaded = [load_world(p) for p in worlds]
        meta["world_sources"] = [str(p) for p in worlds]
        meta["seeds"] = {"worlds": [None] * len(loaded)}
    else:
        pairs = generate_worlds(generate, style, seed, split)
        loaded = [w for w, _ in pairs]
        meta["generated"] = {"n": generate, "style": style, "split": split}
        meta["seeds"] = {"worlds": [s for _, s in pairs]}
    result = run_collect(
        loaded,
        rig,
        out,
        frames_per_world=frames_per_world,
        split=split,
        seed=seed,
        label_config=cfg,
        resume=resume,
        meta=meta,
        save_worlds=not worlds,
        executor=executor,
        workers=workers,
        ray_address=ray_address,
        shared_disk=False if no_shared_disk else None,
    )
    summary = {
        "dataset": str(out),
        "frames": result.frames,
        "written": result.written,
        "worlds": len(loaded),
        "seconds": round(result.seconds, 3),
        "frames_per_s": round(result.frames_per_s, 3) if result.written else None,
    }
    if result.failed:
        summary["failed"] = result.failed
    if rerun_path is not None:
        from floorline.io.recording import record_dataset

        record_dataset(rerun_path, out)
        summary["rerun"] = str(rerun_path)
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"{out}: {result.frames} frames ({result.written} new) from {len(loaded)} worlds")
    if result.failed:
        for f in result.failed:
            click.echo(f"floorline: world {f['index']} ({f['world']}) failed: {f['reason']}", err=True)
        click.echo(
            f"floorline: {len(result.failed)} world(s) failed; finished shards are kept in {out}/.shards, "
            "run again with --resume to retry the rest",
            err=True,
        )
        raise click.exceptions.Exit(1)


@click.command()
@click.argument("dataset_path", metavar="DATASET", type=click.Path(path_type=Path))
@click.option("--project-at", type=click.Choice(["contact", "lidar-height"]), default=None)
@click.option("--max-gap", type=int, default=None, help="Widest gap (columns) filled between lidar hits.")
@click.option("--json", "as_json", is_flag=True)
def label(dataset_path: Path, project_at: str | None, max_gap: int | None, as_json: bool) -> None:
    """Recompute DATASET's weak labels from its stored scans with other settings."""
    from floorline.dataset import Dataset, label_settings, relabel

    cfg = _label_config(project_at, max_gap)
    ds = Dataset.open(dataset_path)
    n = relabel(ds, cfg, progress=True)
    if as_json:
        click.echo(json.dumps({"dataset": str(dataset_path), "frames": n, "label": label_settings(cfg)}))
    else:
        click.echo(f"{dataset_path}: relabelled {n} frames ({label_settings(cfg)})")


@click.group()
def dataset() -> None:
    """Inspect datasets."""


@dataset.command()
@click.argument("dataset_path", metavar="DATASET", type=click.Path(path_type=Path))
@click.option(
    "--out", type=click.Path(file_okay=False, path_type=Path), default=None, help="Default: DATASET/report."
)
@click.option(
    "--frames", "n_sheet", type=int, default=6, show_default=True, help="Frames on the contact sheet."
)
@click.option("--json", "as_json", is_flag=True)
def report(dataset_path: Path, out: Path | None, n_sheet: int, as_json: bool) -> None:
    """Weak labels against ground truth: IoU, boundary error, ignored fraction, and a contact sheet."""
    from floorline.bench.label_report import contact_sheet, dataset_label_report
    from floorline.dataset import Dataset
    from floorline.io.jsonsafe import dumps
    from floorline.io.outputs import atomic_write_text, check_out_folder, writing

    if n_sheet < 1:
        raise InputError(f"must be at least 1, got {n_sheet}", field="--frames")
    ds = Dataset.open(dataset_path)
    state = ds.state()
    if state.state != "complete" or state.notes:
        # What an interrupted writer left comes first, whatever else the report finds (issue 12).
        click.echo(f"floorline: warning: {dataset_path}: {state.line()}", err=True)
    if len(ds) == 0:
        raise InputError("dataset has no frames", path=dataset_path / "frames.jsonl")
    out = out if out is not None else dataset_path / "report"
    check_out_folder(out)
    rep = dataset_label_report(ds, progress=True)
    rep["state"] = {"state": state.state, "problems": list(state.problems), "notes": list(state.notes)}
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
        sheet = contact_sheet(ds, out / "contact_sheet.png", n_frames=n_sheet)
    rep["contact_sheet"] = str(sheet)
    atomic_write_text(out / "report.json", dumps(rep, indent=2) + "\n")
    if as_json:
        click.echo(dumps(rep))
    else:
        b = rep["boundary_px"]
        miou = rep["label_miou"]
        click.echo(
            f"{dataset_path}: {state.state}, {rep['frames']} frames, label meanIoU "
            f"{'n/a' if miou is None else f'{miou:.4f}'}, boundary median {b['median']} px / p95 {b['p95']} px, "
            f"ignored {rep['ignored_fraction']:.3f}; contact sheet {sheet}"
        )
