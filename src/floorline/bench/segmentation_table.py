"""The paper's segmentation table (DESIGN §6, issue 3): per model, parameters, ms per 640×480 frame in
torch and onnxruntime (batch 1, 2 threads, resize and argmax included, median of ``runs`` after
warm-up), meanIoU and boundary error against the simulator's ground truth on a test-split dataset,
and the training budget read from the run's ``metrics.json``.

Models given as ``init:ARCH[@W]`` are randomly initialised: timed, not scored (no accuracy claimed).
``classic`` is always added as the appearance-based baseline.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from floorline.bench.segmentation_timing import time_segmenter

PAPER = {"segnet": (200, 99.3), "unet": (250, 99.5), "fcn32s": (600, 96.0)}


def _budget(spec: str) -> str | None:
    p = Path(spec)
    run = p if p.is_dir() else p.parent
    m = run / "metrics.json"
    if not m.is_file():
        card = run / "MODEL_CARD.json"
        if card.is_file():
            return json.loads(card.read_text()).get("budget")
        return None
    data = json.loads(m.read_text())
    b = data.get("budget", {})
    parts = [f"{b[k]} {k}" for k in ("epochs", "frames") if k in b]
    if "wall_s" in b:
        parts.append(f"{b['wall_s'] / 60:.0f} min")
    if "threads" in b:
        parts.append(f"{b['threads']} threads")
    return ", ".join(parts) or None


def run_segmentation_table(
    dataset: str | Path, models: list[tuple[str, str]], runs: int = 20, max_frames: int | None = None
) -> dict[str, Any]:
    """Rows for ``models`` = [(row name, MODEL spec), ...] plus ``classic``."""
    from floorline.dataset import Dataset
    from floorline.segmentation.evaluate import evaluate
    from floorline.segmentation.runtime import load_segmenter

    ds = Dataset.open(dataset)
    rows = []
    for name, spec in [*models, ("classic", "classic")]:
        row: dict[str, Any] = {"name": name, "model": spec}
        row["timed_runs"] = runs
        if spec == "classic":
            seg = load_segmenter("classic")
            row["params"] = 0
            row["torch_ms"] = None
            row["onnx_ms"] = None
            row["numpy_ms"] = time_segmenter(seg, n=runs, warmup=2)
            scored = seg
        else:
            onnx = load_segmenter(spec, backend="onnx", threads=2)
            row["params"] = getattr(onnx, "parameters", None)
            row["onnx_ms"] = time_segmenter(onnx, n=runs, warmup=3)
            if not str(spec).endswith(".onnx") and spec != "default":
                torch_seg = load_segmenter(spec, backend="torch", threads=2)
                row["params"] = row["params"] or getattr(torch_seg, "parameters", None)
                row["torch_ms"] = time_segmenter(torch_seg, n=runs, warmup=3)
            else:
                row["torch_ms"] = None
            scored = None if str(spec).startswith("init:") else onnx
        if scored is not None:
            m = evaluate(scored, ds, split="test", against="gt", progress=False, limit=max_frames)
            row.update(
                {"miou": m["miou"], "iou": m["iou"], "boundary_px": m["boundary_px"], "frames": m["frames"]}
            )
        else:
            row.update({"miou": None, "iou": None, "boundary_px": None, "frames": 0})
        row["budget"] = (
            _budget(spec)
            if spec not in ("classic",) and not spec.startswith("init:")
            else ("none (appearance model per image)" if spec == "classic" else "untrained (timing only)")
        )
        rows.append(row)
    return {"dataset": str(dataset), "rows": rows}


def markdown_table(result: dict[str, Any]) -> str:
    """The table, with the paper's figures beside it."""

    def ms(v: Any) -> str:
        return "–" if not v else f"{v['median_ms']:.1f}"

    lines = [
        "| model | params | torch ms | onnxruntime ms | meanIoU | boundary px (median / p95) | within 2 px | training budget | paper (ms / meanIoU %) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        b = r["boundary_px"] or {}
        arch = r["model"].replace("init:", "").split("@")[0]
        paper = PAPER.get(arch) or PAPER.get(r["name"].split("@")[0])
        miou = "–" if r["miou"] is None else f"{r['miou']:.4f}"
        bd = "–" if not b else f"{b['median']:.1f} / {b['p95']:.1f}"
        w2 = "–" if not b or b.get("within_2px") is None else f"{100 * b['within_2px']:.1f} %"
        t_ms = ms(r["torch_ms"]) if r["name"] != "classic" else f"{ms(r['numpy_ms'])} (numpy)"
        params = "–" if r["params"] is None else f"{r['params'] / 1e6:.2f} M"
        lines.append(
            f"| {r['name']} | {params} | {t_ms} | {ms(r['onnx_ms'])} | {miou} | {bd} | {w2} | {r['budget'] or '–'} | "
            f"{'–' if not paper else f'{paper[0]} / {paper[1]}'} |"
        )
    return "\n".join(lines)
