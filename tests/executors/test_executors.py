"""The local executor: results, contained failures (exceptions, exits, SIGKILL), bad input, the CLI
without Ray; the resumable sweep's row log."""

from __future__ import annotations

import json
import sys

import exec_tasks
import pytest
from click.testing import CliRunner

from floorline.cli import cli
from floorline.errors import InputError
from floorline.executors import LocalExecutor, TaskFailure, make_executor
from floorline.executors.sweep import RowLog, read_rows, run_sweep


def _collect(ex, fn, specs):
    return {o.index: o for o in ex.map_unordered(fn, specs, progress=False)}


def test_pool_contains_crashes_and_keeps_going():
    specs = [0, 1, 2, 3, 4, 6, 7, 8]
    with LocalExecutor(2) as ex:
        out = _collect(ex, exec_tasks.square_or_fail, specs)
        assert sorted(out) == list(range(len(specs)))
        for i, x in enumerate(specs):
            assert out[i].spec == x
        ok = {out[i].spec: out[i].result for i in out if out[i].ok}
        assert ok == {x: x * x for x in (0, 1, 7, 8)}
        fail = {out[i].spec: out[i].failure for i in out if not out[i].ok}
        assert fail[2].kind == "crashed" and "exited with code 3" in fail[2].reason
        assert fail[3].kind == "error" and fail[3].reason == "ValueError: three is not allowed"
        assert "ValueError" in fail[3].detail  # the traceback, for logs
        assert fail[4].kind == "crashed" and "SIGKILL" in fail[4].reason
        assert fail[6].kind == "oom" and "MemoryError" in fail[6].reason
        # the dead workers were replaced, never more than two alive
        assert len(ex._pool) <= 2
        # the pool is reused across calls: the same long-lived processes answer
        pids = {o.result for o in ex.map_unordered(exec_tasks.pid, range(6), progress=False)}
        assert 1 <= len(pids) <= 2
    assert ex._pool == []


def test_one_worker_runs_here():
    with LocalExecutor(1) as ex:
        out = _collect(ex, exec_tasks.square_or_fail, [1, 3, 6])
        pids = {o.result for o in ex.map_unordered(exec_tasks.pid, [0], progress=False)}
    assert out[0].result == 1 and out[1].failure.kind == "error" and out[2].failure.kind == "oom"
    import os

    assert pids == {os.getpid()}


@pytest.mark.parametrize("workers", [1, 2])
def test_input_error_stops_the_sweep(workers):
    ex = LocalExecutor(workers)
    with pytest.raises(InputError, match="five is bad input"):
        list(ex.map_unordered(exec_tasks.square_or_fail, [1, 5, 7, 8], progress=False))
    assert all(w.task is None for w in ex._pool)
    ex.close()
    assert ex._pool == []


def test_make_executor_checks_its_arguments(monkeypatch):
    with pytest.raises(InputError, match="unknown executor"):
        make_executor("dask")
    with pytest.raises(InputError, match="--ray-address"):
        make_executor("local", ray_address="auto")
    with pytest.raises(InputError, match="--workers"):
        make_executor("local", workers=0)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(InputError, match=r"floorline\[ray\]"):
        make_executor("ray")


def test_cli_without_ray_is_exit_2(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)
    r = CliRunner().invoke(
        cli, ["bench", "navigation", "--episodes", "1", "--modes", "blind", "--executor", "ray"]
    )
    assert r.exit_code == 2, r.output
    assert "floorline[ray]" in r.output and len(r.output.strip().splitlines()) == 1
    r = CliRunner().invoke(
        cli, ["collect", "--generate", "1", "--executor", "ray", "--out", str(tmp_path / "d")]
    )
    assert r.exit_code == 2 and "floorline[ray]" in r.output, r.output


def test_row_log_survives_a_torn_last_line(tmp_path):
    p = tmp_path / "rows.jsonl"
    with RowLog(p, resume=False) as log:
        log.append({"i": 0})
        log.append({"i": 1})
    p.write_bytes(p.read_bytes() + b'{"i": 2, "val')  # killed during the append
    assert read_rows(p) == [{"i": 0}, {"i": 1}]
    with RowLog(p, resume=True) as log:
        assert log.rows == [{"i": 0}, {"i": 1}]
        log.append({"i": 2})
    assert [json.loads(line) for line in p.read_text().splitlines()] == [{"i": 0}, {"i": 1}, {"i": 2}]
    p.write_text('{"i": 0}\nnot json\n')
    with pytest.raises(InputError, match="line 2"):
        read_rows(p)


def _failed(spec, failure: TaskFailure):
    return {"i": spec["i"], "value": None, "attempt": spec["attempt"], "failure": failure.kind}


def _sweep(tmp_path, attempt, die=(), resume=False, **kw):
    specs = [{"i": i, "attempt": attempt, "die": list(die)} for i in range(5)]
    return run_sweep(specs, exec_tasks.row_task, spec_key=lambda s: s["i"], row_key=lambda r: r["i"],
                     failed_row=_failed, workers=2, out_dir=tmp_path, settings={"seed": 1, **kw},
                     resume=resume, progress=False)  # fmt: skip


def test_sweep_resume_reruns_only_missing_and_failed_rows(tmp_path):
    rows = _sweep(tmp_path, attempt=1, die=[3])
    assert [r["i"] for r in rows] == [0, 1, 2, 3, 4]  # spec order, whatever order they finished in
    assert rows[3]["failure"] == "crashed" and "exited with code 7" in rows[3]["error"]
    assert all("error" not in r and r["value"] == r["i"] ** 2 for i, r in enumerate(rows) if i != 3)
    log = tmp_path / "rows.partial.jsonl"
    # lose row 0's line as a kill mid-append would leave the last one (truncated)
    lines = log.read_bytes().splitlines(keepends=True)
    keep = [ln for ln in lines if json.loads(ln)["i"] != 0]
    log.write_bytes(b"".join(keep) + lines[[json.loads(ln)["i"] for ln in lines].index(0)][:5])
    rows = _sweep(tmp_path, attempt=2, resume=True)
    assert [r["i"] for r in rows] == [0, 1, 2, 3, 4] and all("error" not in r for r in rows)
    # row 0 (lost) and row 3 (failed) ran again; the others were kept from the first run
    assert [r["attempt"] for r in rows] == [2, 1, 1, 2, 1]
    with pytest.raises(InputError, match="seed"):
        run_sweep([{"i": 0, "attempt": 3}], exec_tasks.row_task, spec_key=lambda s: s["i"], row_key=lambda r: r["i"],
                  failed_row=_failed, out_dir=tmp_path, settings={"seed": 2}, resume=True, progress=False)  # fmt: skip
    with pytest.raises(InputError, match="--out"):
        run_sweep([], exec_tasks.row_task, spec_key=id, row_key=id, failed_row=_failed, resume=True)
