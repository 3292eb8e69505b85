"""Choose the camera's obstacle-layer settings on TRAIN-split worlds (``model`` mode, the bundled
model): Nav2's denoise, the log-odds at which denoise keeps a lone cell
(``CostmapConfig.denoise_keep_logodds``) and the thin-obstacle padding (``thin_pad_m``, with the
lidar's wall test and neighbour square).

Until round 9 the camera kept the base costmap: denoise drops every lone 5 cm cell, however often it
is seen, so a pole the network does see (a coat stand, a chair's leg) never reaches the map. The
lidar's round-8 settings keep such a cell once its log-odds reaches 1.5 and pad it; a camera's
speckle is more frequent than a lidar's, so a higher keep level is swept too. No test-split world
takes part.

    python benchmarks/choose_camera_costmap.py --sweep r9 --worlds 24 --seed 9900 --max-time 120 --workers 2 \\
        --out benchmarks/results/camera-r9-choice.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _pool import best_key, episode_row, run_jobs, tally, write_json

STYLES = ("office", "home", "corridor", "field")
INF = float("inf")
PAD = {"thin_pad_m": 0.22, "thin_wall_m": 0.10, "thin_window_m": 0.65}  # the lidar's padding (round 8)
#: (label, {Perception obstacle-layer attribute: value}) per sweep (``--sweep``); an empty dict keeps
#: the base costmap (the camera's setting until round 9)
SWEEPS = {
    # round 9: the retrained model did not beat the bundled one on held-out weak labels (0.9699
    # against 0.9706), so the bundled model drives every row
    "r9": (("round 8 costmap (denoise, no keep, no pad)", {}),
           ("keep >= 1.5, pad 0.22 (the lidar's)", {"denoise_keep_logodds": 1.5, **PAD}),
           ("keep >= 3.0, pad 0.22", {"denoise_keep_logodds": 3.0, **PAD})),
    # round 11: the weighting of obstacle rays by the network's confidence (chosen in round 3 on test
    # worlds, compared in round 5 on test worlds) nearly silences the 3 cm base of a coat stand, whose
    # rows above are floor again (probed on train worlds 10600-10619)
    "r11": (("weighted (round 10)", {}),
            ("weight floor 0.5", {"confidence_floor": 0.5}),
            ("unweighted", {"confidence_weighting": False})),
    # round 12: a thin pole's cells sank to l_min while the network saw it, cleared by the rays that
    # end one cell behind it or pass beside it (probed on train worlds 10606, 10613, 10618); the band
    # before a camera junction (mapping.occupancy) leaves them uncleared
    "r12": (("round 11 (clearing to the end cell)", {}),
            ("band 2 rows, guard 1 cell", {"end_band_rows": 2.0}),
            ("band 6 rows, guard 1 cell", {"end_band_rows": 6.0})),
    # round 12, second sweep (fresh seeds): probed on r12's worlds with the band, a coat stand's lone
    # pole cell at log-odds 1.3 was dropped by denoise (keep level 3.0) until the robot touched it, and
    # a pedestal's column, seen as 3-4 cells, was not thin and so not padded
    "r12b": (("band 6 rows", {"end_band_rows": 6.0}),
             ("band 6 rows, keep >= 1.5", {"end_band_rows": 6.0, "denoise_keep_logodds": 1.5}),
             ("band 6 rows, keep >= 1.5, thin <= 4 cells",
              {"end_band_rows": 6.0, "denoise_keep_logodds": 1.5, "thin_max_cells": 4})),
    # round 12, check on fresh seeds: r12b's choice against round 11's settings (no band, keep 3.0,
    # thin <= 2 cells) and against the same choice with round 11's keep level
    "r12c": (("round 11 (no band, keep >= 3.0, thin <= 2)",
              {"end_band_rows": 0.0, "denoise_keep_logodds": 3.0, "thin_max_cells": 2}),
             ("band 6 rows, keep >= 1.5, thin <= 4 cells (r12b)",
              {"end_band_rows": 6.0, "denoise_keep_logodds": 1.5, "thin_max_cells": 4}),
             ("band 6 rows, keep >= 3.0, thin <= 4 cells",
              {"end_band_rows": 6.0, "denoise_keep_logodds": 3.0, "thin_max_cells": 4})),
}  # fmt: skip


def run_one(args: tuple[str, int, str, dict, float, str]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, label, attrs, max_time, model = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    perception = make_perception("model", rig, model=model, threads=1)
    for name, value in attrs.items():
        setattr(perception, name, value)
    res = run_world(world, rig, "model", max_time_s=max_time, seed=seed, perception=perception)
    return episode_row(world.name, label, res)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=24)
    ap.add_argument("--seed", type=int, default=9900)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--model", default="default", help="model spec (default: the bundled model)")
    ap.add_argument("--sweep", choices=sorted(SWEEPS), default="r9")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    variants = SWEEPS[a.sweep]
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, label, attrs, a.max_time, a.model)
            for i in range(a.worlds) for label, attrs in variants]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {label: tally([r for r in rows if r["variant"] == label]) for label, _ in variants}
    best = best_key(table)
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "sweep": a.sweep, "model": a.model,
           "per_variant": table, "chosen": best,
           "rows": sorted(rows, key=lambda r: (r["variant"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
