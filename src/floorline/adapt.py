"""Site adaptation in one step (issue 11): collect in the building, weak-label, fine-tune, export, score.

``adapt_site(site, out, minutes, base, epochs, seed)`` is ``floorline adapt``:

1. **Collect** (a world file): the lidar robot wanders the site (``collect.WanderTrajectory``, the
   same trajectories and weak labels as ``floorline collect``) for ``minutes`` of robot time — the
   trajectory's stamps, seconds of driving plus one camera period per jump to a new anchor. The
   number of frames that fits is found by replaying the trajectory without rendering
   (:func:`frames_for_duration`), then ``collect.collect`` writes them to ``RUN/site``, resumable.
   A dataset folder (``import-bag``, a real robot's data) is used as it is: its weak labels, no
   collection.
2. **Split by time** (:func:`split_site`): the last ``holdout_fraction`` of each world's robot time
   is held out. A frame taken before the cut but within ``guard_m`` and ``guard_deg`` of a held-out
   frame's pose would show nearly the same image; it is dropped from training, so the held-out
   score is one of views the fine-tune has not seen.
3. **Fine-tune** (``segmentation.finetune``) from the base model on the training frames' weak labels,
   guarded against forgetting by L2-SP towards the base weights (always: it needs no data) and by
   replay of ``replay`` (optional: the base model's training data when the user has it). Why these
   two is in ``segmentation/finetune.py``'s docstring. No model selection: the last step is the result.
4. **Export** ``RUN/model.onnx`` at the rig's camera size; **score** the base and the adapted graphs on
   the held-out frames against the weak labels and, where the site is simulated, the ground truth.
   Ground truth is read only here, after training; it never trains or selects anything.
5. **Report**: ``RUN/report.json`` and ``RUN/before_after.png`` (a few held-out frames, evenly spaced
   in time: camera, weak label, base, adapted, ground truth).

Run folder::

    RUN/site/          the collected site dataset (world sites only)
    RUN/work/          adapt.json (the settings, checked on --resume) and the fine-tune state
    RUN/model.pt       the adapted weights: written only when the fine-tune has finished
    RUN/model.onnx     the exported graph
    RUN/report.json    written last
    RUN/before_after.png

``navigate --model RUN`` and ``bench --model RUN`` load ``RUN/model.pt`` (a run folder stands for its
``model.pt``). Every file is written under a temporary name and renamed, and ``model.pt`` appears
only after the last fine-tune step, so an interrupted adapt never leaves a model that looks whole;
``resume=True`` continues it (collection frame by frame, fine-tuning epoch by epoch).

Measured with the defaults (5 min of robot time, 8 epochs, L2-SP, no replay) on two train-split
worlds, on the shared 2-core machine under load 6-8 (wall 27-32 min, 12-15 CPU minutes; not timed on
an idle machine): ``office`` seed 5, 393 frames, held-out meanIoU vs ground truth 0.981 -> 0.983;
``home`` seed 6, 402 frames, 0.960 -> 0.979 (boundary p95 56 -> 16 px).

This module imports neither torch nor mujoco at import time; the stages import what they need.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from floorline.errors import InputError
from floorline.rig import RigConfig

REPORT_NAME = "report.json"
FIGURE_NAME = "before_after.png"
SETTINGS_NAME = "adapt.json"


@dataclass(frozen=True)
class AdaptConfig:
    """Settings of one adaptation (minutes of robot time, metres, degrees).

    Attributes:
        minutes: robot time of the collection run (world sites).
        base: the starting model: ``default``, a ``.onnx``, a run folder or a ``.pt``.
        epochs: fine-tune passes over the site's training frames.
        seed: collection trajectory, lidar noise, data order and augmentation.
        holdout_fraction: the last fraction of each world's robot time that is held out.
        guard_m, guard_deg: a training frame this close (position and heading) to a held-out frame is
            dropped from training.
        batch_size, lr, l2sp, replay_per_batch, thin_weight: the fine-tune
            (``segmentation.finetune.FinetuneConfig``).
        squeeze_prob: probability of the horizontal-squeeze augmentation
            (``segmentation.data.AugmentConfig.squeeze_prob``); 0 is off.
        pole_prob: probability that a training frame gets pasted thin poles
            (``segmentation.poles``); 0 is off.
        overhang_prob: probability that a training frame gets pasted ellipsoids that overhang their
            floor contact (``segmentation.overhangs``); 0 is off.
        floor_guard: training labels pass through ``labeling.floor_guard`` first: floor near an
            obstacle junction whose colour the frame's other floor lacks (a lamp's base, below the scan
            plane) is ignored instead of taught as floor. On by default since round 28: on 12 fresh
            train-split worlds with the site protocol it arrived in 9 against 8 (won 2, lost 1) with
            3 collisions against 4 (``benchmarks/choose_adapt_guard.py``, rule written before the run).
        threads: torch and onnxruntime threads.
        figure_frames: held-out frames drawn in ``before_after.png``.
    """

    minutes: float = 5.0
    base: str = "default"
    epochs: int = 8
    seed: int = 0
    holdout_fraction: float = 0.25
    guard_m: float = 1.0
    guard_deg: float = 60.0
    batch_size: int = 8
    lr: float = 1e-3
    l2sp: float = 0.01
    replay_per_batch: int = 4
    thin_weight: float = 1.0
    squeeze_prob: float = 0.0
    pole_prob: float = 0.0
    overhang_prob: float = 0.0
    floor_guard: bool = True
    threads: int = 2
    figure_frames: int = 4

    def validate(self) -> None:
        if not (self.minutes > 0 and math.isfinite(self.minutes)):
            raise InputError(f"must be a positive number of minutes, got {self.minutes}", field="--minutes")
        if self.epochs < 1:
            raise InputError(f"must be ≥ 1, got {self.epochs}", field="--epochs")
        if not 0.0 < self.holdout_fraction < 1.0:
            raise InputError(f"must be in (0, 1), got {self.holdout_fraction}", field="--holdout")
        if self.guard_m < 0 or self.guard_deg < 0:
            raise InputError("guard distance and angle must be ≥ 0", field="--guard")
        if self.threads < 1:
            raise InputError(f"must be ≥ 1, got {self.threads}", field="--threads")
        if not (self.thin_weight >= 1 and math.isfinite(self.thin_weight)):
            raise InputError(f"must be a finite number ≥ 1, got {self.thin_weight}", field="--thin-weight")
        if not 0.0 <= self.squeeze_prob <= 1.0:
            raise InputError(f"must be a probability in [0, 1], got {self.squeeze_prob}", field="--squeeze")
        if not 0.0 <= self.pole_prob <= 1.0:
            raise InputError(f"must be a probability in [0, 1], got {self.pole_prob}", field="--poles")
        if not 0.0 <= self.overhang_prob <= 1.0:
            raise InputError(
                f"must be a probability in [0, 1], got {self.overhang_prob}", field="--overhangs"
            )


@dataclass
class AdaptReport:
    """What an adaptation did and how it scored (``RUN/report.json``).

    ``base`` and ``adapted`` hold ``{"labels": metrics, "gt": metrics or None}`` on the held-out
    frames, each metrics dict ``{miou, iou {drivable, non_drivable}, boundary_px {...}, frames}``.
    ``gain_labels`` / ``gain_gt`` are adapted minus base meanIoU. ``seconds`` is wall time per stage,
    ``total``, and ``cpu_total`` (CPU seconds of the process, all threads; this run only, not counting
    an interrupted earlier one).
    """

    site: str
    kind: str  # "world" or "dataset"
    out: str
    model: str
    onnx: str
    frames: int
    train_frames: int
    heldout_frames: int
    guard_dropped: int
    robot_minutes: float
    base: dict[str, Any]
    adapted: dict[str, Any]
    gain_labels: float | None
    gain_gt: float | None
    seconds: dict[str, float]
    config: dict[str, Any]
    finetune: dict[str, Any]
    replay: str | None = None
    guards: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# --- collection ---------------------------------------------------------------------------------


def frames_for_duration(
    world: Any,
    rig: RigConfig,
    seconds: float,
    seed: int,
    *,
    world_index: int = 0,
    wander: Any = None,
    simulator_factory: Callable[..., Any] | None = None,
    max_frames: int = 100_000,
) -> int:
    """How many frames ``collect.collect(seed=seed)`` takes in ``world`` within ``seconds`` of robot time.

    Replays the trajectory of the ``world_index``-th world exactly as the collector drives it — the same
    generator ``default_rng([seed, world_index])``, the same simulator seed, and one scan after every pose, so the lidar
    noise (which aims the anchors' headings) stays in step — but renders nothing. At least 1.
    """
    from floorline.collect import WanderConfig, WanderTrajectory, sim_seed

    if simulator_factory is None:
        from floorline.sim import Simulator

        simulator_factory = Simulator
    sim = simulator_factory(world, rig, seed=sim_seed(seed, world_index))
    try:
        rng = np.random.default_rng([seed, world_index])
        traj = iter(WanderTrajectory(sim, world, rig, rng, wander or WanderConfig()))
        n = 0
        while n < max_frames:
            planned = next(traj)
            sim.scan()
            if planned.stamp > seconds:
                break
            n += 1
    finally:
        sim.close()
    return max(n, 1)


# --- the held-out split -------------------------------------------------------------------------


@dataclass(frozen=True)
class SiteSplit:
    """Frame ids for fine-tuning and for scoring; ``dropped``: training frames removed by the guard."""

    train_ids: tuple[int, ...]
    heldout_ids: tuple[int, ...]
    dropped_ids: tuple[int, ...]


def split_site(
    records: Sequence[Any], holdout_fraction: float, guard_m: float, guard_deg: float
) -> SiteSplit:
    """Split a site's frames by time (see the module docstring).

    Per world, frames are ordered by stamp; those in the last ``holdout_fraction`` of the world's robot
    time span are held out (at least one frame, and at least one left for training). Then a training
    frame within ``guard_m`` (m, 2D) *and* ``guard_deg`` (heading) of any held-out frame of its world
    is dropped.
    """
    by_world: dict[str, list[Any]] = {}
    for r in records:
        by_world.setdefault(r.world, []).append(r)
    train, held, dropped = [], [], []
    for recs in by_world.values():
        recs = sorted(recs, key=lambda r: (r.stamp, r.id))
        if len(recs) < 2:
            train.extend(r.id for r in recs)
            continue
        t0, t1 = recs[0].stamp, recs[-1].stamp
        cut = t1 - holdout_fraction * (t1 - t0)
        k = next((i for i, r in enumerate(recs) if r.stamp >= cut), len(recs) - 1)
        k = min(max(k, 1), len(recs) - 1)
        h = recs[k:]
        held.extend(r.id for r in h)
        hp = np.array([r.pose for r in h], dtype=float)
        for r in recs[:k]:
            d = np.hypot(hp[:, 0] - r.pose[0], hp[:, 1] - r.pose[1])
            dyaw = np.abs(np.remainder(hp[:, 2] - r.pose[2] + math.pi, 2 * math.pi) - math.pi)
            if np.any((d < guard_m) & (dyaw < math.radians(guard_deg))):
                dropped.append(r.id)
            else:
                train.append(r.id)
    if not train:
        raise InputError(
            "no training frames left after the held-out split and its guard band (collect longer)"
        )
    return SiteSplit(tuple(sorted(train)), tuple(sorted(held)), tuple(sorted(dropped)))


# --- scoring ------------------------------------------------------------------------------------


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def score_frames(
    segmenter: Any, dataset: Any, ids: Sequence[int], *, progress: bool = False, desc: str = "score"
) -> tuple[dict[str, Any], dict[str, Any] | None, dict[int, np.ndarray]]:
    """Metrics of ``segmenter`` on frames ``ids``: (vs weak labels, vs ground truth or None, masks).

    meanIoU from confusion counts summed over the frames (``labeling.metrics``), as ``evaluate`` does;
    the ground-truth metrics are None unless every frame has ground truth.
    """
    from floorline.labeling.metrics import BoundaryErrorAccumulator, ConfusionCounter

    counters = {
        "labels": (ConfusionCounter(), BoundaryErrorAccumulator()),
        "gt": (ConfusionCounter(), BoundaryErrorAccumulator()),
    }
    has_gt = True
    masks: dict[int, np.ndarray] = {}
    it: Any = ids
    if progress:
        from tqdm import tqdm

        it = tqdm(ids, desc=desc, unit="frame", file=sys.stderr, leave=False)
    for fid in it:
        pred = np.asarray(segmenter.predict(dataset.image(fid)), dtype=np.uint8)
        masks[fid] = pred
        label = dataset.label(fid)
        counters["labels"][0].update(pred, label)
        counters["labels"][1].update(pred, label)
        gt = dataset.gt(fid)
        if gt is None:
            has_gt = False
        elif has_gt:
            counters["gt"][0].update(pred, gt)
            counters["gt"][1].update(pred, gt)

    def pack(counter: Any, boundary: Any) -> dict[str, Any]:
        iou = counter.iou()
        stats = boundary.stats()
        return {
            "frames": len(ids),
            "miou": _finite(counter.miou()),
            "iou": {k: _finite(v) for k, v in iou.items()},
            "boundary_px": {
                "median": _finite(stats["median"]),
                "p95": _finite(stats["p95"]),
                "within_2px": _finite(stats["within_2px"]),
                "within_5px": _finite(stats["within_5px"]),
            },
        }

    labels = pack(*counters["labels"])
    gt_metrics = pack(*counters["gt"]) if has_gt and ids else None
    return labels, gt_metrics, masks


# --- the figure ---------------------------------------------------------------------------------


def _overlay(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The camera image with drivable pixels tinted green, ignored (255) ones grey."""
    out = image.astype(np.float32).copy()
    green = np.array([40, 220, 60], np.float32)
    out[mask == 1] = 0.5 * out[mask == 1] + 0.5 * green
    out[mask == 255] = 0.5 * out[mask == 255] + 0.5 * 128.0
    return out.clip(0, 255).astype(np.uint8)


def draw_before_after(
    dataset: Any,
    ids: Sequence[int],
    base_masks: dict[int, np.ndarray],
    adapted_masks: dict[int, np.ndarray],
    path: Path,
) -> None:
    """One row per frame: camera, weak label, base, adapted (and ground truth when there is one)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from floorline.labeling.metrics import miou

    has_gt = all(dataset.gt(i) is not None for i in ids)
    cols = 5 if has_gt else 4
    fig, axes = plt.subplots(len(ids), cols, figsize=(2.6 * cols, 2.1 * len(ids)), dpi=90, squeeze=False)
    for row, fid in enumerate(ids):
        image, label = dataset.image(fid), dataset.label(fid)
        panels = [
            (image, "camera"),
            (_overlay(image, label), "weak label"),
            (_overlay(image, base_masks[fid]), f"base {miou(base_masks[fid], label):.3f}"),
            (_overlay(image, adapted_masks[fid]), f"adapted {miou(adapted_masks[fid], label):.3f}"),
        ]
        if has_gt:
            panels.append((_overlay(image, dataset.gt(fid)), "ground truth"))
        for ax, (img, title) in zip(axes[row], panels):
            ax.imshow(img)
            ax.set_title(f"#{fid} {title}" if title == "camera" else title, fontsize=8)
            ax.axis("off")
    fig.suptitle("held-out site frames (meanIoU vs weak labels)", fontsize=9)
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


# --- the workflow -------------------------------------------------------------------------------


def _write_json(obj: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def _is_dataset(path: Path) -> bool:
    return path.is_dir() and (path / "frames.jsonl").is_file() and (path / "meta.json").is_file()


def _log(progress: bool, msg: str) -> None:
    if progress:
        print(f"adapt: {msg}", file=sys.stderr, flush=True)


def adapt_site(
    site: str | os.PathLike | Sequence[str | os.PathLike],
    out: str | os.PathLike,
    minutes: float = 5.0,
    base: str = "default",
    epochs: int = 8,
    seed: int = 0,
    *,
    config: AdaptConfig | None = None,
    rig: RigConfig | None = None,
    replay: str | os.PathLike | None = None,
    resume: bool = False,
    progress: bool = True,
    simulator_factory: Callable[..., Any] | None = None,
) -> AdaptReport:
    """Adapt ``base`` to ``site`` (a world file or a dataset folder) into run folder ``out``.

    Args:
        site: a ``world.yaml`` (collected for ``minutes`` of robot time) or a floorline dataset folder
            (e.g. from ``import-bag``; used as is, its weak labels, no collection); or a list of world
            files of one site (each gets ``minutes / len(site)`` of robot time, rounded down to the
            frames that fit in every one of them).
        out: the run folder (created; an existing non-empty one needs ``resume``).
        minutes, base, epochs, seed: as in :class:`AdaptConfig`; ``config`` overrides all of them.
        rig: the sensor rig of a world site (default rig when None); a dataset brings its own.
        replay: a weakly-labelled dataset mixed into every fine-tune step (see ``finetune``).
        resume: continue an interrupted adaptation in ``out`` (same settings required).
        progress: progress bars and stage lines on stderr.
        simulator_factory: ``(world, rig, seed) -> Simulator`` for the collection (MuJoCo by default).

    Returns the :class:`AdaptReport` that is also written to ``out/report.json``.
    """
    cfg = config or AdaptConfig(minutes=minutes, base=base, epochs=epochs, seed=seed)
    cfg.validate()
    sites = [Path(site)] if isinstance(site, str | os.PathLike) else [Path(s) for s in site]
    if not sites:
        raise InputError("no site given")
    for p in sites:
        if not p.exists():
            raise InputError("no such world file or dataset folder", path=p)
    out = Path(out)
    kinds = {"dataset" if _is_dataset(p) else "world" for p in sites}
    if "dataset" in kinds and len(sites) > 1:
        raise InputError(
            "give one dataset folder, or one or more world files (not several datasets or a mix)"
        )
    kind = kinds.pop()
    site_path = sites[0]
    site_text = ", ".join(str(p) for p in sites)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", path=out)
    if out.is_dir() and any(out.iterdir()) and not resume:
        raise InputError("run folder exists and is not empty (use --resume to continue it)", path=out)
    if replay is not None and not _is_dataset(Path(replay)):
        raise InputError(
            "not a floorline dataset folder (no frames.jsonl / meta.json)", path=replay, field="--replay"
        )
    work = out / "work"
    work.mkdir(parents=True, exist_ok=True)
    settings = {
        "site": [str(p.resolve()) for p in sites],
        "kind": kind,
        "config": asdict(cfg),
        "replay": str(Path(replay).resolve()) if replay is not None else None,
        "rig": rig.to_dict() if rig is not None else None,
    }
    settings_file = work / SETTINGS_NAME
    if settings_file.is_file():
        stored = json.loads(settings_file.read_text())
        if not _same_settings(stored, settings):
            raise InputError(
                "cannot resume: this run folder was started with other settings", path=settings_file
            )
    else:
        _write_json(settings, settings_file)

    from floorline.dataset import Dataset

    seconds: dict[str, float] = {}
    t_all = time.perf_counter()
    cpu_all = time.process_time()
    # 1. collection (world) or the given dataset
    t0 = time.perf_counter()
    if kind == "world":
        from floorline.collect import collect
        from floorline.worlds.schema import load_world

        worlds = [load_world(p) for p in sites]
        names = [w.name for w in worlds]
        if len(set(names)) != len(names):
            raise InputError(f"the site's worlds need distinct names, got {names}")
        rig = rig or RigConfig()
        budget_s = 60.0 * cfg.minutes / len(worlds)
        n = min(
            frames_for_duration(
                w, rig, budget_s, cfg.seed, world_index=i, simulator_factory=simulator_factory
            )
            for i, w in enumerate(worlds)
        )
        _log(
            progress,
            f"collecting {n} frames per world in {', '.join(names)} ({cfg.minutes:g} min of robot time)",
        )
        site_dir = out / "site"
        collect(
            worlds,
            rig,
            site_dir,
            frames_per_world=n,
            seed=cfg.seed,
            resume=site_dir.exists(),
            progress=progress,
            meta={"adapt": {"site": [str(p) for p in sites], "minutes": cfg.minutes}},
            simulator_factory=simulator_factory,
        )
        ds = Dataset.open(site_dir)
    else:
        ds = Dataset.open(site_path)
        if not ds.frames:
            raise InputError("dataset has no frames", path=site_path)
    seconds["collect"] = time.perf_counter() - t0
    robot_minutes = _robot_minutes(ds.frames)
    split = split_site(ds.frames, cfg.holdout_fraction, cfg.guard_m, cfg.guard_deg)
    _log(
        progress,
        f"{len(ds.frames)} frames: {len(split.train_ids)} train, {len(split.heldout_ids)} held out, "
        f"{len(split.dropped_ids)} dropped by the guard band",
    )

    # 2. fine-tune (torch) and export
    t0 = time.perf_counter()
    ft_info = _finetune_stage(ds, split, cfg, out, work, replay, progress)
    seconds["finetune"] = ft_info.pop("_finetune_s")
    seconds["export"] = ft_info.pop("_export_s")

    # 3. scoring on the held-out frames, base and adapted graphs
    t0 = time.perf_counter()
    from floorline.segmentation.runtime import OnnxSegmenter

    base_seg = _base_segmenter(cfg, ds.rig, work)
    adapted_seg = OnnxSegmenter(out / "model.onnx", threads=cfg.threads, name=str(out))
    held = list(split.heldout_ids)
    b_lab, b_gt, b_masks = score_frames(base_seg, ds, held, progress=progress, desc="score base")
    a_lab, a_gt, a_masks = score_frames(adapted_seg, ds, held, progress=progress, desc="score adapted")
    seconds["score"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    k = min(cfg.figure_frames, len(held))
    if k:
        pick = [held[round(i)] for i in np.linspace(0, len(held) - 1, k)]
        draw_before_after(ds, pick, b_masks, a_masks, out / FIGURE_NAME)
    seconds["figure"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - t_all
    # CPU seconds of this process (all threads): on a shared machine the wall time overstates the cost
    seconds["cpu_total"] = time.process_time() - cpu_all

    def gain(a: dict | None, b: dict | None) -> float | None:
        if a is None or b is None or a["miou"] is None or b["miou"] is None:
            return None
        return a["miou"] - b["miou"]

    guards = ["l2sp"] if cfg.l2sp > 0 else []
    if replay is not None and cfg.replay_per_batch > 0:
        guards.append("replay")
    report = AdaptReport(
        site=site_text,
        kind=kind,
        out=str(out),
        model=str(out / "model.pt"),
        onnx=str(out / "model.onnx"),
        frames=len(ds.frames),
        train_frames=len(split.train_ids),
        heldout_frames=len(held),
        guard_dropped=len(split.dropped_ids),
        robot_minutes=robot_minutes,
        base={"labels": b_lab, "gt": b_gt},
        adapted={"labels": a_lab, "gt": a_gt},
        gain_labels=gain(a_lab, b_lab),
        gain_gt=gain(a_gt, b_gt),
        seconds=seconds,
        config=asdict(cfg),
        finetune=ft_info,
        replay=str(replay) if replay is not None else None,
        guards=guards,
    )
    _write_json(report.to_dict(), out / REPORT_NAME)
    _log(progress, _summary(report))
    return report


def _robot_minutes(records: Sequence[Any]) -> float:
    """Robot time covered by the frames: per world, last stamp minus first, summed (minutes)."""
    spans: dict[str, list[float]] = {}
    for r in records:
        spans.setdefault(r.world, []).append(r.stamp)
    return sum(max(s) - min(s) for s in spans.values()) / 60.0


def _base_segmenter(cfg: AdaptConfig, rig: RigConfig, work: Path) -> Any:
    """The base model as deployed: its own graph for ``default``/``.onnx``, else exported to work/."""
    from floorline.segmentation.runtime import DEFAULT_MODEL_PATH, OnnxSegmenter

    if cfg.base == "default":
        return OnnxSegmenter(DEFAULT_MODEL_PATH, threads=cfg.threads, name="default")
    if cfg.base.lower().endswith(".onnx"):
        return OnnxSegmenter(cfg.base, threads=cfg.threads, name=cfg.base)
    path = work / "base.onnx"
    if not path.is_file():
        from floorline.segmentation.export import export_onnx
        from floorline.segmentation.finetune import load_base_model

        export_onnx(load_base_model(cfg.base), path, (rig.camera.width, rig.camera.height))
    return OnnxSegmenter(path, threads=cfg.threads, name=cfg.base)


#: What a setting added after the first run folders were written meant while it did not exist, where
#: that differs from its default today.
_BEFORE_IT_EXISTED: dict[str, Any] = {"floor_guard": False}


def _same_settings(stored: dict[str, Any], settings: dict[str, Any]) -> bool:
    """Whether a run folder's stored settings are ``settings``.

    A setting added to ``AdaptConfig`` after the folder was written is missing from it. The folder was
    made without it, that is, with the value that means "off" (``_BEFORE_IT_EXISTED``; for the
    others, the default they were added with), so the missing key is read as that value: an older
    run resumes unless the new setting is given another value. ``floor_guard`` was added on and off
    by default in the same round, so a folder without it was made without the guard.
    """
    filled = json.loads(json.dumps(stored))
    if isinstance(filled.get("config"), dict):
        for key, value in json.loads(json.dumps(asdict(AdaptConfig()))).items():
            filled["config"].setdefault(key, _BEFORE_IT_EXISTED.get(key, value))
    return bool(filled == json.loads(json.dumps(settings)))


def _finetune_stage(
    ds: Any, split: SiteSplit, cfg: AdaptConfig, out: Path, work: Path, replay: Any, progress: bool
) -> dict[str, Any]:
    """Fine-tune into ``out/model.pt`` (skipped when it is already there) and export ``out/model.onnx``."""
    import torch

    from floorline.dataset import Dataset
    from floorline.labeling.floor_guard import FloorGuardConfig
    from floorline.segmentation.data import AugmentConfig, SegmentationFrames
    from floorline.segmentation.export import export_onnx
    from floorline.segmentation.finetune import FinetuneConfig, finetune, load_base_model
    from floorline.segmentation.models import load_checkpoint, save_checkpoint
    from floorline.segmentation.overhangs import OverhangConfig
    from floorline.segmentation.poles import PoleConfig

    torch.set_num_threads(cfg.threads)
    model_pt = out / "model.pt"
    t0 = time.perf_counter()
    if model_pt.is_file():
        model, ckpt = load_checkpoint(model_pt)
        info = dict(ckpt["extra"].get("finetune", {}))
        _log(progress, "fine-tune already complete (model.pt), skipping")
    else:
        model = load_base_model(cfg.base)
        fcfg = FinetuneConfig(
            epochs=cfg.epochs,
            batch_size=cfg.batch_size,
            lr=cfg.lr,
            l2sp=cfg.l2sp,
            replay_per_batch=cfg.replay_per_batch,
            seed=cfg.seed,
            threads=cfg.threads,
            thin_weight=cfg.thin_weight,
            augment=replace(
                AugmentConfig(),
                squeeze_prob=cfg.squeeze_prob,
                poles=PoleConfig(prob=cfg.pole_prob),
                overhangs=OverhangConfig(prob=cfg.overhang_prob),
            ),
        )
        size = tuple(model.config["input_size"])
        guard = FloorGuardConfig() if cfg.floor_guard else None
        site_frames = SegmentationFrames(ds, split.train_ids, size, fcfg.augment, cfg.seed, floor_guard=guard)
        replay_frames = None
        if replay is not None:
            rds = Dataset.open(replay)
            ids = [f.id for f in rds.frames if f.split in ("train", "val")]
            replay_frames = SegmentationFrames(rds, ids, size, fcfg.augment, cfg.seed + 1, floor_guard=guard)
        _log(progress, f"fine-tuning {model.name} from {cfg.base} for {cfg.epochs} epochs")
        result = finetune(
            model,
            site_frames,
            fcfg,
            replay=replay_frames,
            state_path=work / "finetune_state.pt",
            progress=progress,
        )
        info = {"config": fcfg.to_dict(), **result.to_dict(), "base": cfg.base}
        # the adapted model appears in one rename, only now that every step is done
        save_checkpoint(model_pt, model, extra={"finetune": info})
    t_ft = time.perf_counter() - t0
    t0 = time.perf_counter()
    onnx_path = out / "model.onnx"
    if not onnx_path.is_file():
        _log(progress, "exporting model.onnx")
        info["export_max_abs_diff"] = export_onnx(
            model, onnx_path, (ds.rig.camera.width, ds.rig.camera.height)
        )
    info["_finetune_s"] = t_ft
    info["_export_s"] = time.perf_counter() - t0
    return info


def _summary(r: AdaptReport) -> str:
    def f(x: float | None) -> str:
        return "n/a" if x is None else f"{x:.4f}"

    text = (
        f"held-out meanIoU vs weak labels: base {f(r.base['labels']['miou'])} -> adapted "
        f"{f(r.adapted['labels']['miou'])}"
    )
    if r.base["gt"] is not None:
        text += f"; vs ground truth: base {f(r.base['gt']['miou'])} -> adapted {f(r.adapted['gt']['miou'])}"
    return text + f" ({r.seconds['total']:.0f} s; report {Path(r.out) / REPORT_NAME})"
