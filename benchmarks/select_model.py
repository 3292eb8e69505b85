"""Keep a candidate segmentation model only where it beats its base on what driving needs (weak labels).

Reads the JSON of ``compare_models_val.py`` (held-out train-split worlds, weak labels only: ground
truth never selects). Since round 10 the rule is about the rays the map is built from
(``floorline.perception.column_agreement``), not meanIoU alone, because meanIoU hardly sees a pole:

- the candidate misses fewer near obstacle columns (``miss_rate``) than the base;
- its false near obstacles (``false_near_rate``) rise by at most 10 % of the base's;
- its meanIoU falls by at most 0.002.

Exit 0 when the candidate is kept, 1 when not; one line on stderr says why.

    python benchmarks/select_model.py data/r9/selection.json default data/r9/refresh/model.onnx
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: The guards, fixed before any round-10 candidate was scored on columns (see BENCHMARKS.md).
FALSE_NEAR_RISE = 1.10
MIOU_DROP = 0.002


def keep(base: dict, cand: dict) -> tuple[bool, str]:
    """(kept, reason) for two ``models`` entries of ``compare_models_val.py``'s JSON."""
    checks = [
        (
            cand["miss_rate"] < base["miss_rate"],
            f"miss rate {cand['miss_rate']:.4f} vs {base['miss_rate']:.4f}",
        ),
        (
            cand["false_near_rate"] <= FALSE_NEAR_RISE * base["false_near_rate"],
            f"false-near rate {cand['false_near_rate']:.4f} vs ≤ {FALSE_NEAR_RISE * base['false_near_rate']:.4f}",
        ),
        (
            cand["miou"] >= base["miou"] - MIOU_DROP,
            f"meanIoU {cand['miou']:.4f} vs ≥ {base['miou'] - MIOU_DROP:.4f}",
        ),
    ]
    failed = [why for ok, why in checks if not ok]
    if failed:
        return False, "; ".join(failed)
    return True, "; ".join(why for _, why in checks)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("selection", type=Path)
    ap.add_argument("base")
    ap.add_argument("candidate")
    a = ap.parse_args()
    models = json.loads(a.selection.read_text())["models"]
    kept, why = keep(models[a.base], models[a.candidate])
    print(f"{'kept' if kept else 'not kept'}: {why}", file=sys.stderr)
    sys.exit(0 if kept else 1)


if __name__ == "__main__":
    main()
