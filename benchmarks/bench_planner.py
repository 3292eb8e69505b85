"""Planner timing (issue 4, item 8): per-stage times of the local planning cycle, beside a cold
Apollo-style OSQP solve. See ``floorline.bench.planner_timing`` for the scene and what is timed.

Usage: ``.venv/bin/python benchmarks/bench_planner.py [--cycles 200] [--seed 0] [--no-write]``.
Prints one JSON object on stdout and writes the "## Planner" section of BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from floorline.bench.planner_timing import markdown_section, run_planner_benchmark, write_section


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "BENCHMARKS.md")
    ap.add_argument("--no-write", action="store_true", help="print only, leave BENCHMARKS.md alone")
    args = ap.parse_args(argv)
    result = run_planner_benchmark(cycles=args.cycles, seed=args.seed)
    command = ".venv/bin/python benchmarks/bench_planner.py" + (
        f" --cycles {args.cycles}" if args.cycles != 200 else ""
    )
    section = markdown_section(result, command)
    if not args.no_write:
        write_section(args.out, section)
    print(section, file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
