"""``bench navigation`` on the executors: the same rows on one or two processes, crashed episodes as
failed rows, and ``--resume`` from the rows already written."""

from __future__ import annotations

import json

import exec_tasks
from click.testing import CliRunner
from exec_tasks import without_timing

from floorline.bench.navigation import aggregate, episode_specs, failed_row, run_benchmark
from floorline.cli import cli
from floorline.executors import LocalExecutor
from floorline.executors.sweep import run_sweep

EPISODES, MAX_TIME = 3, 4.0


def test_two_workers_same_rows_and_resume(tmp_path):
    one = run_benchmark(EPISODES, 0, ["blind"], workers=1, max_time_s=MAX_TIME, progress=False)
    out = tmp_path / "b"
    two = run_benchmark(EPISODES, 0, ["blind"], workers=2, max_time_s=MAX_TIME, out_dir=out, progress=False)
    assert without_timing(two["rows"]) == without_timing(one["rows"])
    assert [r["index"] for r in two["rows"]] == list(range(EPISODES))
    # Kill-during-append: the last line is torn and one finished row is lost; resume reruns just that one.
    log = out / "episodes.partial.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join(lines[:-1]) + lines[-1][:40])
    lost = json.loads(lines[-1])["index"]
    r = CliRunner().invoke(cli, ["bench", "navigation", "--episodes", str(EPISODES), "--modes", "blind",
                                 "--max-time", str(MAX_TIME), "--out", str(out), "--resume", "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = [json.loads(ln) for ln in (out / "episodes.jsonl").read_text().splitlines()]
    assert without_timing(rows) == without_timing(one["rows"])
    relog = [json.loads(ln) for ln in log.read_text().splitlines()]
    assert len(relog) == EPISODES and relog[-1]["index"] == lost  # only the lost episode ran again
    summary = json.loads((out / "summary.json").read_text())
    assert summary["per_mode"]["blind"]["episodes"] == EPISODES


def test_a_killed_episode_is_a_failed_row(tmp_path):
    specs = episode_specs(3, 0, ["blind"], None, MAX_TIME, None)
    with LocalExecutor(2) as ex:
        rows = run_sweep(specs, exec_tasks.episode_or_die, spec_key=lambda s: (s.mode, s.index),
                         row_key=lambda r: (r["mode"], r["index"]), failed_row=failed_row, executor=ex,
                         progress=False)  # fmt: skip
    assert [r["index"] for r in rows] == [0, 1, 2]
    assert rows[1]["failure"] == "crashed" and "exited with code 9" in rows[1]["error"]
    assert rows[1]["world"] == "home-test-1" and not rows[1]["success"]
    assert "error" not in rows[0] and rows[0]["frames"] > 0
    agg = aggregate(rows)["blind"]  # the failed episode counts as a failure of the mode
    assert agg["episodes"] == 3 and "home-test-1" in agg["failures"]
