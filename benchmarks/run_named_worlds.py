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
import os


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", help="model, classic, oracle, lidar or blind")
    ap.add_argument("worlds", nargs="+", help="STYLE-SPLIT-SEED names, as in a benchmark's episodes.jsonl")
    ap.add_argument("--model", default="default")
    ap.add_argument("--max-time", type=float, default=120.0)
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    perception = make_perception(a.mode, rig, model=a.model, threads=1)
    for name in a.worlds:
        style, split, seed = name.rsplit("-", 2)
        world = generate_world(style, int(seed), split)
        res = run_world(world, rig, a.mode, max_time_s=a.max_time, seed=int(seed), record_every=0,
                        perception=perception)  # fmt: skip
        s = res.summary()
        keep = ("success", "collision", "failure_cause", "collided_with", "time_s", "spl", "min_clearance_m")
        print(json.dumps({"world": world.name, "mode": a.mode, **{k: s[k] for k in keep}}), flush=True)


if __name__ == "__main__":
    main()
