"""``floorline navigate``, ``plan`` and ``bench navigation`` through the command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "navigation"))
from nav_worlds import ROOM_WITH_BOX

from floorline.cli import cli


def _world(tmp_path: Path) -> Path:
    p = tmp_path / "room.yaml"
    p.write_text(yaml.safe_dump(ROOM_WITH_BOX, sort_keys=False))
    return p


def test_navigate_writes_the_report(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = CliRunner().invoke(
        cli,
        [
            "navigate",
            str(_world(tmp_path)),
            "--mode",
            "oracle",
            "--max-time",
            "40",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("success", "collision", "time_s", "path_length_m", "shortest_path_m", "spl", "min_clearance_m",
                "frames", "perception_ms", "planning_ms"):  # fmt: skip
        assert key in summary
    assert summary["success"] and not summary["collision"]
    for name in ("summary.json", "topview.png", "run.gif", "run.npz", "rig.yaml", "frames/index.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    frames = json.loads((out / "frames" / "index.json").read_text())
    assert frames and all((out / "frames" / f["file"]).is_file() for f in frames)
    assert json.loads((out / "summary.json").read_text())["success"]
    # the run exports to a bag with the navigation topics
    bag = tmp_path / "run_bag"
    res = CliRunner().invoke(cli, ["export-bag", str(out), "--out", str(bag)])
    assert res.exit_code == 0, res.output
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
    assert {"/map", "/plan", "/cmd_vel", "/odom", "/tf", "/tf_static", "/camera/image_raw"} <= topics


def test_plan_json_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "plan"
    res = CliRunner().invoke(
        cli, ["plan", str(_world(tmp_path)), "--max-time", "40", "--out", str(out), "--json"]
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout.strip().splitlines()[-1])
    assert data["collision_free"] and data["cycles"] > 10
    assert abs(data["reference_length_m"] - 4.4) < 0.3  # start (0.8, 1.75) to goal (5.2, 1.75)
    assert data["plan_min_distance_to_given_obstacles_m"] >= data["robot_radius_m"]
    for stage in ("occupancy", "rough_path", "bounds", "qp", "total"):
        assert data["stage_ms"][stage]["median"] is not None
    for name in (
        "global_reference.png",
        "obstacles_occupancy.png",
        "local_plan.png",
        "topview.png",
        "plan.json",
    ):
        assert (out / name).is_file()


def test_bad_mode_and_missing_world_exit_2(tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["navigate", str(_world(tmp_path)), "--mode", "sonar"])
    assert res.exit_code == 2
    res = CliRunner().invoke(cli, ["navigate", str(tmp_path / "nope.yaml"), "--mode", "lidar"])
    assert res.exit_code == 2 and "world file not found" in res.output
    res = CliRunner().invoke(cli, ["bench", "navigation", "--episodes", "1", "--modes", "lidar,sonar"])
    assert res.exit_code == 2 and "sonar" in res.output


def test_bench_navigation_one_episode(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    res = CliRunner().invoke(
        cli,
        [
            "bench",
            "navigation",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--modes",
            "lidar,blind",
            "--max-time",
            "60",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(data["per_mode"]) == {"lidar", "blind"}
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and {r["world"] for r in rows} == {rows[0]["world"]}  # same world for both modes


def test_mirror_flags_reach_the_run(tmp_path: Path, monkeypatch) -> None:
    """``--mirror/--no-mirror`` on ``navigate`` and ``bench navigation``: absent, the model mode's own
    default; given, the caller's choice, recorded in the benchmark's summary."""
    from floorline.navigation import episode
    from floorline.perception.modes import MODEL_MIRROR

    seen = []

    def fake_run_episode(*args, **kw):
        seen.append(kw["mirror"])
        raise SystemExit(0)

    monkeypatch.setattr(episode, "run_episode", fake_run_episode)
    world = str(_world(tmp_path))
    for flags, expected in (([], None), (["--mirror"], True), (["--no-mirror"], False)):
        res = CliRunner().invoke(cli, ["navigate", world, "--mode", "model", *flags])
        assert res.exit_code == 0, res.output
        assert seen[-1] is expected
    res = CliRunner().invoke(cli, ["navigate", world, "--mode", "lidar", "--mirror"])
    assert res.exit_code == 2 and "--mirror" in res.output and "lidar" in res.output
    res = CliRunner().invoke(
        cli, ["bench", "navigation", "--episodes", "1", "--modes", "blind", "--no-mirror"]
    )
    assert res.exit_code == 2 and "--mirror" in res.output
    for flags, expected in (([], MODEL_MIRROR), (["--mirror"], True)):
        res = CliRunner().invoke(
            cli,
            [
                "bench",
                "navigation",
                "--episodes",
                "1",
                "--modes",
                "blind,model",
                "--max-time",
                "1",
                "--json",
                *flags,
            ],
        )
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout.strip().splitlines()[-1])["mirror"] is expected
