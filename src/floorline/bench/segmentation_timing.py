"""Run time of a segmenter per camera frame (DESIGN §6).

``time_segmenter(segmenter, n=20, warmup=3)`` times ``segmenter.predict`` on 640×480 RGB frames,
batch 1: the whole deployed step (resize to the network, the network, upsampling, argmax). The
thread count is the segmenter's own (``runtime.load_segmenter(..., threads=2)`` sets onnxruntime's
intra-op threads, or ``torch.set_num_threads``). The frames are seeded random noise, a few distinct
ones cycled so no cache holds a single answer; a convolutional network's cost does not depend on
the content.
"""

from __future__ import annotations

import time

import numpy as np

from floorline.errors import InputError

FRAME_SIZE = (640, 480)  # (width, height), pixels


def time_segmenter(
    segmenter,
    n: int = 20,
    warmup: int = 3,
    size: tuple[int, int] = FRAME_SIZE,
    seed: int = 0,
) -> dict[str, float]:
    """Median and 95th-percentile milliseconds per ``predict`` over ``n`` timed runs after ``warmup``.

    Returns ``{"median_ms", "p95_ms", "mean_ms", "min_ms", "n"}``.
    """
    if n < 1 or warmup < 0:
        raise InputError(f"need n >= 1 and warmup >= 0, got n={n}, warmup={warmup}", field="n")
    w, h = (int(v) for v in size)
    rng = np.random.default_rng(seed)
    frames = [rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8) for _ in range(min(4, n + warmup))]
    for i in range(warmup):
        segmenter.predict(frames[i % len(frames)])
    times = np.empty(n)
    for i in range(n):
        frame = frames[i % len(frames)]
        t0 = time.perf_counter()
        segmenter.predict(frame)
        times[i] = time.perf_counter() - t0
    ms = times * 1e3
    return {
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "mean_ms": float(np.mean(ms)),
        "min_ms": float(np.min(ms)),
        "n": int(n),
    }
