"""Shared plumbing of the benchmark scripts: run jobs in spawned processes, write a JSON result."""

from __future__ import annotations

import json
import multiprocessing as mp
from collections import Counter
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


def episode_row(world_name: str, variant: str, res: Any) -> dict:
    """One sweep episode as a JSON row: the world, the variant and the ``EpisodeResult``'s outcome."""
    return {"world": world_name, "variant": variant, "success": res.success, "collision": res.collision,
            "cause": res.failure_cause, "spl": res.spl, "time_s": res.time_s,
            "collided_with": res.collided_with, "min_clearance_m": res.min_clearance_m}  # fmt: skip


def tally(rows: list[dict]) -> dict:
    """One candidate's episodes: arrivals, collisions, mean SPL (3 decimals), failure causes and the
    kinds collided with (``collided_with`` without its index)."""
    return {"episodes": len(rows), "success": sum(r["success"] for r in rows),
            "collisions": sum(r["collision"] for r in rows),
            "spl": round(sum(r["spl"] for r in rows) / len(rows), 3),
            "causes": dict(Counter(r["cause"] for r in rows if r["cause"])),
            "collided_with": dict(Counter((r["collided_with"] or "").split(" #")[0]
                                          for r in rows if r["collision"]))}  # fmt: skip


def best_key(table: dict) -> Any:
    """The candidate the train-split sweeps choose: most arrivals, then fewest collisions, then SPL."""
    return max(table, key=lambda k: (table[k]["success"], -table[k]["collisions"], table[k]["spl"]))
