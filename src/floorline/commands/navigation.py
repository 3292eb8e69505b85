"""``floorline navigate``: one closed-loop episode in a world (DESIGN §5.6, §7)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from floorline.commands._options import FiniteFloat, mirror_option
from floorline.perception.modes import MODES


@click.command()
@click.argument("world_path", metavar="WORLD", type=click.Path(path_type=Path))
@click.option("--mode", type=click.Choice(MODES), required=True, help="Perception feeding the occupancy map.")
@click.option(
    "--model",
    default="default",
    show_default=True,
    help="Model for --mode model (run folder, .pt, .onnx, default).",
)
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(path_type=Path),
    default=None,
    help="rig.yaml (default rig if absent).",
)
@click.option(
    "--max-time",
    "max_time",
    type=FiniteFloat(min=1.0),
    default=120.0,
    show_default=True,
    help="Time limit (s).",
)
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of sensor and pose noise."
)
@click.option(
    "--pose-noise",
    type=FiniteFloat(min=0.0),
    nargs=3,
    default=(0.0, 0.0, 0.0),
    show_default=True,
    help="1-σ noise of the pose (m m rad).",
)
@click.option(
    "--record-every",
    type=click.IntRange(min=0),
    default=5,
    show_default=True,
    help="Keep every k-th camera frame for the report (0: none).",
)
@click.option(
    "--threads", type=click.IntRange(min=1), default=2, show_default=True, help="Inference threads."
)
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None, help="Report folder.")
@click.option(
    "--rerun",
    "rerun_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Also log the run to a rerun .rrd file (needs floorline[rerun]).",
)
@click.option(
    "--faults",
    "faults",
    default=None,
    help="Fault injection: a preset (none, camera, lidar, odometry, latency, actuation, all) or a YAML file.",
)
@mirror_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def navigate(
    world_path,
    mode,
    model,
    rig_path,
    max_time,
    seed,
    pose_noise,
    record_every,
    threads,
    out_dir,
    rerun_path,
    faults,
    mirror,
    as_json,
) -> None:
    """Drive the robot from the world's start to its goal with the chosen perception."""
    from floorline.io.jsonsafe import dumps
    from floorline.io.outputs import check_out_file, check_out_folder

    if mirror is not None and mode != "model":
        from floorline.errors import InputError

        raise InputError(f"mirror averaging is for --mode model's network, not {mode!r}", field="--mirror")
    # Checked before the episode: a run must never be lost at the end to an unwritable --out.
    if out_dir is not None:
        check_out_folder(out_dir)
    if rerun_path is not None:
        check_out_file(rerun_path, "--rerun", force=True)
    from floorline.navigation.episode import outcome_line, run_episode

    summary, paths = run_episode(
        world_path,
        mode,
        model=model,
        rig_path=rig_path,
        max_time_s=max_time,
        seed=seed,
        pose_noise=tuple(pose_noise),
        record_every=record_every if out_dir is not None else 0,
        threads=threads,
        out_dir=out_dir,
        rerun_path=rerun_path,
        progress=not as_json,
        faults=faults,
        mirror=mirror,
    )
    if as_json:
        click.echo(dumps(summary))
        return
    click.echo(outcome_line(summary))
    for e in summary.get("events", [])[:10]:
        click.echo(f"  event: t={e['t']}s {e['kind']}: {e['cause']} {e['detail']}".rstrip(), err=True)
    if paths:
        click.echo(f"report: {paths.get('topview')} and {out_dir}", err=False)
    sys.stdout.flush()
