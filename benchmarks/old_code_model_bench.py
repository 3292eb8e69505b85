"""The round-1 code (commit ac0dd61) with its bundled model on the non-field worlds of a navigation
benchmark (test split, seeds SEED + i, styles office/home/corridor/field in turn; round 1 has no
field style). Each episode is the benchmark's: the same world, the same sensor seed, the same limit.

Run it against a checkout of that commit:

    git worktree add /tmp/old ac0dd61
    PYTHONPATH=/tmp/old/src MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa \
        .venv/bin/python benchmarks/old_code_model_bench.py OUT.json [SEED EPISODES MAX_TIME_S]

    (round 3: 20000 24 90, benchmarks/results/old-code-model-r3-worlds.json;
     round 4: 21000 60 120, benchmarks/results/old-code-model-r4-worlds.json)
"""

import json
import multiprocessing as mp
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

STY = ("office", "home", "corridor", "field")


SEED, EPISODES, MAX_TIME = (
    (int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])) if len(sys.argv) > 4 else (20000, 24, 90.0)
)


def run(i):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style = STY[i % 4]
    w = generate_world(style, SEED + i, "test")
    r = run_world(w, RigConfig(), "model", model="default", max_time_s=MAX_TIME, seed=SEED + i, threads=1)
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
    idx = [i for i in range(EPISODES) if i % 4 != 3]
    rows = []
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        for f in as_completed([pool.submit(run, i) for i in idx]):
            rows.append(f.result())
            print(json.dumps(rows[-1]), flush=True)
    json.dump(sorted(rows, key=lambda r: r["index"]), open(sys.argv[1], "w"), indent=1)
