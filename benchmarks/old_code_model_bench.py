"""The round-1 code (commit ac0dd61) with its bundled model on the non-field worlds of the round-3
navigation benchmark (test split, seeds 20000 + i, styles office/home/corridor/field in turn).

Run it against a checkout of that commit:

    git worktree add /tmp/old ac0dd61
    PYTHONPATH=/tmp/old/src MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa \
        .venv/bin/python benchmarks/old_code_model_bench.py benchmarks/results/old-code-model-r3-worlds.json
"""

import json
import multiprocessing as mp
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

STY = ("office", "home", "corridor", "field")


def run(i):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style = STY[i % 4]
    w = generate_world(style, 20000 + i, "test")
    r = run_world(w, RigConfig(), "model", model="default", max_time_s=90.0, seed=20000 + i, threads=1)
    s = r.summary()
    return {
        "index": i,
        "world": w.name,
        "success": s["success"],
        "collision": s["collision"],
        "spl": s["spl"],
        "time_s": s["time_s"],
    }


if __name__ == "__main__":
    idx = [i for i in range(24) if i % 4 != 3]
    rows = []
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        for f in as_completed([pool.submit(run, i) for i in idx]):
            rows.append(f.result())
            print(json.dumps(rows[-1]), flush=True)
    json.dump(sorted(rows, key=lambda r: r["index"]), open(sys.argv[1], "w"), indent=1)
