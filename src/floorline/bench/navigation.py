"""Navigation benchmark (DESIGN §6): episodes on unseen (test-split) worlds, per perception mode.

Episode ``i`` of a run with seed ``S`` is the world ``generate_world(style_i, S + i, "test")`` with the
styles taken in turn (office, home, corridor), so every mode drives exactly the same worlds. Per mode:
success and collision rates, SPL (Anderson et al. 2018), path length over the shortest collision-free
path (successful episodes), minimum clearance (robot disc to the nearest surface; the minimum over
episodes and the median), time to goal (successful episodes), perception and planning ms per frame.

Episodes run on an executor (``floorline.executors``): ``local`` with ``workers`` processes (spawned:
each loads its own model and GL context) or ``ray``, one Ray task per episode. An episode whose task
crashes or runs out of memory becomes a failed row with the reason in ``error``; with ``out_dir`` every
row is logged as it finishes (``episodes.partial.jsonl``) and ``resume`` runs only the missing ones. Failed
episodes of the camera modes can keep their report folders (``keep_failures``) with the frames that
show what went wrong.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from floorline.navigation.episode import FAILURE_CAUSES

#: The benchmark's world styles, taken in turn (issue 10 item 8: office, home, corridor and field).
#: Until round 29 the default left ``field`` out, and round 28's 60-world run missed it by that.
STYLES = ("office", "home", "corridor", "field")
#: Styles an episode may use (``episode_specs(styles=...)``, ``--styles``).
ACCEPTED_STYLES = STYLES
PROTOCOLS = ("zero-shot", "site")
#: In the site protocol, ``model`` is the site-adapted model; this extra mode is the same base model
#: without adaptation, so one run holds both rows (issue 11: one table, one run).
ZERO_SHOT_MODE = "zero-shot"

_PERCEPTION_CACHE: dict[tuple[str, str | None, bool | None], Any] = {}


@dataclass(frozen=True)
class EpisodeSpec:
    index: int
    style: str
    seed: int
    mode: str
    model: str | None
    max_time_s: float
    failures_dir: str | None
    split: str = "test"
    faults: str | None = None
    protocol: str = "zero-shot"
    adapt_minutes: float = 2.0
    adapt_dir: str | None = None
    #: The model mode's mirror averaging (None: ``perception.modes.MODEL_MIRROR``).
    mirror: bool | None = None


def episode_specs(episodes: int, seed: int, modes: list[str], model: str | None, max_time_s: float,
                  failures_dir: str | None, styles: tuple[str, ...] = STYLES, split: str = "test",
                  faults: str | None = None, protocol: str = "zero-shot", adapt_minutes: float = 2.0,
                  adapt_dir: str | None = None, mirror: bool | None = None) -> list[EpisodeSpec]:  # fmt: skip
    """The episodes of a run: the same worlds for every mode; styles taken in turn from ``styles``.
    ``split``: ``test`` for reporting, ``train`` for choosing parameters (never the other way)."""
    bad = [s for s in styles if s not in ACCEPTED_STYLES]
    if not styles or bad:
        from floorline.errors import InputError

        raise InputError(f"unknown style {', '.join(bad) or '(none)'} (valid: {', '.join(ACCEPTED_STYLES)})",
                         field="styles")  # fmt: skip
    if protocol not in PROTOCOLS:
        from floorline.errors import InputError

        raise InputError(f"unknown protocol {protocol!r} (valid: {', '.join(PROTOCOLS)})", field="--protocol")
    if ZERO_SHOT_MODE in modes and protocol != "site":
        from floorline.errors import InputError

        raise InputError(f"mode {ZERO_SHOT_MODE!r} is the unadapted model of --protocol site; "
                         "without it, model is already zero-shot", field="--modes")  # fmt: skip
    return [
        EpisodeSpec(
            i,
            styles[i % len(styles)],
            seed + i,
            mode,
            model,
            max_time_s,
            failures_dir,
            split,
            faults,
            protocol,
            adapt_minutes,
            adapt_dir,
            mirror,
        )
        for i in range(episodes)
        for mode in modes
    ]


def run_spec(spec: EpisodeSpec) -> dict[str, Any]:
    """Run one episode (in a worker process); returns its summary row."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from floorline.navigation.episode import run_world
    from floorline.perception.modes import make_perception
    from floorline.rig import RigConfig
    from floorline.worlds.generator import generate_world

    rig = RigConfig()
    world = generate_world(spec.style, spec.seed, spec.split)
    model = spec.model
    extra: dict[str, Any] = {}
    if spec.protocol == "site" and spec.mode == "model":
        model, extra = _adapt_for_site(spec, world)
    mode = "model" if spec.mode == ZERO_SHOT_MODE else spec.mode
    key = (mode, model, spec.mirror)
    if key not in _PERCEPTION_CACHE:
        _PERCEPTION_CACHE[key] = make_perception(mode, rig, model=model, threads=1, mirror=spec.mirror)
    keep = spec.failures_dir is not None and mode in ("model", "classic", "oracle")
    result = run_world(world, rig, mode, max_time_s=spec.max_time_s, seed=spec.seed,
                       record_every=5 if keep else 0, perception=_PERCEPTION_CACHE[key],
                       faults=spec.faults)  # fmt: skip
    row = result.summary()
    row.update({"index": spec.index, "world": world.name, "mode": spec.mode, "style": spec.style,
                "split": spec.split, "faults": spec.faults, "protocol": spec.protocol, **extra})  # fmt: skip
    row.pop("events", None)
    if keep and not result.success:
        from floorline.io.report import write_navigation_report

        folder = Path(spec.failures_dir) / f"{spec.mode}-{world.name}"
        write_navigation_report(folder, world, rig, result, spec.mode)
        row["report"] = str(folder)
        row["events"] = [str(e) for e in result.events[:20]]
    return row


def _adapt_for_site(spec: EpisodeSpec, world: Any) -> tuple[str, dict[str, Any]]:
    """The site protocol's adaptation for one world: collect in the same building with its clutter
    re-arranged (and partly re-drawn), fine-tune the bundled model there; the episode then drives the
    original arrangement. Returns the adapted run folder and the adaptation's figures for the row."""
    from floorline.adapt import adapt_site
    from floorline.worlds.rearrange import rearrange_clutter
    from floorline.worlds.schema import save_world

    site = rearrange_clutter(world, seed=spec.seed + 7919)
    base = Path(spec.adapt_dir or "adapt-runs")
    base.mkdir(parents=True, exist_ok=True)
    site_path = save_world(site, base / f"{world.name}-site.yaml")
    out = base / world.name
    report = adapt_site(site_path, out, minutes=spec.adapt_minutes, base=spec.model or "default",
                        seed=spec.seed, progress=False, resume=out.exists())  # fmt: skip
    figures = {
        k: report.to_dict().get(k) for k in ("gain_labels", "gain_gt", "base", "adapted", "seconds", "frames")
    }
    return report.onnx, {"adapt": figures}


def failed_row(spec: EpisodeSpec, failure: Any) -> dict[str, Any]:
    """The row of an episode whose task died (``failure``: a ``TaskFailure``): a failed episode with no
    measurements, so the per-mode rates count it; the sweep adds the reason as ``error``."""
    return {
        "success": False, "collision": False, "timeout": False, "time_s": 0.0, "path_length_m": 0.0,
        "shortest_path_m": None, "spl": 0.0, "min_clearance_m": None, "frames": 0,
        "perception_ms": {"median": None, "p95": None}, "planning_ms": {"median": None, "p95": None},
        "replans": 0, "plan_statuses": {}, "index": spec.index, "world": f"{spec.style}-{spec.split}-{spec.seed}",
        "mode": spec.mode, "style": spec.style, "failure": failure.kind,
    }  # fmt: skip


def _total(rows: list[dict[str, Any]], key: str) -> int | None:
    """Sum of ``key`` over the rows that have it (None when none has: older rows, crashed episodes)."""
    vals = [r[key] for r in rows if r.get(key) is not None]
    return int(sum(vals)) if vals else None


def aggregate(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per-mode figures from the episode rows."""
    out: dict[str, dict[str, Any]] = {}
    for mode in dict.fromkeys(r["mode"] for r in rows):
        rs = [r for r in rows if r["mode"] == mode]
        ok = [r for r in rs if r["success"]]
        ratio = [r["path_length_m"] / r["shortest_path_m"] for r in ok if (r["shortest_path_m"] or 0) > 0]
        clear = [
            r["min_clearance_m"]
            for r in rs
            if r["min_clearance_m"] is not None and math.isfinite(r["min_clearance_m"])
        ]
        causes = {c: sum(r.get("failure_cause") == c for r in rs) for c in FAILURE_CAUSES}
        per = [r["perception_ms"]["median"] for r in rs if r["perception_ms"]["median"] is not None]
        pla = [r["planning_ms"]["median"] for r in rs if r["planning_ms"]["median"] is not None]
        out[mode] = {
            "episodes": len(rs),
            "success_pct": 100.0 * len(ok) / len(rs),
            "collision_pct": 100.0 * sum(r["collision"] for r in rs) / len(rs),
            "timeout_pct": 100.0 * sum(r["timeout"] for r in rs) / len(rs),
            "spl": float(np.mean([r["spl"] for r in rs])),
            "path_ratio": float(np.mean(ratio)) if ratio else None,
            "min_clearance_m": float(np.min(clear)) if clear else None,
            "median_min_clearance_m": float(np.median(clear)) if clear else None,
            "time_to_goal_s": float(np.mean([r["time_s"] for r in ok])) if ok else None,
            "perception_ms": float(np.median(per)) if per else None,
            "planning_ms": float(np.median(pla)) if pla else None,
            "failure_causes": causes,
            "recoveries": int(sum(r.get("recoveries", 0) for r in rs)),
            "failures": [r["world"] for r in rs if not r["success"]],
            # ground truth, for scoring: the final costmaps' false cells (all; near a true surface)
            "false_cells": _total(rs, "false_cells"),
            "false_cells_narrow": _total(rs, "false_cells_narrow"),
        }
    return out


def run_benchmark(episodes: int, seed: int, modes: list[str], model: str | None = "default", workers: int = 1,
                  max_time_s: float = 120.0, out_dir: str | Path | None = None, progress: bool = True,
                  executor: Any = "local", ray_address: str | None = None, resume: bool = False,
                  styles: tuple[str, ...] = STYLES, split: str = "test", faults: str | None = None,
                  protocol: str = "zero-shot", adapt_minutes: float = 2.0,
                  mirror: bool | None = None) -> dict[str, Any]:  # fmt: skip
    """Run every (episode, mode) pair; write ``episodes.jsonl`` and ``summary.json`` under ``out_dir``.

    ``executor`` is ``local``, ``ray`` or an ``Executor``; ``resume`` keeps the rows already logged in
    ``out_dir`` (same seed, model and time limit) and runs the rest. ``mirror``: the model mode's
    mirror averaging (None: ``perception.modes.MODEL_MIRROR``).
    """
    from floorline.executors.sweep import run_sweep
    from floorline.perception.modes import MODEL_MIRROR

    failures = str(Path(out_dir) / "failures") if out_dir is not None else None
    adapt_dir = str(Path(out_dir) / "adapt") if out_dir is not None else None
    mirror = MODEL_MIRROR if mirror is None else bool(mirror)
    specs = episode_specs(episodes, seed, modes, model, max_time_s, failures, styles, split, faults, protocol,
                          adapt_minutes, adapt_dir, mirror)  # fmt: skip
    rows = run_sweep(
        specs,
        run_spec,
        spec_key=lambda s: (s.mode, s.index),
        row_key=lambda r: (r["mode"], r["index"]),
        failed_row=failed_row,
        executor=executor,
        workers=workers,
        ray_address=ray_address,
        out_dir=out_dir,
        log_name="episodes.partial.jsonl",
        settings={
            "seed": seed,
            "model": model,
            "max_time_s": max_time_s,
            "styles": list(styles),
            "split": split,
            "faults": faults,
            "protocol": protocol,
            "mirror": mirror,
        },
        resume=resume,
        progress=progress,
        desc="episodes",
        unit="ep",
    )
    rows.sort(key=lambda r: (modes.index(r["mode"]), r["index"]))
    result = {"episodes": episodes, "seed": seed, "modes": modes, "model": model, "styles": list(styles),
              "split": split, "faults": faults, "protocol": protocol, "mirror": mirror,
              "per_mode": aggregate(rows)}  # fmt: skip
    if out_dir is not None:
        from floorline.io.jsonsafe import dumps
        from floorline.io.outputs import atomic_write_text

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "episodes.jsonl", "".join(dumps(r) + "\n" for r in rows))
        atomic_write_text(out / "summary.json", dumps(result, indent=2))
    result["rows"] = rows
    return result


def markdown_table(result: dict[str, Any]) -> str:
    """The per-mode table for BENCHMARKS.md."""

    def f(v: Any, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    lines = [
        "| mode | episodes | success % | collision % | SPL | path / shortest | min clearance (min / median) m | time to goal s | perception ms | planning ms | failures: missed obstacle / false obstacle / planner / controller / recovery exhausted | false cells (within 0.6 m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for mode, m in result["per_mode"].items():
        lines.append(
            f"| {mode} | {m['episodes']} | {m['success_pct']:.0f} | {m['collision_pct']:.0f} | {m['spl']:.3f} | "
            f"{f(m['path_ratio'], '.3f')} | {f(m['min_clearance_m'], '.3f')} / {f(m['median_min_clearance_m'], '.3f')} | "
            f"{f(m['time_to_goal_s'], '.1f')} | {f(m['perception_ms'], '.1f')} | {f(m['planning_ms'], '.1f')} | "
            + " / ".join(str(m["failure_causes"].get(c, 0)) for c in FAILURE_CAUSES)
            + f" | {f(m.get('false_cells'), 'd')} ({f(m.get('false_cells_narrow'), 'd')}) |"
        )
    return "\n".join(lines)
