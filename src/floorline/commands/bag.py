"""``floorline import-bag`` and ``floorline export-bag`` (issue 5): ROS bags in and out.

Both commands are thin: the work is in :mod:`floorline.io.rosbag`. Logs and the progress bar go to
stderr; ``--json`` prints one JSON object on stdout.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from floorline.errors import InputError

_DISTROS = click.Choice(["foxy", "galactic", "humble", "iron", "jazzy", "kilted"])


@click.command("import-bag")
@click.argument("bag", type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="New dataset folder."
)
@click.option("--image-topic", required=True, help="sensor_msgs/Image or CompressedImage topic.")
@click.option("--scan-topic", required=True, help="sensor_msgs/LaserScan topic.")
@click.option("--camera-info-topic", default=None, help="sensor_msgs/CameraInfo topic (first message used).")
@click.option(
    "--camera-info",
    "camera_info",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="ROS camera calibration YAML (instead of --camera-info-topic).",
)
@click.option("--odom-topic", default=None, help="nav_msgs/Odometry topic for the frame poses.")
@click.option(
    "--rig",
    "rig_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="rig.yaml with the camera and lidar mounting.",
)
@click.option(
    "--tolerance",
    type=float,
    default=0.05,
    show_default=True,
    help="Largest image-to-scan time difference (s) for a pair.",
)
@click.option(
    "--distro",
    type=_DISTROS,
    default="humble",
    show_default=True,
    help="ROS 2 message types for bags that store no message definitions.",
)
@click.option("--split", type=click.Choice(["train", "val", "test"]), default="train", show_default=True)
@click.option("--project-at", type=click.Choice(["contact", "lidar-height"]), default=None)
@click.option("--max-gap", type=int, default=None, help="Widest gap (columns) filled between lidar hits.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def import_bag(
    bag: Path,
    out: Path,
    image_topic: str,
    scan_topic: str,
    camera_info_topic: str | None,
    camera_info: Path | None,
    odom_topic: str | None,
    rig_path: Path,
    tolerance: float,
    distro: str,
    split: str,
    project_at: str | None,
    max_gap: int | None,
    as_json: bool,
) -> None:
    """Turn BAG (ROS 1 .bag, rosbag2 sqlite3 or MCAP folder) into a weakly-labelled dataset."""
    from floorline.commands.dataset import _label_config
    from floorline.dataset import label_settings
    from floorline.io.rosbag import import_bag as run_import
    from floorline.rig import RigConfig

    if camera_info is not None and camera_info_topic is not None:
        raise InputError("give --camera-info-topic or --camera-info, not both", field="--camera-info")
    rig = RigConfig.load(rig_path)
    cfg = _label_config(project_at, max_gap)
    stats = run_import(
        bag,
        out,
        image_topic=image_topic,
        scan_topic=scan_topic,
        rig=rig,
        camera_info_topic=camera_info_topic,
        camera_info=camera_info,
        odom_topic=odom_topic,
        tolerance_s=tolerance,
        label_config=cfg,
        distro=distro,
        split=split,
        progress=True,
    )
    summary = {
        "dataset": str(out),
        "images": stats.images,
        "frames": stats.frames,
        "skipped": stats.skipped_no_scan + stats.skipped_bad_image,
        "skipped_no_scan": stats.skipped_no_scan,
        "skipped_bad_image": stats.skipped_bad_image,
        "undistorted": stats.undistorted,
        "pose_source": stats.pose_source,
        "label": label_settings(cfg),
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(
            f"{out}: {stats.frames} frames from {stats.images} images; skipped {stats.skipped_no_scan} "
            f"without a scan within {tolerance} s and {stats.skipped_bad_image} undecodable; "
            f"{'undistorted' if stats.undistorted else 'no distortion to remove'}; poses from {stats.pose_source}"
        )


@click.command("export-bag")
@click.argument("source", metavar="DATASET_OR_RUN", type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(path_type=Path), help="New rosbag2 folder (MCAP storage)."
)
@click.option(
    "--distro",
    type=_DISTROS,
    default="humble",
    show_default=True,
    help="ROS 2 distribution whose message definitions are written.",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def export_bag(source: Path, out: Path, distro: str, as_json: bool) -> None:
    """Write a dataset or a navigation run folder as a rosbag2 (MCAP, metadata version 8)."""
    from floorline.io.rosbag import ROSBAG2_METADATA_VERSION, bag_summary
    from floorline.io.rosbag import export_bag as run_export

    if not source.exists():
        raise InputError("not found", path=source)
    kind = "dataset" if (source / "frames.jsonl").is_file() else "run"
    n = run_export(source, out, distro=distro, progress=True)
    topics = bag_summary(out)
    summary = {
        "bag": str(out),
        "source": kind,
        "count": n,
        "messages": sum(topics.values()),
        "topics": topics,
        "storage": "mcap",
        "metadata_version": ROSBAG2_METADATA_VERSION,
        "distro": distro,
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        unit = "frames" if kind == "dataset" else "messages"
        listing = ", ".join(f"{t} ({c})" for t, c in topics.items())
        click.echo(
            f"{out}: {n} {unit} from {kind} {source} as rosbag2 MCAP (metadata version "
            f"{ROSBAG2_METADATA_VERSION}): {listing}"
        )
