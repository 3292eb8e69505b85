"""Markdown tables of one `floorline bench navigation` run, for BENCHMARKS.md: per mode (the CLI's own
``markdown_table``), by style, by the kind each collision touched, and the failures that were not
collisions; with ``--site``, the per-world table of a ``--protocol site`` run. Reads only the run's summary.json and episodes.jsonl.

    python benchmarks/navigation_tables.py runs/bench-r6
    python benchmarks/navigation_tables.py runs/bench-r6-site --site
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

STYLE_ORDER = ("office", "home", "corridor", "field")
SITE_MODES = ("zero-shot", "model", "oracle", "lidar")


def _kind(collided_with: str) -> str:
    # "mesh:rock_2 #23" -> "mesh:rock"; "sphere #6" -> "sphere"; "wall" -> "wall"
    return collided_with.split(" #")[0].split("_")[0]


def bench_tables(summary: dict, rows: list[dict]) -> str:
    from floorline.bench.navigation import markdown_table

    out = [markdown_table(summary)]
    styles = sorted({r["style"] for r in rows}, key=lambda s: STYLE_ORDER.index(s) if s in STYLE_ORDER else 9)
    out += ["", "| mode | " + " | ".join(styles) + " |", "|---|" + "---|" * len(styles)]
    for m in summary["per_mode"]:
        won = Counter(r["style"] for r in rows if r["mode"] == m and r["success"])
        n = Counter(r["style"] for r in rows if r["mode"] == m)
        out.append(f"| {m} | " + " | ".join(f"{won[s]}/{n[s]}" for s in styles) + " |")
    kinds: dict[str, Counter] = defaultdict(Counter)
    for r in rows:
        if r.get("collided_with"):
            kinds[r["mode"]][_kind(r["collided_with"])] += 1
    allk = sorted({k for c in kinds.values() for k in c})
    out += ["", "| mode | collisions | " + " | ".join(allk) + " |", "|---|---|" + "---|" * len(allk)]
    for m in summary["per_mode"]:
        out.append(f"| {m} | {sum(kinds[m].values())} | " + " | ".join(str(kinds[m][k]) for k in allk) + " |")
    other = [r for r in rows if not r["success"] and not r.get("collision")]
    if other:
        out += ["", "Failures that were not collisions:", ""]
        out += [f"- {r['mode']} {r['world']}: {r['failure_cause']}, {r['time_s']} s"
                + (f" ({r['abort_reason']})" if r.get("abort_reason") else "") for r in other]  # fmt: skip
    return "\n".join(out)


def _cell(r: dict | None) -> str:
    if r is None:
        return "–"
    if r["success"]:
        return "success"
    if r.get("collision"):
        return f"collision ({_kind(r['collided_with'] or 'unknown')})"
    return r["failure_cause"] or "failure"


def site_table(rows: list[dict]) -> str:
    by: dict[str, dict[str, dict]] = defaultdict(dict)
    for r in rows:
        by[r["world"]][r["mode"]] = r
    out = [
        "| world | zero-shot `model` | site-adapted `model` | `oracle` | `lidar` | adapted meanIoU gain "
        "(weak labels / ground truth) |",
        "|---|---|---|---|---|---|",
    ]
    for w in sorted(by, key=lambda w: int(w.rsplit("-", 1)[-1])):
        a = by[w].get("model", {}).get("adapt") or {}
        gain = f"{a['gain_labels']:+.3f} / {a['gain_gt']:+.3f}" if "gain_labels" in a else "–"
        out.append(f"| {w} | " + " | ".join(_cell(by[w].get(m)) for m in SITE_MODES) + f" | {gain} |")
    tot = []
    for m in SITE_MODES:
        rs = [by[w][m] for w in by if m in by[w]]
        if rs:
            tot.append(f"{m}: {sum(r['success'] for r in rs)} / {len(rs)} arrive, "
                       f"{sum(bool(r.get('collision')) for r in rs)} collisions, "
                       f"mean SPL {sum(r['spl'] for r in rs) / len(rs):.3f}")  # fmt: skip
    return "\n".join(out + [""] + [f"- {t}" for t in tot])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--site", action="store_true", help="per-world table of a --protocol site run")
    a = ap.parse_args()
    rows = [json.loads(line) for line in (a.run / "episodes.jsonl").read_text().splitlines() if line.strip()]
    if a.site:
        print(site_table(rows))
    else:
        print(bench_tables(json.loads((a.run / "summary.json").read_text()), rows))


if __name__ == "__main__":
    main()
