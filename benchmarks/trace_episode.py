"""Drive one episode again and print what the stack did: its events, what it touched and the map
there, and the last cycles and commands (BENCHMARKS.md round 30's readings of lidar failures on
train-split worlds). Ground truth is read for this report only; nothing is chosen on it.

    PYTHONPATH=src python benchmarks/trace_episode.py office-train-12940 lidar
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser()
    ap.add_argument("world", help="STYLE-SPLIT-SEED, e.g. office-train-12940")
    ap.add_argument("mode", nargs="?", default="lidar")
    ap.add_argument("--cycles", type=int, default=25, help="how many of the last cycles to print")
    a = ap.parse_args()
    from diagnose_pole_hits import drive_again  # this folder, beside this script

    world, runner, res, pose = drive_again(a.world, a.mode)
    print(
        a.world, a.mode, "success", res.success, "hit", res.collided_with, "t", res.time_s, res.failure_cause
    )
    for e in res.events:
        print("  ", e)
    cm = runner.stack.costmap
    hit = res.collided_with
    if hit and "#" in hit:
        ob = world.obstacles[int(hit.split("#")[1])]
        centre = np.asarray(ob.pose[:2], dtype=float)
        cells = cm.credible_points()
        d = np.hypot(*(cells - centre).T) if len(cells) else np.array([np.inf])
        to_centre = float(np.hypot(*(pose[:2] - centre)))
        print(f"object {ob.shape} {ob.size}: robot centre to its centre {to_centre:.3f} m, nearest credible "
              f"cell {d.min():.3f} m, {int((d < 0.3).sum())} cells within 0.3 m")  # fmt: skip
    last = float(cm.clearance(pose[:2])[0])
    print(
        f"costmap clearance at the last pose {last:.3f} m (lethal radius {cm.config.lethal_radius_m:.3f} m)"
    )
    for cr in res.cycles[-a.cycles :]:
        clear = cm.clearance(np.array(cr.pose[:2]))[0]
        print(f"t={cr.t:6.2f} pose=({cr.pose[0]:.2f}, {cr.pose[1]:.2f}, {cr.pose[2]:.2f}) state={cr.step.state} "
              f"behaviour={cr.step.behavior} plan={cr.step.plan_status} clearance={clear:.3f} "
              f"plan clearance={cr.plan_clearance_m}")  # fmt: skip
    tt, cmds = res.traj_t, res.commands
    for i in range(int(np.searchsorted(tt, tt[-1] - 1.5)), len(tt), 2):
        print(f"  t={tt[i]:.2f} v={cmds[i][0]:.3f} w={cmds[i][1]:.3f}")


if __name__ == "__main__":
    main()
