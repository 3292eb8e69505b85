"""Run named generated worlds in one mode, each exactly as `floorline bench navigation` runs it (the
world from its style, split and seed; the episode seed is the world seed; 120 s), and print one JSON
line per episode. For showing a change on the worlds where a benchmark failed: this reports, it does
not choose. Run it against older code by putting that checkout's src first:

    python benchmarks/run_named_worlds.py oracle field-test-22231 office-test-22240
    PYTHONPATH=/path/to/old/checkout/src python benchmarks/run_named_worlds.py oracle field-test-22231
"""

from __future__ import annotations

import argparse
import json


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", help="model, classic, oracle, lidar or blind")
    ap.add_argument("worlds", nargs="+", help="STYLE-SPLIT-SEED names, as in a benchmark's episodes.jsonl")
    ap.add_argument("--model", default="default")
    ap.add_argument("--max-time", type=float, default=120.0)
    a = ap.parse_args()
    from floorline.bench.navigation import EpisodeSpec, run_spec

    keep = ("success", "collision", "failure_cause", "collided_with", "time_s", "spl", "min_clearance_m")
    for k, name in enumerate(a.worlds):
        style, split, seed = name.rsplit("-", 2)
        # the benchmark's own episode: world from (style, seed, split), episode seed = world seed
        row = run_spec(EpisodeSpec(k, style, int(seed), a.mode, a.model, a.max_time, None, split))
        print(
            json.dumps({"world": row["world"], "mode": a.mode, **{key: row[key] for key in keep}}), flush=True
        )


if __name__ == "__main__":
    main()
