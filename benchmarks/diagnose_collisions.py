"""Rerun a navigation benchmark's collision episodes and name what each one touched (the referee's
``collided_with``), for the report's breakdown by object kind. Episodes depend on simulated time only,
so a rerun on the same code reproduces the benchmark's episode; the script checks that it did.

    python benchmarks/diagnose_collisions.py runs/bench-r4 --modes lidar,oracle --workers 2 \
        --out benchmarks/results/bench-r4-collisions.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _pool import write_json


def _one(args: tuple[dict, dict]) -> dict:
    from floorline.bench.navigation import EpisodeSpec, run_spec

    row, sweep = args
    spec = EpisodeSpec(row["index"], row["style"], sweep["seed"] + row["index"], row["mode"], sweep["model"],
                       sweep["max_time_s"], None, row.get("split", "test"))  # fmt: skip
    again = run_spec(spec)
    return {"world": row["world"], "mode": row["mode"], "cause": row["failure_cause"],
            "reproduced": again["collision"] == row["collision"] and again["time_s"] == row["time_s"],
            "collided_with": again.get("collided_with")}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--modes", default="lidar,oracle")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    sweep = json.loads((a.run / "sweep.json").read_text())
    modes = a.modes.split(",")
    rows = [json.loads(line) for line in (a.run / "episodes.jsonl").read_text().splitlines() if line.strip()]
    todo = [(r, sweep) for r in rows if r["mode"] in modes and r["collision"]]
    with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as pool:
        found = list(pool.map(_one, todo))
    for f in found:
        print(json.dumps(f), flush=True)
    kinds = {
        m: Counter((f["collided_with"] or "?").split(" #")[0] for f in found if f["mode"] == m) for m in modes
    }
    out = {"run": str(a.run), "episodes": found, "by_kind": {m: dict(c) for m, c in kinds.items()}}
    print(json.dumps(out["by_kind"], indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
