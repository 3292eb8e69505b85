"""Throughput of the executors: navigation episodes per minute and collected frames per second, the
local process pool against Ray, at the same number of workers on this machine.

    MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa nice -n 10 python benchmarks/executors_throughput.py \\
        --workers 2 --episodes 8 --max-time 10 --worlds 6 --frames-per-world 5 --repeats 2

Per back end and repeat: ``bench navigation``'s sweep (``lidar`` mode, unseen test worlds, episodes of at
most ``--max-time`` simulated seconds) and a sharded ``collect`` of ``--worlds`` generated worlds
(default rig, 640×480). The clock runs from the executor being ready to the last row written or the
last shard merged: it includes starting the worker processes and their imports on both back ends, not
Ray's own start-up (``ray.init``, a cluster is started once), which is printed separately. Repeats
alternate the back ends so that a busy moment of a shared machine does not land on one of them only;
the table gives the median. Ray's figure is also given as a fraction of local.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any


def episodes_per_min(ex: Any, episodes: int, max_time: float) -> float:
    from floorline.bench.navigation import run_benchmark

    t0 = time.perf_counter()
    result = run_benchmark(episodes, 0, ["lidar"], executor=ex, max_time_s=max_time, progress=False)
    seconds = time.perf_counter() - t0
    assert len(result["rows"]) == episodes and not any("error" in r for r in result["rows"])
    return 60.0 * episodes / seconds


def frames_per_s(ex: Any, worlds: list[Any], frames_per_world: int, out: Path) -> float:
    from floorline.collect import collect
    from floorline.rig import RigConfig

    t0 = time.perf_counter()
    res = collect(worlds, RigConfig(), out, frames_per_world=frames_per_world, split="test", progress=False,
                  executor=ex)  # fmt: skip
    seconds = time.perf_counter() - t0
    assert not res.failed and res.written == len(worlds) * frames_per_world
    return res.written / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--max-time", type=float, default=10.0, help="Simulated seconds per episode at most.")
    ap.add_argument("--worlds", type=int, default=6)
    ap.add_argument("--frames-per-world", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", dest="json_path", type=Path, default=None, help="Also write the figures here.")
    args = ap.parse_args()

    import ray

    from floorline.collect import generate_worlds
    from floorline.executors import LocalExecutor, RayExecutor

    worlds = [w for w, _ in generate_worlds(args.worlds, "mixed", 0, "test")]
    t0 = time.perf_counter()
    ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    ray_init_s = time.perf_counter() - t0
    figures: dict[str, dict[str, list[float]]] = {
        b: {"episodes_per_min": [], "frames_per_s": []} for b in ("local", "ray")
    }
    with tempfile.TemporaryDirectory(prefix="floorline-exec-bench-") as tmp:
        for rep in range(args.repeats):
            for backend in ("local", "ray") if rep % 2 == 0 else ("ray", "local"):
                # a fresh executor each time: both pay their worker start-up in every measurement
                ex = LocalExecutor(args.workers) if backend == "local" else RayExecutor()
                with ex:
                    epm = episodes_per_min(ex, args.episodes, args.max_time)
                    fps = frames_per_s(ex, worlds, args.frames_per_world, Path(tmp) / f"{backend}-{rep}")
                figures[backend]["episodes_per_min"].append(epm)
                figures[backend]["frames_per_s"].append(fps)
                print(f"repeat {rep + 1} {backend}: {epm:.1f} episodes/min, {fps:.2f} frames/s", flush=True)
    ray.shutdown()
    med = {b: {k: statistics.median(v) for k, v in f.items()} for b, f in figures.items()}
    print(f"\nray.init: {ray_init_s:.1f} s (once per cluster, not in the figures)")
    print(f"\n| back end ({args.workers} workers) | episodes / min (lidar, ≤ {args.max_time:g} s) | "
          f"frames / s collected (640×480) |")  # fmt: skip
    print("|---|---|---|")
    for b in ("local", "ray"):
        print(f"| {b} | {med[b]['episodes_per_min']:.1f} | {med[b]['frames_per_s']:.2f} |")
    ratio = {k: med["ray"][k] / med["local"][k] for k in med["local"]}
    print(f"| ray / local | {ratio['episodes_per_min']:.0%} | {ratio['frames_per_s']:.0%} |")
    if args.json_path is not None:
        args.json_path.write_text(
            json.dumps(
                {
                    "args": vars(args) | {"json_path": None},
                    "ray_init_s": ray_init_s,
                    "runs": figures,
                    "median": med,
                    "ray_over_local": ratio,
                },
                indent=2,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
