"""Time the bundled model's deployed step with and without mirror averaging (round 29).

Times ``predict`` (the mask) and ``predict_with_confidence`` (mask and P(drivable), what ``model``
mode calls each frame) on 640x480 frames with seeded noise (a network costs the same on any content), for
onnxruntime with 1 and 2 intra-op threads. Run it with nothing else on the machine.

    PYTHONPATH=src python benchmarks/mirror_timing.py --n 200 --out benchmarks/results/mirror-timing-r29.json
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from _pool import write_json


def _time(fn, frames, n: int, warmup: int = 5) -> dict[str, float]:
    for i in range(warmup):
        fn(frames[i % len(frames)])
    t = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(frames[i % len(frames)])
        t[i] = (time.perf_counter() - t0) * 1e3
    return {"median_ms": float(np.median(t)), "p95_ms": float(np.percentile(t, 95)), "n": n}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="default")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    from floorline.segmentation.runtime import load_segmenter

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8) for _ in range(4)]
    rows = []
    for threads in (1, 2):
        for mirror in (False, True):
            seg = load_segmenter(a.model, threads=threads, mirror=mirror)
            for call in ("predict", "predict_with_confidence"):
                row = {"threads": threads, "mirror": mirror, "call": call,
                       **_time(getattr(seg, call), frames, a.n)}  # fmt: skip
                rows.append(row)
                print(row, flush=True)
    write_json(a.out, {"model": a.model, "machine": platform.processor() or platform.machine(),
                       "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows})  # fmt: skip


if __name__ == "__main__":
    main()
