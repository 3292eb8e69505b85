"""``floorline train``, ``evaluate``, ``export`` and ``segment`` (DESIGN §7).

``MODEL`` is a run folder, a ``.pt``, a ``.onnx``, ``default`` (the bundled model),
``init:ARCH[@WIDTH]`` (random weights, for timing) or ``classic`` (the appearance-based baseline).
``--backend auto`` runs ONNX files (and ``default``) in onnxruntime and torch models in torch;
``--backend onnx`` on a torch model exports it to a temporary graph first.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import click
import numpy as np

from floorline.commands._options import (
    overhangs_option,
    poles_option,
    squeeze_option,
    thin_weight_option,
)
from floorline.errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _backend_for(spec: str, backend: str) -> str:
    if backend != "auto":
        return backend
    return "onnx" if spec == "default" or spec.lower().endswith(".onnx") else "torch"


def _load(spec: str, backend: str, threads: int, mirror: bool = False):  # -> runtime.Segmenter
    from floorline.segmentation.runtime import load_segmenter

    if threads < 1:
        raise InputError(f"must be ≥ 1, got {threads}", field="--threads")
    return load_segmenter(spec, backend=_backend_for(spec, backend), threads=threads, mirror=mirror)


def _echo_json(obj: dict) -> None:
    click.echo(json.dumps(obj, indent=None, allow_nan=False))


# --- train ------------------------------------------------------------------------------------


@click.command()
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--model", "model_name", required=True, help="segnet, unet, fcn32s or fast.")
@click.option("--width", type=float, default=None, help="Width multiplier (default: the model's).")
@click.option("--input-size", default=None, help="Working resolution WxH (default: the model's).")
@click.option("--epochs", type=int, default=20, show_default=True)
@click.option("--batch-size", type=int, default=8, show_default=True)
@click.option("--lr", type=float, default=3e-3, show_default=True, help="Peak learning rate (AdamW).")
@click.option("--schedule", type=click.Choice(["onecycle", "cosine"]), default="onecycle", show_default=True)
@click.option("--weight-decay", type=float, default=1e-4, show_default=True)
@thin_weight_option
@squeeze_option
@poles_option
@overhangs_option
@click.option("--val-fraction", type=float, default=0.2, show_default=True, help="Train worlds held out.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--threads", type=int, default=None, help="Torch threads per process (default: cores/processes)."
)
@click.option(
    "--device",
    type=click.Choice(["auto", "cpu", "cuda"]),
    default="auto",
    show_default=True,
    help="auto: a GPU when this torch build sees one, else the CPU.",
)
@click.option("--no-augment", is_flag=True, help="Train without augmentation.")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last.pt.")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Run folder.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def train(
    dataset: Path,
    model_name: str,
    width: float | None,
    input_size: str | None,
    epochs: int,
    batch_size: int,
    lr: float,
    schedule: str,
    weight_decay: float,
    thin_weight: float,
    squeeze: float,
    poles: float,
    overhangs: float,
    val_fraction: float,
    seed: int,
    threads: int | None,
    device: str,
    no_augment: bool,
    resume: bool,
    out: Path,
    as_json: bool,
) -> None:
    """Train a segmentation network on DATASET's weak labels into the run folder --out.

    Under torchrun (e.g. ``torchrun --nproc-per-node 2 -m floorline.cli train ...``) the processes
    train data-parallel (DDP: gloo on CPU, nccl with one GPU per process).
    """
    from floorline.segmentation.data import AugmentConfig
    from floorline.segmentation.overhangs import OverhangConfig
    from floorline.segmentation.poles import PoleConfig
    from floorline.segmentation.train import TrainConfig, parse_size, resolve_device
    from floorline.segmentation.train import train as run_train

    if not 0.0 <= poles <= 1.0:  # named as the user typed it (the config would say poles.prob)
        raise InputError(f"must be a probability in [0, 1], got {poles}", field="--poles")
    if not 0.0 <= overhangs <= 1.0:
        raise InputError(f"must be a probability in [0, 1], got {overhangs}", field="--overhangs")
    config = TrainConfig(
        model=model_name.strip().lower(),
        width=width,
        input_size=parse_size(input_size) if input_size else None,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        weight_decay=weight_decay,
        thin_weight=thin_weight,
        schedule=schedule,
        seed=seed,
        val_fraction=val_fraction,
        threads=threads,
        device=device,
        augment=None
        if no_augment
        else AugmentConfig(
            squeeze_prob=squeeze, poles=PoleConfig(prob=poles), overhangs=OverhangConfig(prob=overhangs)
        ),
    )
    config.validate()  # an unknown model, bad number or missing GPU fails before the dataset is read
    resolve_device(config.device)
    if not dataset.is_dir():
        raise InputError("dataset folder not found", path=dataset)
    from floorline.dataset import Dataset
    from floorline.io.outputs import check_out_folder

    ds = Dataset.open(dataset)
    ds.check_trainable()  # labels of two settings after an interrupted relabel: refused
    state = ds.state()
    if state.state != "complete" or state.notes:
        click.echo(f"floorline: warning: {dataset}: {state.line()}", err=True)
    check_out_folder(out)
    if resume:
        # only what the user typed is checked against the stored run; defaults are not a change
        ctx = click.get_current_context()
        names = {
            "model_name": "model", "width": "width", "input_size": "input_size", "epochs": "epochs",
            "batch_size": "batch_size", "lr": "lr", "schedule": "schedule", "weight_decay": "weight_decay",
            "val_fraction": "val_fraction", "seed": "seed", "threads": "threads", "no_augment": "augment",
            "squeeze": "augment", "poles": "augment", "overhangs": "augment",
            "device": "device",
        }  # fmt: skip
        full = config.to_dict()
        given = {
            key: full[key]
            for param, key in names.items()
            if ctx.get_parameter_source(param) is not click.core.ParameterSource.DEFAULT
        }
        metrics = run_train(dataset, out, given, resume=True, progress=True)
    else:
        metrics = run_train(dataset, out, config, progress=True)
    if int(os.environ.get("RANK", "0")) != 0:
        return  # under torchrun only rank 0 reports
    summary = {
        "run": str(out),
        "model": metrics["model"],
        "parameters": metrics["parameters"],
        "epochs": len(metrics["epochs"]),
        "best": metrics["best"],
        "final": metrics["epochs"][-1] if metrics["epochs"] else None,
        "budget": metrics["budget"],
        "split": metrics["split"],
    }
    if as_json:
        _echo_json(summary)
    else:
        best = metrics["best"]
        val = "n/a" if best["val_miou"] is None else f"{best['val_miou']:.4f}"
        click.echo(
            f"{out}: {summary['epochs']} epochs in {metrics['budget']['wall_s']:.1f} s; "
            f"best epoch {best['epoch']} (val weak-label mIoU {val}) -> {out / 'best.pt'}"
        )


# --- evaluate ---------------------------------------------------------------------------------


@click.command()
@click.argument("model")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--split", default="test", show_default=True, help="train, val, test or all.")
@click.option("--against", type=click.Choice(["gt", "labels"]), default="gt", show_default=True)
@click.option("--backend", type=click.Choice(["auto", "torch", "onnx"]), default="auto", show_default=True)
@click.option("--threads", type=int, default=2, show_default=True)
@click.option("--limit", type=int, default=None, help="Score only the first N frames of the split.")
@click.option(
    "--mirror", is_flag=True, help="Average each frame's logits with its mirror image's (two passes)."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def evaluate(
    model: str,
    dataset: Path,
    split: str,
    against: str,
    backend: str,
    threads: int,
    limit: int | None,
    mirror: bool,
    as_json: bool,
) -> None:
    """Score MODEL on DATASET's split: meanIoU, per-class IoU, per-column boundary error, and the
    column rays in metres (near obstacles missed, false near obstacles)."""
    from floorline.dataset import Dataset
    from floorline.segmentation.evaluate import evaluate as run_evaluate

    if split not in ("train", "val", "test", "all"):
        raise InputError(f"must be train, val, test or all, got {split!r}", field="--split")
    ds = Dataset.open(dataset)  # a missing dataset fails before a model is loaded or exported
    segmenter = _load(model, backend, threads, mirror=mirror)
    result = run_evaluate(segmenter, ds, split=split, against=against, progress=True, limit=limit)
    result["mirror"] = mirror
    if as_json:
        _echo_json(result)
        return
    b = result["boundary_px"]

    def f(x: float | None, spec: str = ".4f") -> str:
        return "n/a" if x is None else format(x, spec)

    click.echo(
        f"{result['model']}{' (mirror-averaged)' if mirror else ''} on {dataset} "
        f"[{split}, against {against}, {result['frames']} frames]: "
        f"mIoU {f(result['miou'])} (drivable {f(result['iou']['drivable'])}, "
        f"non-drivable {f(result['iou']['non_drivable'])}); boundary median {f(b['median'], '.1f')} px, "
        f"p95 {f(b['p95'], '.1f')} px, within 2 px {f(b['within_2px'], '.3f')}, "
        f"within 5 px {f(b['within_5px'], '.3f')}"
    )
    c = result["columns_m"]
    click.echo(
        f"  columns within {c['near_m']:g} m: near obstacles missed {f(c['miss_rate'], '.2%')} "
        f"({c['missed']} of {c['near_obstacles']}), false near obstacles {f(c['false_near_rate'], '.2%')} "
        f"({c['false_near']} of {c['columns']} columns)"
    )


# --- export -----------------------------------------------------------------------------------


@click.command()
@click.argument("model")
@click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="The .onnx file.")
@click.option(
    "--input-size", default="640x480", show_default=True, help="Camera frame size WxH of the graph."
)
@click.option("--force", is_flag=True, help="Overwrite an existing --out file.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def export(model: str, out: Path, input_size: str, force: bool, as_json: bool) -> None:
    """Export MODEL (a run folder, .pt or init:ARCH[@W]) to ONNX and check it against torch."""
    from floorline.io.outputs import check_out_file, writing
    from floorline.segmentation.errors import ExportError
    from floorline.segmentation.export import export_onnx
    from floorline.segmentation.train import parse_size

    size = parse_size(input_size)
    if model == "classic" or model == "default" or model.lower().endswith(".onnx"):
        raise InputError(f"export needs a torch model (run folder, .pt or init:ARCH[@W]), got {model!r}")
    if out.suffix.lower() != ".onnx":
        raise InputError("the output file must end in .onnx", path=out, field="--out")
    check_out_file(out, force=force)  # as the bag commands: an existing file needs --force
    if model.startswith("init:"):
        from floorline.segmentation.models import create_model
        from floorline.segmentation.runtime import parse_init_spec

        arch, width = parse_init_spec(model)
        net = create_model(arch, width=width)
    else:
        from floorline.segmentation.models import load_model

        net = load_model(model)
    try:
        with writing(out):
            diff = export_onnx(net, out, input_size=size)
    except ExportError as exc:
        click.echo(f"floorline: export failed: {exc}", err=True)
        sys.exit(1)
    if as_json:
        _echo_json(
            {
                "out": str(out),
                "model": dict(net.config),
                "input_size": list(size),
                "max_logit_diff": diff,
                "bytes": out.stat().st_size,
            }
        )
    else:
        click.echo(
            f"{out}: {net.name} ({net.num_parameters()} parameters, {out.stat().st_size / 1e6:.2f} MB), "
            f"frames {size[0]}x{size[1]}; max |logit difference| vs torch: {diff:.3g}"
        )


# --- segment ----------------------------------------------------------------------------------


def _collect_images(inputs: tuple[Path, ...]) -> list[Path]:
    files: list[Path] = []
    for p in inputs:
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.is_file())
            if not found:
                raise InputError("folder holds no images (.png, .jpg, ...)", path=p)
            files.extend(found)
        elif p.is_file():
            files.append(p)
        else:
            raise InputError("no such image or folder", path=p)
    return files


def _write_png(path: Path, img: np.ndarray) -> None:
    """``cv2.imwrite`` returns False on a failed write instead of raising: make that one clear line."""
    import cv2

    from floorline.io.outputs import atomic_write_bytes

    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - uint8 masks and overlays always encode
        raise InputError("could not encode PNG", path=path)
    atomic_write_bytes(path, buf.tobytes(), fsync=False)


def _read_rgb(path: Path) -> np.ndarray:
    import cv2

    data = np.fromfile(path, dtype=np.uint8)
    if data.size == 0:
        raise InputError("empty file (0 bytes), not an image", path=path)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_COLOR)
    except cv2.error:
        img = None
    if img is None:
        raise InputError("not a readable image", path=path)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def overlay(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The image with drivable pixels tinted green, the rest red, and each column's boundary in yellow."""
    from floorline.labeling.metrics import boundary_rows

    out = rgb.astype(np.float32)
    tint = np.where(
        mask[..., None] == 1, np.array([0, 255, 0], np.float32), np.array([255, 0, 0], np.float32)
    )
    out = 0.65 * out + 0.35 * tint
    rows = boundary_rows(mask)
    cols = np.nonzero((rows >= 0) & np.isfinite(rows))[0]
    out[rows[cols].astype(int), cols] = (255, 255, 0)
    return np.clip(out, 0, 255).astype(np.uint8)


@click.command()
@click.argument("model")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--backend", type=click.Choice(["auto", "torch", "onnx"]), default="auto", show_default=True)
@click.option("--threads", type=int, default=2, show_default=True)
@click.option("--repeat", type=int, default=1, show_default=True, help="Time each frame this many times.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def segment(
    model: str,
    inputs: tuple[Path, ...],
    out: Path,
    backend: str,
    threads: int,
    repeat: int,
    as_json: bool,
) -> None:
    """Segment images (files or folders of them): masks (PNG, 1 drivable, 0 not) and overlays in --out.

    Times ``predict`` per frame (batch 1, resize and argmax included) after one warm-up run.
    """
    import cv2
    from tqdm import tqdm

    from floorline.io.outputs import check_out_folder, writing

    if repeat < 1:
        raise InputError(f"must be ≥ 1, got {repeat}", field="--repeat")
    files = _collect_images(inputs)
    check_out_folder(out)
    if len(files) == 1:
        _read_rgb(files[0])  # one unreadable image given by name: exit 2 before the model loads
    segmenter = _load(model, backend, threads)
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
    times_ms: list[float] = []
    used: set[str] = set()
    skipped: list[Path] = []
    warmed = False
    for path in tqdm(files, desc="segment", unit="frame", file=sys.stderr, leave=False):
        try:
            rgb = _read_rgb(path)
        except InputError as exc:
            # One bad file (a zero-byte PNG) must not abort a folder: skip it, go on, fail at the end.
            tqdm.write(f"floorline: warning: skipped {exc}", file=sys.stderr)
            skipped.append(path)
            continue
        if not warmed:
            segmenter.predict(rgb)  # warm-up: first-call allocations are not a frame's cost
            warmed = True
        for _ in range(repeat):
            t0 = time.perf_counter()
            mask = segmenter.predict(rgb)
            times_ms.append((time.perf_counter() - t0) * 1e3)
        stem = path.stem
        k = 1
        while stem in used:  # same file name from two folders
            stem = f"{path.stem}_{k}"
            k += 1
        used.add(stem)
        _write_png(out / f"{stem}_mask.png", mask.astype(np.uint8))
        _write_png(out / f"{stem}_overlay.png", cv2.cvtColor(overlay(rgb, mask), cv2.COLOR_RGB2BGR))
    if not times_ms:
        raise InputError(f"none of the {len(files)} images could be read", path=inputs[0])
    result = {
        "frames": len(files) - len(skipped),
        "skipped": [str(p) for p in skipped],
        "backend": segmenter.backend,
        "ms_per_frame": {"median": float(np.median(times_ms)), "p95": float(np.percentile(times_ms, 95))},
        "timings": len(times_ms),
        "threads": threads,
        "model": segmenter.name,
        "out": str(out),
    }
    if as_json:
        _echo_json(result)
    else:
        click.echo(
            f"{result['frames']} frames -> {out} ({segmenter.name}, {segmenter.backend}): "
            f"{result['ms_per_frame']['median']:.1f} ms median, {result['ms_per_frame']['p95']:.1f} ms p95 per frame"
        )
    if skipped:
        click.echo(f"floorline: error: {len(skipped)} of {len(files)} images skipped (unreadable)", err=True)
        sys.exit(2)
