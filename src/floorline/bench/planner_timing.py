"""Planner timing (DESIGN §6, issue 4 item 8): per-stage times of the local planning cycle.

A fixed, seeded scene: a 45 m gently curving reference line with obstacle discs (sampled every
4 cm on their outline) left and right of it, some on the line. The robot starts on the line and each
cycle moves one station (0.2 m) along the plan it just got, ``cycles`` times. Per cycle:

- ``occupancy``: when ``floorline.mapping.occupancy`` is importable, a 640-column camera frame (70°
  field of view, rays cast analytically against the discs, 5 m trusted range) is folded into a 5 cm
  log-odds grid (``OccupancyGrid.update``; ray casting and frame building are not timed). The planner
  is given the disc outlines themselves, so its timings do not depend on how fast the map trusts a
  disc. Without the module ``occupancy`` is reported as measured separately.
- ``rough_path``, ``bounds``, ``qp``, ``plan_total``: :class:`LocalPlanner`'s own timings (10 m horizon,
  Δs = 0.2 m → 51 stations); ``cycle_total`` = occupancy + plan_total.
- beside it, in the same run on each cycle's bounds and initial state (solved after the loop),
  :func:`solve_cold_apollo` (fresh OSQP setup,
  default settings, Apollo's weights 1/20/1000/50000) and its ratio to the planner's QP (``qp_solver``:
  OSQP on the sparse form by default, or DAQP on the condensed problem).
"""

from __future__ import annotations

import importlib.util
import platform
import subprocess
import time
from collections import Counter
from typing import Any

import numpy as np

from floorline.planning.frenet import frenet_to_cartesian
from floorline.planning.local_planner import LocalPlanner, LocalPlannerConfig
from floorline.planning.piecewise_jerk import SOLVED, solve_cold_apollo
from floorline.planning.reference_line import ReferenceLine


def machine_name() -> str:
    """``lscpu`` model name (falls back to ``platform.processor()``)."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""  # no lscpu on this system: fall back below
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def benchmark_scene(seed: int = 0) -> tuple[ReferenceLine, np.ndarray, np.ndarray]:
    """Reference line, disc centres (K, 2) and radii (K,) in the world frame [m]."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 45.0, 46)
    ref = ReferenceLine.from_waypoints(np.column_stack([x, 1.5 * np.sin(2 * np.pi * x / 18.0)]))
    s = np.arange(3.0, 42.0, 1.6) + rng.uniform(-0.3, 0.3, len(np.arange(3.0, 42.0, 1.6)))
    lat = rng.choice([-1.0, 1.0], len(s)) * rng.uniform(0.0, 1.3, len(s))
    r = rng.uniform(0.12, 0.3, len(s))
    return ref, frenet_to_cartesian(ref, s, lat), r


def disc_outline(centres: np.ndarray, radii: np.ndarray, step: float = 0.04) -> np.ndarray:
    """Points every ``step`` m on each disc's outline, (N, 2)."""
    out = []
    for c, r in zip(centres, radii):
        a = np.arange(0.0, 2 * np.pi, step / r)
        out.append(c + r * np.column_stack([np.cos(a), np.sin(a)]))
    return np.concatenate(out)


def cast_rays(origin: np.ndarray, angles: np.ndarray, centres: np.ndarray, radii: np.ndarray,
              max_range: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Range to the first disc along each ray (``max_range`` when none) and the hit flag."""
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    oc = centres - origin[None, :]  # (C, 2)
    b = d @ oc.T  # (R, C) projection of each centre on each ray
    disc = b * b - (np.sum(oc * oc, axis=1) - radii**2)[None, :]
    t = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    t = np.where(t > 0, t, np.inf)
    rng_ = t.min(axis=1)
    hit = rng_ < max_range
    return np.minimum(rng_, max_range), hit


def _stats(v: list[float] | np.ndarray) -> dict[str, float]:
    a = np.asarray(v, dtype=float)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95))}


def run_planner_benchmark(cycles: int = 200, seed: int = 0, columns: int = 640) -> dict[str, Any]:
    """Run the timed loop; returns the figures (ms, iterations, statuses) as a JSON-ready dict."""
    ref, centres, radii = benchmark_scene(seed)
    outline = disc_outline(centres, radii)
    cfg = LocalPlannerConfig()
    planner = LocalPlanner(ref, cfg)
    have_occ = importlib.util.find_spec("floorline.mapping.occupancy") is not None
    grid = None
    if have_occ:
        from floorline.mapping.occupancy import OccupancyGrid
        from floorline.perception.obstacle_points import FrameObstacles

        lo, hi = ref.xy.min(axis=0) - 4.0, ref.xy.max(axis=0) + 4.0
        grid = OccupancyGrid.from_bounds((lo[0], lo[1], hi[0], hi[1]))
        fov = np.deg2rad(70.0)
        rel = np.linspace(fov / 2, -fov / 2, columns)

    x, y, th, _ = ref.interpolate(0.0)
    pose = np.array([float(x), float(y), float(th)])
    occ_ms, rough_ms, bounds_ms, qp_ms, plan_ms, cycle_ms = [], [], [], [], [], []
    iters, cold_ms, cold_iters, statuses, cold_status = [], [], [], Counter(), Counter()
    min_clear = np.inf
    problems = []
    for _ in range(cycles):
        t0 = time.perf_counter()
        if grid is not None:
            ranges, hit = cast_rays(pose[:2], pose[2] + rel, centres, radii, 5.0)
            ends = pose[:2] + ranges[:, None] * np.column_stack(
                [np.cos(pose[2] + rel), np.sin(pose[2] + rel)]
            )
            frame = FrameObstacles(
                camera_xy=pose[:2].copy(),
                end_xy=ends,
                is_obstacle=hit,
                dist=ranges,
                near_dist=np.full(columns, 0.3),
                columns=np.arange(columns),
                max_range_m=5.0,
            )
            t0 = time.perf_counter()
            grid.update(frame)
        t1 = time.perf_counter()
        # The planner plans around the true outlines (not the map's credible cells: with a frame per
        # 0.2 m of travel the map needs several frames to trust a disc, which would measure the
        # perception's latency rather than the planner).
        points = outline
        plan = planner.plan(pose, points)
        occ = 1e3 * (t1 - t0)
        occ_ms.append(occ)
        rough_ms.append(plan.timings["rough_path"])
        bounds_ms.append(plan.timings["bounds"])
        qp_ms.append(plan.timings["qp"])
        plan_ms.append(plan.timings["total"])
        cycle_ms.append(occ + plan.timings["total"])
        iters.append(plan.qp_iterations)
        statuses[plan.status] += 1
        if plan.bounds[0].size and plan.l.size:
            problems.append((plan.bounds, (plan.l[0], plan.dl[0], plan.ddl[0])))
        if plan.drivable and len(plan.xy) > 1:
            d = np.min(np.linalg.norm(plan.xy[:, None, :] - outline[None, :, :], axis=2))
            min_clear = min(min_clear, float(d))
            pose = np.array([plan.xy[1, 0], plan.xy[1, 1], plan.theta[1]])
        if plan.s.size and plan.s[0] > ref.length - cfg.horizon:
            # Near the goal: start over so every cycle plans a full 10 m horizon.
            x, y, th, _ = ref.interpolate(0.0)
            pose = np.array([float(x), float(y), float(th)])
            planner.reset()
    # The cold baseline on the very same QPs, after the loop so it does not disturb the loop's caches.
    for bounds, init in problems:
        cold = solve_cold_apollo(planner.n, cfg.ds, bounds, init, cfg.limits)
        cold_ms.append(cold.solve_ms)
        cold_iters.append(cold.iterations)
        cold_status[cold.status] += 1
    qp_med = float(np.median(qp_ms))
    cold_med = float(np.median(cold_ms)) if cold_ms else float("nan")
    return {
        "cycles": cycles,
        "qp_solver": cfg.qp_solver,
        "horizon_m": cfg.horizon,
        "ds_m": cfg.ds,
        "stations": planner.n,
        "lateral_samples": len(planner._l_samples),
        "occupancy_measured": grid is not None,
        "columns": columns if grid is not None else 0,
        "stage_ms": {
            "occupancy": _stats(occ_ms) if grid is not None else None,
            "rough_path": _stats(rough_ms),
            "bounds": _stats(bounds_ms),
            "qp": _stats(qp_ms),
            "plan_total": _stats(plan_ms),
            "total": _stats(cycle_ms),
        },
        "qp_iterations": {**_stats(iters), "max": int(np.max(iters))},
        "statuses": dict(statuses),
        "cold_apollo": {
            "ms": _stats(cold_ms) if cold_ms else None,
            "iterations": {**_stats(cold_iters), "max": int(np.max(cold_iters))} if cold_iters else None,
            "statuses": dict(cold_status),
            "solved_fraction": (cold_status.get("solved", 0) / max(1, sum(cold_status.values()))),
        },
        "cold_over_warm_qp": cold_med / qp_med if qp_med > 0 else float("nan"),
        "min_clearance_m": min_clear,
        "robot_radius_m": cfg.radius,
        "machine": machine_name(),
        "date": time.strftime("%Y-%m-%d"),
        "solved_status_val": SOLVED,
    }


def markdown_section(result: dict[str, Any], command: str) -> str:
    """The "## Planner" section of BENCHMARKS.md for ``result``."""
    st = result["stage_ms"]

    def cell(k: str) -> str:
        v = st[k]
        return "measured separately" if v is None else f"{v['median']:.3f} / {v['p95']:.3f}"

    cold = result["cold_apollo"]
    lines = [
        "## Planner",
        "",
        f"{result['date']}, {result['machine']} (2 shared cores; other jobs ran at the same time), "
        f"`{command}`: {result['cycles']} cycles, {result['horizon_m']:.0f} m horizon at Δs = "
        f"{result['ds_m']} m ({result['stations']} stations × {result['lateral_samples']} lateral samples), "
        "obstacle discs around a curved reference line, the robot moving 0.2 m along each plan. "
        "On this shared VM repeated runs differ by up to 2× (other jobs' load).",
        "",
        "| stage | median ms | p95 ms |",
        "|---|---|---|",
    ]
    names = {
        "occupancy": f"occupancy update ({result['columns']}-column frame)",
        "rough_path": "rough path (grid clearances + DP)",
        "bounds": "bounds",
        "qp": f"QP ({result.get('qp_solver', 'osqp')}, one workspace)",
        "plan_total": "planner total",
        "total": "whole cycle (occupancy + planner)",
    }
    for k, name in names.items():
        med_p95 = cell(k).split(" / ")
        lines.append(f"| {name} | {' | '.join(med_p95) if len(med_p95) == 2 else med_p95[0] + ' | '} |")
    it = result["qp_iterations"]
    lines += [
        "",
        f"QP iterations ({result.get('qp_solver', 'osqp')}): median {it['median']:.0f}, p95 {it['p95']:.0f}, max {it['max']}. "
        f"Statuses: {result['statuses']}. Closest approach of any driven plan to an obstacle point: "
        f"{result['min_clearance_m']:.3f} m (radius {result['robot_radius_m']} m).",
    ]
    if cold["ms"] is not None:
        lines.append(
            f"Cold Apollo-style solve on the same bounds (fresh setup, OSQP defaults, weights "
            f"1/20/1000/50000): median {cold['ms']['median']:.3f} ms, p95 {cold['ms']['p95']:.3f} ms, "
            f"iterations median {cold['iterations']['median']:.0f} (max {cold['iterations']['max']}), "
            f"statuses {cold['statuses']}; **cold / warm QP time = {result['cold_over_warm_qp']:.1f}×**."
        )
    goal_qp = st["qp"]["median"] <= 1.0
    goal_cycle = st["total"]["median"] <= 3.0
    lines.append(
        f"Goals: QP ≤ 1 ms median — {'met' if goal_qp else 'not met'}; whole cycle ≤ 3 ms median — "
        f"{'met' if goal_cycle else 'not met'}."
    )
    return "\n".join(lines) + "\n"


def write_section(path, section: str) -> None:
    """Replace the "## Planner" section of the markdown file at ``path`` (or append it)."""
    from pathlib import Path

    p = Path(path)
    text = p.read_text() if p.exists() else "# Benchmarks\n\n"
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.strip() == "## Planner"), None)
    if start is None:
        if not text.endswith("\n"):
            text += "\n"
        text += "\n" + section
    else:
        end = next((j for j in range(start + 1, len(lines)) if lines[j].startswith("## ")), len(lines))
        text = "".join(lines[:start]) + section + ("\n" if end < len(lines) else "") + "".join(lines[end:])
    p.write_text(text)


# ----------------------------------------------------------------------------------------------
# --scene field: the whole navigation stack, lidar, in obstacle-field worlds (issue 10 item 7)
# ----------------------------------------------------------------------------------------------
def occupancy_frame_ms(runs: int = 200, columns: int = 640, seed: int = 0) -> dict[str, float | None]:
    """Time of one 640-column camera frame folded into the layered costmap's obstacle layer
    (``OccupancyGrid.update`` alone; then the whole ``LayeredCostmap.update``: denoise and the
    incremental distance field included). Rays end on random obstacles 1–5 m out in a 70° view."""
    from floorline.mapping.costmap import CostmapConfig, LayeredCostmap
    from floorline.mapping.prior_map import PriorMap
    from floorline.perception.obstacle_points import FrameObstacles

    rng = np.random.default_rng(seed)
    prior = PriorMap.from_walls([[0, 0, 20, 0], [20, 0, 20, 20], [20, 20, 0, 20], [0, 20, 0, 0]], 0.1,
                                (-0.05, -0.05, 20.05, 20.05))  # fmt: skip
    cm = LayeredCostmap(prior, CostmapConfig(), start_xy=(10.0, 10.0))
    rel = np.linspace(np.deg2rad(35), -np.deg2rad(35), columns)
    cam = np.array([10.0, 10.0])
    frames = []
    for _ in range(runs + 10):
        yaw = rng.uniform(-np.pi, np.pi)
        r = rng.uniform(1.0, 5.0, columns)
        ends = cam + r[:, None] * np.column_stack([np.cos(yaw + rel), np.sin(yaw + rel)])
        frames.append(FrameObstacles(cam, ends, r < 4.5, r, np.full(columns, 0.5), np.arange(columns), 5.0))
    occ, full = [], []
    for k, f in enumerate(frames):
        t0 = time.perf_counter()
        cm.obstacles.update(f)
        t1 = time.perf_counter()
        cm.update(None, cam)  # the derived layers of that frame
        t2 = time.perf_counter()
        if k >= 10:  # after warm-up (the compiled kernel is loaded on first use)
            occ.append(1e3 * (t1 - t0))
            full.append(1e3 * (t2 - t0))
    return {"occupancy": _stats(occ), "costmap_update": _stats(full)}


def run_field_benchmark(worlds: int = 4, seed: int = 0, split: str = "test", max_time_s: float = 60.0,
                        progress: bool = False, qp_solver: str | None = None) -> dict[str, Any]:  # fmt: skip
    """Lidar episodes in ``worlds`` generated ``field`` worlds; per planning cycle of the stack:
    costmap update, replan (cost-aware A* when one runs), local plan (DP + bounds + QP), total.
    ``qp_solver`` replaces the lidar sensor's own path-QP solver (``Perception.qp_solver``)."""
    from tqdm import tqdm

    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    lidar = make_perception("lidar", rig)
    if qp_solver is not None:
        lidar.qp_solver = qp_solver
    solver = lidar.planner_config(LocalPlannerConfig()).qp_solver  # validated here
    rows = []
    cyc: dict[str, list[float]] = {
        k: [] for k in ("costmap", "replan", "local_plan", "rough_path", "bounds", "qp", "total")
    }
    replan_cycles: list[float] = []
    iters: list[int] = []
    for i in tqdm(range(worlds), desc="field worlds", disable=not progress):
        world = generate_world("field", seed + i, split)
        res = run_world(world, rig, "lidar", max_time_s=max_time_s, seed=seed + i, perception=lidar)
        for c in res.cycles:
            cyc["costmap"].append(c.costmap_ms)
            cyc["replan"].append(c.replan_ms)
            cyc["local_plan"].append(c.plan_ms)
            cyc["rough_path"].append(c.rough_path_ms)
            cyc["bounds"].append(c.bounds_ms)
            cyc["qp"].append(c.qp_ms)
            cyc["total"].append(c.total_ms)
            if c.replanned:
                replan_cycles.append(c.total_ms)
            if c.plan_ms > 0:
                iters.append(c.qp_iterations)
        rows.append({"world": world.name, "success": res.success, "failure_cause": res.failure_cause,
                     "cycles": len(res.cycles), "replans": res.replans, "recoveries": res.recoveries})  # fmt: skip
    occ = occupancy_frame_ms()
    total = cyc["total"]
    return {
        "scene": "field",
        "qp_solver": solver,
        "worlds": worlds,
        "split": split,
        "seed": seed,
        "cycles": len(total),
        "stage_ms": {k: _stats(v) for k, v in cyc.items()},
        "replan_cycles": len(replan_cycles),
        "replan_cycle_ms": _stats(replan_cycles) if replan_cycles else None,
        "qp_iterations": {**_stats(iters), "max": int(np.max(iters))} if iters else None,
        "occupancy_640": occ,
        "episodes": rows,
        "goals": {
            "cycle_median_le_5ms": bool(np.median(total) <= 5.0) if total else None,
            "cycle_p95_le_15ms": bool(np.percentile(total, 95) <= 15.0) if total else None,
            "occupancy_median_le_1ms": bool(occ["occupancy"]["median"] <= 1.0),
        },
        "machine": machine_name(),
        "date": time.strftime("%Y-%m-%d"),
    }


def field_markdown(result: dict[str, Any], command: str) -> str:
    """The field-scene table."""
    st = result["stage_ms"]
    lines = [
        f"{result['date']}, {result['machine']}, `{command}`: {result['worlds']} {result['split']}-split field "
        f"worlds, lidar, {result['cycles']} planning cycles ({result['replan_cycles']} with a replan), "
        f"path QP by {result.get('qp_solver', 'osqp')}.",
        "",
        "| stage | median ms | p95 ms |",
        "|---|---|---|",
    ]
    for k in ("costmap", "replan", "local_plan", "rough_path", "bounds", "qp", "total"):
        lines.append(f"| {k} | {st[k]['median']:.3f} | {st[k]['p95']:.3f} |")
    o = result["occupancy_640"]
    lines += [
        f"| occupancy update, 640-column frame | {o['occupancy']['median']:.3f} | {o['occupancy']['p95']:.3f} |",
        f"| costmap update incl. denoise + distance field, 640 columns | {o['costmap_update']['median']:.3f} | "
        f"{o['costmap_update']['p95']:.3f} |",
        "",
        f"Goals: {result['goals']}. Episodes: "
        + ", ".join(
            f"{r['world']} {'ok' if r['success'] else r['failure_cause']}" for r in result["episodes"]
        ),
    ]
    return "\n".join(lines) + "\n"
