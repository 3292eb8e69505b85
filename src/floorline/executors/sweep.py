"""A resumable sweep: run every spec on an executor, one result row per spec, rows logged as they land.

The row log is a JSONL file; each row is appended with a single write, flushed and fsynced before the
next one, so a run that is killed leaves every finished row on disk and at worst a truncated last
line, which is dropped (and cut off the file) when the sweep resumes. Next to it ``sweep.json`` holds
the settings that every row depends on (the seed, the model, ...); a resume with other settings is
refused, since its rows would not belong to the same table.

With ``resume`` the specs whose row is already in the log are not run again, except rows of tasks that
failed (crashed, ran out of memory, raised): those are retried, and the newer row replaces the older.
A task failure becomes a row through ``failed_row(spec, failure)``, so a sweep always ends with one row
per spec.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Hashable, Mapping, Sequence
from pathlib import Path
from typing import Any

from floorline.errors import InputError
from floorline.executors import Executor, TaskFailure, as_executor
from floorline.io.jsonsafe import dumps

#: the key a row gets when its task failed (its value is the failure's one-line reason)
ERROR_KEY = "error"


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Complete rows of a JSONL row log; a last line without its newline (a crash mid-append) is left out.

    A complete line that is not a JSON object is corruption, not a crash trace: an ``InputError``.
    """
    p = Path(path)
    if not p.is_file():
        return []
    data = p.read_bytes()
    rows = []
    end = data.rfind(b"\n") + 1
    for n, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"line {n} is not valid JSON ({exc})", path=p) from exc
        if not isinstance(row, dict):
            raise InputError(f"line {n} is not a JSON object", path=p)
        rows.append(row)
    return rows


class RowLog:
    """Appends rows to a JSONL file, one fsynced write per row.

    Args:
        path: the log file.
        resume: keep the rows already there (a truncated last line is cut off); otherwise start empty.
    """

    def __init__(self, path: str | Path, *, resume: bool) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume and self.path.is_file():
            self.rows = read_rows(self.path)
            data = self.path.read_bytes()
            good = data.rfind(b"\n") + 1
            if good != len(data):
                with open(self.path, "r+b") as fh:
                    fh.truncate(good)
                    fh.flush()
                    os.fsync(fh.fileno())
        else:
            self.rows = []
            self.path.write_bytes(b"")
        self._fh = open(self.path, "ab")  # kept open for the log's lifetime, closed in close()

    def append(self, row: Mapping[str, Any]) -> None:
        self._fh.write(dumps(row).encode("utf-8") + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows.append(dict(row))

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> RowLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_settings(path: Path, settings: Mapping[str, Any], resume: bool) -> None:
    """Write ``sweep.json``, or on resume check that it holds the same settings."""
    wanted = json.loads(json.dumps(dict(settings)))  # the JSON form: tuples as lists
    if resume and path.is_file():
        try:
            stored = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"not valid JSON ({exc})", path=path) from exc
        for key, value in wanted.items():
            if key in stored and stored[key] != value:
                raise InputError(
                    f"cannot resume with {key}={value!r}: the rows there were made with {stored[key]!r}",
                    path=path,
                    field=key,
                )
        wanted = {**stored, **wanted}
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(wanted, indent=2) + "\n")
    os.replace(tmp, path)


def run_sweep(
    specs: Sequence[Any],
    fn: Callable[[Any], dict[str, Any]],
    *,
    spec_key: Callable[[Any], Hashable],
    row_key: Callable[[dict[str, Any]], Hashable],
    failed_row: Callable[[Any, TaskFailure], dict[str, Any]],
    executor: Executor | str = "local",
    workers: int = 1,
    ray_address: str | None = None,
    out_dir: str | Path | None = None,
    log_name: str = "rows.partial.jsonl",
    settings: Mapping[str, Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    desc: str = "tasks",
    unit: str = "task",
) -> list[dict[str, Any]]:
    """Run ``fn`` on every spec (skipping those already logged when resuming); rows in spec order.

    Args:
        specs: the sweep, in the order its rows are returned.
        fn: a module-level function ``spec -> row`` (a JSON-ready dict).
        spec_key, row_key: the identity of a spec and of the row it gives (equal for the pair).
        failed_row: the row of a spec whose task failed (it gets ``"error"`` set to the reason).
        executor: an :class:`Executor`, or ``local``/``ray`` (made with ``workers``/``ray_address``).
        out_dir: folder of the row log ``log_name`` and ``sweep.json``; None keeps rows in memory only.
        settings: what every row depends on; checked on resume.
        resume: continue from the rows in ``out_dir``.
    """
    if resume and out_dir is None:
        raise InputError("--resume needs the --out folder of the sweep to continue", field="--resume")
    log: RowLog | None = None
    done: dict[Hashable, dict[str, Any]] = {}
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        _check_settings(out / "sweep.json", settings or {}, resume)
        log = RowLog(out / log_name, resume=resume)
        for row in log.rows:  # a later row of the same spec (a retried failure) replaces the earlier
            done[row_key(row)] = row
    wanted = {spec_key(s) for s in specs}
    done = {k: r for k, r in done.items() if k in wanted and ERROR_KEY not in r}
    todo = [s for s in specs if spec_key(s) not in done]
    new: dict[Hashable, dict[str, Any]] = {}
    ex, owned = (None, False) if not todo else as_executor(executor, workers=workers, ray_address=ray_address)
    try:
        if ex is not None:
            for outcome in ex.map_unordered(
                fn, todo, progress=progress, desc=desc, unit=unit, initial=len(done), total=len(specs)
            ):
                if outcome.ok:
                    row = outcome.result
                else:
                    assert outcome.failure is not None
                    row = failed_row(outcome.spec, outcome.failure)
                    row[ERROR_KEY] = outcome.failure.reason
                new[spec_key(outcome.spec)] = row
                if log is not None:
                    log.append(row)
    finally:
        if owned and ex is not None:
            ex.close()
        if log is not None:
            log.close()
    rows = {**done, **new}
    return [rows[spec_key(s)] for s in specs]
