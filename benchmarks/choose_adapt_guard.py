"""Choose ``AdaptConfig.floor_guard`` on TRAIN-split worlds with the site protocol (round 28).

Why: round 27's site protocol (BENCHMARKS.md) found every lamp collision of the site-adapted model
to be the robot meeting the lamp's base disc, below the lidar's scan plane, which the site's weak
labels call floor; the unadapted model had none there. ``labeling.floor_guard`` ignores near-obstacle
floor whose colour the frame's other floor lacks instead of teaching it as floor.

Per train-split world (styles in turn from ``--seed``), exactly as ``bench navigation --protocol
site`` does for ``model``: the site is the world with its clutter re-arranged
(``rearrange_clutter(world, seed + 7919)``), ``adapt_site`` collects there for ``--minutes`` of robot
time and fine-tunes the bundled model (seed = the world's seed), and the adapted model drives the
original arrangement. The two variants differ in ``floor_guard`` alone.

The rule, written before the run: the guard becomes ``AdaptConfig``'s default if, over the worlds, it
wins at least as many worlds as it loses (arrival against no arrival) **and** collides no more often;
otherwise the default stays off.

    python benchmarks/choose_adapt_guard.py --worlds 12 --seed 12448 --workers 2 \\
        --out benchmarks/results/adapt-guard-r28-choice.json --work /tmp/adapt-guard
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from _pool import episode_row, run_jobs, tally, write_json

STYLES = ("office", "home", "corridor", "field")
VARIANTS = (("guard off (round 27)", False), ("floor guard", True))


def run_one(args: tuple[str, int, str, bool, float, float, str]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.adapt import AdaptConfig, adapt_site
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world
    from floorline.worlds.rearrange import rearrange_clutter
    from floorline.worlds.schema import save_world

    style, seed, label, guard, minutes, max_time, work = args
    world = generate_world(style, seed, "train")
    site = rearrange_clutter(world, seed=seed + 7919)
    base = Path(work) / ("guard" if guard else "off")
    base.mkdir(parents=True, exist_ok=True)
    site_path = save_world(site, base / f"{world.name}-site.yaml")
    out = base / world.name
    cfg = AdaptConfig(minutes=minutes, base="default", seed=seed, floor_guard=guard, threads=1)
    report = adapt_site(site_path, out, config=cfg, progress=False, resume=out.exists())
    rig = RigConfig()
    perception = make_perception("model", rig, model=report.onnx, threads=1)
    res = run_world(world, rig, "model", max_time_s=max_time, seed=seed, perception=perception)
    row = episode_row(world.name, label, res)
    row["gain_labels"] = report.gain_labels
    row["gain_gt"] = report.gain_gt
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=12)
    ap.add_argument("--seed", type=int, default=12448)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--minutes", type=float, default=2.0, help="adaptation robot time (the site bench's)")
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--work", type=Path, default=Path("adapt-guard-runs"))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    jobs = [(STYLES[i % len(STYLES)], a.seed + i, label, guard, a.minutes, a.max_time, str(a.work))
            for i in range(a.worlds) for label, guard in VARIANTS]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {label: tally([r for r in rows if r["variant"] == label]) for label, _ in VARIANTS}
    off, on = (label for label, _ in VARIANTS)
    by = {(r["world"], r["variant"]): r for r in rows}
    worlds = sorted({r["world"] for r in rows})
    won = [w for w in worlds if by[(w, on)]["success"] and not by[(w, off)]["success"]]
    lost = [w for w in worlds if by[(w, off)]["success"] and not by[(w, on)]["success"]]
    keep = len(won) >= len(lost) and table[on]["collisions"] <= table[off]["collisions"]
    result = {"rule": "guard if won >= lost and collisions <= off's", "table": table, "won": won,
              "lost": lost, "chosen": on if keep else off, "rows": sorted(rows, key=lambda r: (r["world"], r["variant"])),
              "seeds": [a.seed, a.seed + a.worlds - 1], "split": "train", "minutes": a.minutes}  # fmt: skip
    for label, t in table.items():
        print(f"{label:22s} {t}")
    print("won", won, "lost", lost, "->", result["chosen"])
    write_json(a.out, result)


if __name__ == "__main__":
    main()
