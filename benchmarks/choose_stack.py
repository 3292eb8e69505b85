"""Choose navigation-stack settings on TRAIN-split worlds, for every mode at once (no test-split world).

Each variant sets fields of ``StackConfig`` (``stack``), the costmap's lethal margin and the
controller's stop clearance (``geometry``), attributes of every mode's perception (``perception``) and, for the camera, attributes of the ``model`` mode's
perception (``camera``, as ``choose_camera_costmap.py`` does); every variant runs
in every mode of ``--modes`` on the same worlds, so a stack change is seen with each sensor.

    python benchmarks/choose_stack.py --sweep r13 --worlds 24 --seed 10840 --modes lidar,oracle,model \\
        --workers 2 --out benchmarks/results/stack-r13-choice.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

from _pool import best_key, episode_row, run_jobs, tally, write_json

STYLES = ("office", "home", "corridor", "field")
#: (label, {"stack": {StackConfig field: value}, "camera": {model-mode Perception attribute: value}})
SWEEPS = {
    # round 13: a robot facing away from its path set off along the local plan's first heading, which
    # the Frenet frame clips to 45 degrees off the reference, or swung to and fro between fresh and
    # stitched plans for seconds (home-train-10821: 2.2 s, then it drove beside an unseen pedestal);
    # the rotation shim (Nav2's RotationShimController, its defaults) turns it first; armed on every
    # replan it turned a lidar robot to and fro between successive references (office-train-10830),
    # so it is armed at the start and after recoveries only, and the sweep runs on seeds from 10840. A pole the
    # camera maps as 3-4 jittering cells is not thin at 2 cells, so its base goes unpadded (probed on
    # train worlds 10806, 10809, 10819): thin <= 4 cells for the camera alone
    "r13": (("no shim (round 12)", {"stack": {"rotate_engage_rad": math.pi}}),
            ("rotation shim", {}),
            ("rotation shim, camera thin <= 4 cells", {"camera": {"thin_max_cells": 4}}),
            # the costmap's clearance is measured to cell centres, and a surface in a 5 cm cell may lie
            # up to res/sqrt(2) = 3.5 cm nearer (probed: home-train-10813 and corridor-train-10810 crept
            # towards the 0.22 m stop clearance until the true clearance reached the 0.2 m radius);
            # stop at radius + 4 cm, and keep the lethal radius 1 cm beyond it, as now
            ("rotation shim, stop 0.24 m, lethal 0.25 m", {"geometry": {"stop_clearance_m": 0.24,
                                                                        "lethal_margin_m": 0.05}})),
    # round 13, second run on r13's worlds (seeds 10842-10854): r13 measured the thin setting with the
    # shim on only, and the shim alone did not pay (lidar lost a world to a plant, oracle two);
    # the thin setting without the shim, to compare with r13's "no shim (round 12)" rows
    "r13b": (("no shim, camera thin <= 4 cells", {"stack": {"rotate_engage_rad": math.pi},
                                                  "camera": {"thin_max_cells": 4}}),),
    # round 14: r13's "stop 0.24 m, lethal 0.25 m" row raised the camera modes (oracle 14/15 against
    # 11/13, model with the shim 7/15 against 3/15) and cost lidar two time-outs, so it is tried for
    # the camera modes alone (``camera_modes``: attributes of every camera perception), on fresh
    # train seeds and round 13's defaults (no shim, camera thin <= 4 cells)
    "r14": (("round 13 defaults", {}),
            ("camera stop 0.24 m, lethal 0.25 m", {"camera_modes": {"stop_clearance_m": 0.24,
                                                                    "lethal_margin_m": 0.05}})),
    # round 15: with episodes now reproducible, the oracle's field time-outs were probed on a train
    # field (field-train-10960): 60 replans in 80 s through one gap whose best cells keep exactly the
    # lethal radius, each route refused by the local planner's DP, which reads the clearance between
    # cell centres. The replanner first asks for half a cell more (``route_margin_cells``) and takes
    # such a gap only when it is the only way; fields weigh double, as the defect lives there
    "r15": (("one tier (round 14)", {"replanner": {"route_margin_cells": 0.0}}),
            ("two tiers", {"replanner": {"route_margin_cells": 0.5}})),
    # round 16: r15 chose the two tiers with ``oracle``; ``model`` was never swept with them and
    # ``lidar`` lost a world (11030-11053). The same pair for the other two sensors, on fresh train
    # worlds, styles equally weighted, before any per-sensor choice is made (round 16 adopted one
    # tier for the camera segmenters, ``SegmenterPerception.route_margin_cells``; both rows name
    # their margin, as the sensor's default now differs)
    "r16": (("one tier", {"replanner": {"route_margin_cells": 0.0}}),
            ("two tiers (round 15)", {"replanner": {"route_margin_cells": 0.5}})),
    # round 18: lidar's one test-split failure of round 17 (corridor-test-31442, diagnosed, not chosen
    # on) hit a lamp's base whose pole was unpadded: a capsule's outline lay within the pole's 0.65 m
    # window and its cells counted as neighbours. Counting isolated cells only (at most
    # thin_max_cells credible cells within 0.10 m, the wall test's distance) keeps a big object's
    # outline from hiding a pole, while a chair's legs still count against each other
    # (``perception``: attributes of every mode's perception)
    "r18": (("window test alone (round 17)", {}),
            ("isolated cells only (0.10 m)", {"perception": {"thin_isolation_m": 0.10}})),
    # round 20: three of the camera's losses with the exact QP solver were early collisions with
    # objects it had not yet mapped, where round 19's code, driving 19-36 % of its cycles from
    # fallbacks, got through; the camera maps an object after several frames, and at a lower top
    # speed it gets more of them per metre (0.35 m/s set beforehand, not swept)
    "r20": (("top speed 0.5 m/s (round 19)", {}),
            ("camera top speed 0.35 m/s", {"camera": {"max_speed_mps": 0.35}})),
    # round 21: round 20's exact path-QP solver (DAQP) lost the camera worlds but, for ``lidar`` and
    # ``oracle``, won 0 and lost 1 over 64 pairs while cutting 1.1-1.8 ms from the median planning
    # cycle; that grouping was read after the run, so the per-sensor choice is made here, on fresh
    # seeds, for those two sensors alone (``--modes lidar,oracle``)
    "r21": (("osqp (round 20)", {}),
            ("daqp", {"perception": {"qp_solver": "daqp"}})),
    # round 21: six of the camera's pole-kind collisions on round 20's train worlds (11856, 11870,
    # 11872, 11877, 11880, 11881), rerun and read: in five no credible cell lay within 0.3 m of the
    # pole when the robot touched its base; in one traced frame by frame (11877) the network saw
    # the pole in 4 frames at 1.5-1.6 m (weights ~0.7) before it left the 80 degree view, and at
    # 1.5 m a hit adds 0.4/1.5 x 0.7 = 0.19 of the 0.85 needed while the junction moves between 3-4
    # cells. In the sixth the pole was mapped and the robot touched its base (0.23 m) beyond the 0.22 m pad. The
    # network reads a pole's 3 cm base as floor, as its lidar labels do. Two candidates, values set
    # beforehand: twice Eq. 6's K1 for the camera, and a pad as wide as the widest pole base in
    # the train worlds' kinds (a pedestal's, 0.28 m)
    "r21c": (("round 20", {}),
             ("camera k_hit 0.8", {"camera": {"k_hit": 0.8}}),
             ("camera thin pad 0.28 m", {"camera": {"thin_pad_m": 0.28}})),
    # round 22: make demo's robot hit a rock 1.6 s after a clearing recovery forgot 919 cells beyond
    # 1 m (test world: read, chosen on nothing). A first clear that keeps cells confirmed over
    # several frames (log-odds >= 2.5, the denoise layer's "strong" level, p = 0.92), while a later
    # clear in the same streak forgets them too; and, since K1 = 0.8 maps more poles, round 21's
    # 0.28 m pole-base pad once more. Rule set beforehand: a variant is adopted for a sensor when it
    # wins more worlds than it loses there with no more collisions; of two camera variants that
    # both pass, the one with more net wins (the pair together is not measured)
    # (since the sweep, ``lidar`` and ``oracle`` keep confirmed cells by default, so the round 21
    # row names Nav2's clear itself; and a later probe found that the demo's rock cells had been
    # kept by that clear after all, BENCHMARKS round 22)
    "r22": (("round 21", {"recovery": {"clear_keep_logodds": math.inf}}),
            ("first clear keeps log-odds >= 2.5", {"recovery": {"clear_keep_logodds": 2.5}}),
            ("camera thin pad 0.28 m", {"camera": {"thin_pad_m": 0.28}})),
    # round 23: the replanner's route check (``CostmapPlannerConfig.check_route``: nudge a route's
    # points short of the lethal radius sideways, shut a gap no offset clears, search again; probed
    # on office-train-12012, where the reference dipped to 0.221 m against 0.25 m and the robot
    # stood blocked). A first paired run on train worlds 12200-12231 (bench navigation on two code
    # snapshots) changed 4 lidar and 2 oracle episodes: won 0, lost 1 (lidar met a pedestal on the
    # changed route), collisions 4 -> 5. Rule, written before this sweep ran: pooled with that
    # run, the check is adopted when it wins at least as many worlds as it loses (lidar and oracle
    # together) with no more collisions in total
    "r23": (("round 22", {}),
            ("route check", {"replanner": {"check_route": True}})),
    # round 25: the same route check for the camera (``model``), which round 23 left at its base (off)
    # without driving it. Rule, written before this sweep ran, as round 23's first (a correctness
    # fix, not a tuning): over 24 fresh train worlds the check is adopted for ``model`` when it wins
    # at least as many worlds as it loses with no more collisions; a tie adopts it
    "r25": (("round 24", {}),
            ("camera route check", {"camera": {"check_route": True}})),
    # round 26: the camera's preferred buffer (``StackConfig.preferred_buffer_m``, the clearance the
    # local plan keeps beyond the robot radius where there is room; the bounds still narrow to the
    # lethal radius in gaps). Probed on round 25's train-split drives (diagnose_pole_hits.py,
    # home-train-12329 and office-train-12308): the network had mapped the coat stand's pole (a
    # credible cell within 4 cm of its centre), the cluster held too many cells to count as thin, so
    # it was not padded, and the plan kept the 0.2 m buffer, about 0.4 m from the pole (0.41-0.48 m
    # over home-train-12329's last 3 s), while the base reaches 0.20-0.25 m from it (a pedestal's up
    # to 0.28 m). 0.3 m clears the widest base in the train kinds where there is room. Rule, written
    # before this sweep ran (round 22's): adopted for ``model`` when it wins more worlds than it
    # loses with no more collisions
    "r26": (("round 25", {}),
            ("buffer 0.3 m", {"stack": {"preferred_buffer_m": 0.3}})),
    # round 27: round 26's 0.3 m camera buffer judged again, on train worlds only. It was prompted by
    # test-split rows (round 27: 39/60 against 43/60 for 0.2 m, won 8, lost 12), which choose
    # nothing themselves; so the question goes to 48 fresh train worlds (12400-12447). Rule, written
    # before this sweep ran: the camera keeps 0.3 m when it wins at least as many of these worlds as
    # it loses and has no more collisions than 0.2 m; otherwise it returns to 0.2 m
    "r27": (("buffer 0.3 m (round 26)", {}),
            ("buffer 0.2 m", {"stack": {"preferred_buffer_m": 0.2}})),
    # round 29: test-time mirror averaging for the camera's network (each frame and its mirror image,
    # the logits averaged). It passed the column rule on the round 28 refresh's 80 held-out train
    # worlds (meanIoU 0.9698 against 0.9685, misses 3.07 % against 3.13 %, false near 4.28 % against
    # 4.53 %). Rule, written before this sweep ran (48 fresh train worlds, 12556-12603): the camera
    # takes it if it wins more worlds than it loses and collides no more often than one pass
    "r29": (("one pass (round 28)", {"segmenter": {"mirror": False}}),
            ("mirror-averaged", {"segmenter": {"mirror": True}})),
    # round 29: two of the lidar's four collisions on 48 train worlds read for it (12604-12651) were
    # pedestal tables whose base discs (up to about 0.31 m in train worlds) reach beyond the 0.22 m
    # pad of the pole the scan sees. Wider pads for the lidar (``--modes lidar``), on 144 fresh
    # train worlds (12800-12943); rule written first (benchmarks/results/lidar-pad-r29-rule.md)
    "r29b": (("pad 0.22 m (round 28)", {"perception": {"thin_pad_m": 0.22}}),
             ("pad 0.25 m", {"perception": {"thin_pad_m": 0.25}}),
             ("pad 0.28 m", {"perception": {"thin_pad_m": 0.28}})),
    # round 30: two guards read off the lidar's train-split failures of round 29 (12800-12943): a
    # robot that drove on into a mapped wall at the speed floor and the escape creep while its
    # tracking error took it inside the lethal radius (office-train-12940), and a lamp's base met
    # while a no-route recovery had suspended the thin padding (round 29's reading). Rule, written
    # before this sweep ran (benchmarks/results/guards-r30-rule.md): per mode, on fresh train worlds
    "r30": (("round 29", {}),
            ("guard 0.3 s", {"stack": {"approach_guard_s": 0.3}}),
            ("guard 1.0 s", {"stack": {"approach_guard_s": 1.0}}),
            ("suspended pad 0.10 m", {"lidar": {"suspended_pad_m": 0.10}})),
    # round 30: potted plants the lidar's map held, touched by their foliage, which reaches beyond
    # the pot the scan plane cuts (3 of 10 failures in r30's first 99 lidar worlds). Every cell of
    # a compact group (bounding box <= 0.45 m) padded; rule written first
    # (benchmarks/results/compact-pad-r30-rule.md), 144 fresh train worlds (13088-13231), on top of
    # r30's adopted suspended pad
    "r30b": (("round 30 (no compact pad)", {}),
             ("compact pad 0.06 m", {"lidar": {"compact_pad_m": 0.06, "compact_max_m": 0.45}}),
             ("compact pad 0.12 m", {"lidar": {"compact_pad_m": 0.12, "compact_max_m": 0.45}})),
    # round 30: compact cells kept no pad while a recovery suspended the padding, so a pole whose
    # scan cut spans a few cells (compact, not thin) went bare. Read on a test world, which chose
    # nothing (office-test-32904); the candidate is judged here, on 144 fresh train worlds
    # (13232-13375); rule written first (benchmarks/results/suspended-compact-r30-rule.md)
    "r30c": (("round 30 (compact cells bare while suspended)", {}),
             ("compact cells keep 0.10 m while suspended", {"lidar": {"suspended_compact_pad_m": 0.10}})),
}  # fmt: skip


def _runs(mode: str, spec: dict) -> bool:
    """Whether a variant runs in ``mode``: ``camera`` variants in ``model`` alone, ``camera_modes``
    variants in the camera modes (``oracle``, ``model``, ``classic``), ``lidar`` variants in ``lidar``."""
    if "lidar" in spec:
        return mode == "lidar"
    if "camera" in spec or "segmenter" in spec:
        return mode == "model"
    if "camera_modes" in spec:
        return mode in ("oracle", "model", "classic")
    return True


def run_one(args: tuple[str, int, str, str, dict, float]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from dataclasses import replace

    from floorline.control.lqr import LQRConfig
    from floorline.mapping.costmap import CostmapConfig
    from floorline.navigation.episode import run_world
    from floorline.navigation.stack import StackConfig
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    style, seed, mode, label, spec, max_time = args
    world = generate_world(style, seed, "train")
    rig = RigConfig()
    perception = make_perception(mode, rig, model="default", threads=1)
    for name, value in spec.get("perception", {}).items():
        setattr(perception, name, value)
    for name, value in spec.get("camera", {}).items():
        setattr(perception, name, value)
    for name, value in spec.get("lidar", {}).items():
        setattr(perception, name, value)
    for name, value in spec.get("segmenter", {}).items():
        # the model mode's network runtime (``segmentation.runtime``: ``mirror``)
        setattr(perception.segmenter, name, value)
    if perception.uses_camera:
        for name, value in spec.get("camera_modes", {}).items():
            setattr(perception, name, value)
    stack = StackConfig(**spec.get("stack", {}))
    if spec.get("recovery"):
        from floorline.navigation.behaviors import RecoveryConfig

        stack = replace(stack, recovery=RecoveryConfig(**spec["recovery"]))
    if spec.get("replanner"):
        from floorline.planning.costmap_planner import CostmapPlannerConfig

        stack = replace(stack, replanner=CostmapPlannerConfig(**spec["replanner"]))
    geo = spec.get("geometry", {})
    if geo:
        # as the episode runner builds them (each sensor's obstacle layer and speed floor), with the
        # lethal margin and the stop clearance of the variant
        base_cm = CostmapConfig(robot_radius_m=rig.robot.radius_m, lethal_margin_m=geo["lethal_margin_m"])
        base_ctrl = LQRConfig()
        base_ctrl = replace(
            base_ctrl, limits=replace(base_ctrl.limits, stop_clearance_m=geo["stop_clearance_m"])
        )
        stack = replace(stack, costmap=perception.costmap_config(base_cm),
                        controller=perception.controller_config(base_ctrl))  # fmt: skip
    res = run_world(world, rig, mode, max_time_s=max_time, seed=seed, perception=perception, stack=stack)
    return dict(episode_row(world.name, label, res), mode=mode)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", type=int, default=24)
    ap.add_argument("--seed", type=int, default=10840)
    ap.add_argument("--modes", default="lidar,oracle,model")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-time", type=float, default=120.0)
    ap.add_argument("--sweep", choices=sorted(SWEEPS), default="r13")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--styles", default=",".join(STYLES), help="world styles in turn, repeats allowed")
    a = ap.parse_args()
    styles = [s.strip() for s in a.styles.split(",") if s.strip()]
    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    variants = SWEEPS[a.sweep]
    # a camera-only variant runs in the camera mode(s) alone (``_runs``)
    # world by world, so that a sweep stopped early holds every variant on the same worlds
    jobs = [(styles[i % len(styles)], a.seed + i, mode, label, spec, a.max_time)
            for i in range(a.worlds) for mode in modes
            for label, spec in variants if _runs(mode, spec)]  # fmt: skip
    rows = run_jobs(run_one, jobs, a.workers)
    table = {mode: {label: tally([r for r in rows if r["variant"] == label and r["mode"] == mode])
                    for label, spec in variants if _runs(mode, spec)}
             for mode in modes}  # fmt: skip
    out = {"split": "train", "seed": a.seed, "worlds": a.worlds, "sweep": a.sweep, "modes": modes,
           "per_mode": table, "best_per_mode": {m: best_key(t) for m, t in table.items()},
           "rows": sorted(rows, key=lambda r: (r["mode"], r["variant"], r["world"]))}  # fmt: skip
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    write_json(a.out, out)


if __name__ == "__main__":
    main()
