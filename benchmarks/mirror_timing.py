"""Time the bundled model's deployed step with and without mirror averaging (round 29).

Times ``predict`` (the mask) and ``predict_with_confidence`` (mask and P(drivable), what ``model``
mode calls each frame) with ``floorline.bench.segmentation_timing.time_segmenter`` (640x480 frames of
seeded noise, batch 1), for onnxruntime with 1 and 2 intra-op threads. Run it with nothing else on
the machine.

    PYTHONPATH=src python benchmarks/mirror_timing.py --n 200 --out benchmarks/results/mirror-timing-r29.json
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

from _pool import write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="default")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    from types import SimpleNamespace

    from floorline.bench.segmentation_timing import time_segmenter
    from floorline.segmentation.runtime import load_segmenter

    rows = []
    for threads in (1, 2):
        for mirror in (False, True):
            seg = load_segmenter(a.model, threads=threads, mirror=mirror)
            for call in ("predict", "predict_with_confidence"):
                # time_segmenter times ``predict``; this stand-in points it at the call being timed
                timed = SimpleNamespace(predict=getattr(seg, call))
                row = {"threads": threads, "mirror": mirror, "call": call,
                       **time_segmenter(timed, n=a.n, warmup=5)}  # fmt: skip
                rows.append(row)
                print(row, flush=True)
    write_json(a.out, {"model": a.model, "machine": platform.processor() or platform.machine(),
                       "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows})  # fmt: skip


if __name__ == "__main__":
    main()
