"""Choose the lidar's obstacle-layer settings on TRAIN-split worlds: denoise on/off and the
thin-obstacle padding (``CostmapConfig.thin_pad_m``; sweep ``r4``), and the log-odds at which denoise
keeps a lone cell (``CostmapConfig.denoise_keep_logodds``; sweep ``r5``).

A planar lidar cuts every object at 0.2 m. Where an object is wider above or below that plane than
at it (a chair's seat over its legs, a lamp's base under its pole), the scan shows a thin return and
the robot meets the object sooner than the map says. Train-split worlds have chairs and tables (thin
legs under a wider seat or top) and, since round 6, pedestal tables and coat stands (a pole on a flat
base below the scan plane; the test split's floor lamps are built the same way). The padding's cost
(narrower gaps) and its benefit both show here. No test-split world takes part.

    python benchmarks/choose_lidar_costmap.py --sweep r4 --worlds 24 --seed 9100 --max-time 90 --workers 2 \
        --out benchmarks/results/lidar-costmap-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r5 --worlds 80 --seed 9300 --max-time 120 --workers 2 \
        --out benchmarks/results/lidar-denoise-keep-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r6 --worlds 40 --seed 9600 --max-time 120 --workers 2 \
        --out benchmarks/results/lidar-pad-r6-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r6b --worlds 40 --seed 9600 --max-time 120 --workers 2 \
        --out benchmarks/results/lidar-pad-r6b-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r8 --worlds 48 --seed 9700 --max-time 120 --workers 2 \
        --out benchmarks/results/lidar-r8-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r8b --worlds 48 --seed 9750 --max-time 120 --workers 2 \
        --out benchmarks/results/lidar-r8b-choice.json
    python benchmarks/choose_lidar_costmap.py --sweep r9 --worlds 48 --seed 9750 --max-time 120 --workers 1 \
        --out benchmarks/results/lidar-r9-check.json

Until round 8 the costmap never passed its log-odds to denoise, so every "keep >= L" variant of
r5 and r6 ran as plain denoise: those rows measured the same setting twice (spread, not an effect).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _pool import best_key, episode_row, run_jobs, tally, write_json

STYLES = ("office", "home", "corridor", "field")
INF = float("inf")
#: (label, denoise_min_group, thin_pad_m, denoise_keep_logodds[, extras]) per sweep (``--sweep``);
#: extras set other LidarPerception attributes: beam_step (every n-th beam of the 0.25° scan; 2 unless
#: given), thin_wall_m and thin_window_m (CostmapConfig's)
SWEEPS = {
    # round 4: denoise and the thin-obstacle padding
    "r4": (("denoise, no pad", 2, 0.0, INF), ("no denoise, no pad", 1, 0.0, INF), ("pad 0.08", 1, 0.08, INF),
           ("pad 0.12", 1, 0.12, INF), ("pad 0.16", 1, 0.16, INF)),
    # round 5: denoise drops a table leg or a chair leg seen in one 5 cm cell, however often it is
    # seen; keep a cell alone once its log-odds has reached a level noise does not reach
    "r5": (("denoise", 2, 0.0, INF), ("denoise, keep >= 2.0", 2, 0.0, 2.0), ("denoise, keep >= 3.0", 2, 0.0, 3.0),
           ("no denoise", 1, 0.0, INF)),
    # round 6: the train split gained pedestal tables and coat stands (a pole on a flat base below the
    # scan plane, as a floor lamp's). Denoise drops a lone pole cell before padding could see it, so
    # the padded variants keep a lone cell once it is credible beyond noise (log-odds 2.0).
    "r6": (("denoise, no pad", 2, 0.0, INF), ("keep >= 2.0, pad 0.10", 2, 0.10, 2.0),
           ("keep >= 2.0, pad 0.16", 2, 0.16, 2.0), ("keep >= 2.0, pad 0.22", 2, 0.22, 2.0),
           ("no denoise, pad 0.16", 1, 0.16, INF)),
    # round 6, second look at the two best of r6 (same worlds): the wider pad without denoise, and
    # one pad wider still
    "r6b": (("no denoise, pad 0.22", 1, 0.22, INF), ("keep >= 2.0, pad 0.28", 2, 0.28, 2.0)),
    # round 8: the keep level now acts (see the module docstring). Round 5's setting, round 7's as it
    # ran (denoise, pad 0.22), and as it was meant (keep >= 2.0); a lower keep; a narrower pad; every
    # beam of the scan (a 2.5 cm pole at 3 m falls between 0.5° beams); no denoise
    "r8": (("denoise, no pad", 2, 0.0, INF), ("denoise, pad 0.22", 2, 0.22, INF),
           ("keep >= 2.0, pad 0.22", 2, 0.22, 2.0), ("keep >= 1.5, pad 0.22", 2, 0.22, 1.5),
           ("keep >= 2.0, pad 0.16", 2, 0.16, 2.0), ("keep >= 2.0, pad 0.22, every beam", 2, 0.22, 2.0, {"beam_step": 1}),
           ("no denoise, pad 0.22", 1, 0.22, INF)),
    # round 8, second look (fresh train worlds): r8's choice stalled where padded lone cells closed a
    # gap: sparse hits on a wall met at a grazing angle, and a chair's legs (each alone in its 0.35 m
    # square, though the seat does not reach past them). Cells by a static wall are the wall; a wider
    # square sees a chair's other legs
    "r8b": (("keep >= 1.5, pad 0.22 (r8)", 2, 0.22, 1.5),
            ("r8, cells within 0.10 m of a wall not thin", 2, 0.22, 1.5, {"thin_wall_m": 0.10}),
            ("r8, within 0.15 m of a wall not thin", 2, 0.22, 1.5, {"thin_wall_m": 0.15}),
            ("r8, wall 0.10 m, square 0.65 m", 2, 0.22, 1.5, {"thin_wall_m": 0.10, "thin_window_m": 0.65}),
            ("r8, wall 0.10 m, square 1.0 m", 2, 0.22, 1.5, {"thin_wall_m": 0.10, "thin_window_m": 1.0})),
    # round 9: the chosen setting again on r8b's worlds, after the stop-distance fix (a robot inside
    # the controller's stop distance stood for good: corridor-train-9752)
    "r9": (("r8b's choice, round 9 code", 2, 0.22, 1.5, {"thin_wall_m": 0.10, "thin_window_m": 0.65}),),
}  # fmt: skip


def run_one(args: tuple[str, int, str, int, float, float, dict, float]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import LidarPerception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, label, group, pad, keep, extras, max_time = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    perception = LidarPerception(rig, beam_step=extras.get("beam_step", 2))
    perception.thin_wall_m = extras.get("thin_wall_m", 0.0)
    perception.thin_window_m = extras.get("thin_window_m", 0.35)
    perception.denoise_min_group = group
    perception.thin_pad_m = pad
    perception.denoise_keep_logodds = keep
    res = run_world(world, rig, "lidar", max_time_s=max_time, seed=seed, perception=perception)
    return episode_row(world.name, label, res)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=24)
    ap.add_argument("--seed", type=int, default=9100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=90.0)
    ap.add_argument("--sweep", choices=sorted(SWEEPS), default="r5")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    variants = SWEEPS[a.sweep]
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, v[0], v[1], v[2], v[3], v[4] if len(v) > 4 else {}, a.max_time)
            for i in range(a.worlds) for v in variants]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {v[0]: tally([r for r in rows if r["variant"] == v[0]]) for v in variants}
    best = best_key(table)
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "sweep": a.sweep, "per_variant": table, "chosen": best,
           "rows": sorted(rows, key=lambda r: (r["variant"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
