"""Shared plumbing of the benchmark scripts: run jobs in spawned processes, write a JSON result."""

from __future__ import annotations

import json
import multiprocessing as mp
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any


def run_jobs(fn: Callable[[Any], dict], jobs: Iterable[Any], workers: int) -> list[dict]:
    """``fn(job)`` for every job in ``workers`` spawned processes (each episode owns its renderer);
    each row is printed as one JSON line as it finishes, so a long sweep shows its progress."""
    rows: list[dict] = []
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        for f in as_completed([pool.submit(fn, j) for j in jobs]):
            rows.append(f.result())
            print(json.dumps(rows[-1]), flush=True)
    return rows


def write_json(path: Path | None, obj: Any) -> None:
    """Write ``obj`` as indented JSON through floorline's atomic writer (nothing when ``path`` is None)."""
    if path is None:
        return
    from floorline.io.outputs import atomic_write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(obj, indent=1))
