"""Collecting a weakly-labelled dataset in simulation: wander trajectories and the collection loop.

Per world the robot runs a *wander* trajectory made of short drives:

1. an **anchor**: a position sampled uniformly over the free space reachable from the world's start
   (a 0.1 m grid of clearance queries, its 8-connected component around the start), accepted when its
   clearance (robot centre to the nearest surface, 2D) is at least ``radius + margin``; the heading is chosen from a 360° lidar
   sweep at that spot (two 270° scans, yaw 0 and π): with probability ``1 - open_view_prob`` it points
   at a surface whose range is near a target drawn uniformly from ``target_range_m`` (plus a jitter
   within ±``heading_jitter_rad`` so the junction is not always centred), otherwise it is uniform.
   Frames therefore show floor/obstacle junctions from about half a metre up to several metres away,
   seen straight on and obliquely, and some views across open floor.
2. from the anchor, up to ``max_drive_frames - 1`` **drives**: the robot moves with ``Simulator.step``
   at a random speed and yaw rate for a random distance, in small time steps; a step that brings the
   clearance below ``radius + margin`` (or collides, or leaves less than ``lookahead_m`` of free
   travel straight ahead) is undone and ends the drive. One frame is taken at
   the anchor and after each drive, so consecutive frames approach the same obstacle.

Every frame's pose is collision-free with the margin. All random choices come from
``numpy.random.default_rng([seed, world_index])`` and the simulator's seed :func:`sim_seed`,
so the same seed gives the same frames. Frame stamps are seconds of driving since the start of the
world's trajectory; a jump to a new anchor counts ``1 / camera.rate_hz`` (it is a teleport).

Resume: the loop is replayed deterministically; frames already in the dataset skip the render, label and
write (but still take their scans, so the lidar noise stream stays in step), and worlds already complete
are skipped without building their simulator.

Simulator ground truth (``ground_truth_mask(render.floor)``: drivable floor, which excludes the floor
beneath an overhang, see ``Render.floor``) is stored for evaluation only; training reads the weak labels.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from floorline.dataset import SPLITS, DatasetWriter, Frame, label_settings
from floorline.errors import InputError
from floorline.rig import RigConfig

STYLES = ("office", "home", "corridor", "field")
#: What ``--style mixed`` means: the indoor styles (``field`` is asked for by name, so existing
#: mixed collections keep their worlds).
MIXED_STYLES = ("office", "home", "corridor")


@dataclass(frozen=True)
class WanderConfig:
    """Parameters of the wander trajectories (metres, seconds, radians).

    Attributes:
        margin_m: clearance kept beyond the robot radius at every frame pose.
        open_view_prob: chance that an anchor's heading is uniform instead of aimed at a surface.
        target_range_m: range of distances to the aimed-at surface.
        heading_jitter_rad: the aimed heading is off the surface's beam by up to this much.
        max_drive_frames: frames per anchor (the anchor plus drives).
        drive_m: distance range of one drive.
        dt_s: integration step of a drive.
        max_anchor_tries: rejection-sampling budget for a free anchor.
        cell_m: grid cell of the reachable-free-space map anchors are drawn from.
        lookahead_m: a drive also stops when the robot would touch something this far straight ahead.
    """

    margin_m: float = 0.1
    open_view_prob: float = 0.2
    target_range_m: tuple[float, float] = (0.5, 4.0)
    heading_jitter_rad: float = math.radians(30.0)
    max_drive_frames: int = 4
    drive_m: tuple[float, float] = (0.15, 0.6)
    dt_s: float = 0.05
    max_anchor_tries: int = 5000
    cell_m: float = 0.1
    lookahead_m: float = 0.35


@dataclass(frozen=True)
class PlannedPose:
    """A frame's pose on the trajectory: ``(x, y, yaw)`` in the world frame and its stamp (s)."""

    pose: tuple[float, float, float]
    stamp: float


class WanderTrajectory:
    """Generates collision-free frame poses in one world by driving the simulator (see module doc)."""

    def __init__(
        self, sim: Any, world: Any, rig: RigConfig, rng: np.random.Generator, config: WanderConfig
    ) -> None:
        self.sim = sim
        self.world = world
        self.rig = rig
        self.rng = rng
        self.cfg = config
        self.min_clear = rig.robot.radius_m + config.margin_m
        self.clock = 0.0
        self._angles = np.asarray(rig.lidar.angles(), dtype=float)
        self._cells: np.ndarray | None = None

    def __iter__(self) -> Iterator[PlannedPose]:
        while True:
            anchor = self._anchor()
            self.sim.set_pose(anchor)
            self.clock += 1.0 / self.rig.camera.rate_hz
            yield PlannedPose(tuple(float(v) for v in self.sim.pose()), self.clock)
            for _ in range(self.cfg.max_drive_frames - 1):
                if not self._drive():
                    break
                yield PlannedPose(tuple(float(v) for v in self.sim.pose()), self.clock)

    # -- anchors --
    def _free_cells(self) -> np.ndarray:
        """Centres (K, 2) of the ``cell_m`` grid cells the robot can reach from the world's start.

        A cell is free when its clearance is at least ``radius + margin``; reachable cells are the
        8-connected free component of the start (or of the free cell nearest to it). Sampling only
        these keeps anchors inside the building even where its outline is not the floor's rectangle.
        """
        from scipy import ndimage

        xmin, ymin, xmax, ymax = self.world.bounds()
        c = self.cfg.cell_m
        xs = np.arange(xmin + c / 2, xmax, c)
        ys = np.arange(ymin + c / 2, ymax, c)
        gx, gy = np.meshgrid(xs, ys)
        centres = np.column_stack([gx.ravel(), gy.ravel()])
        free = (self.sim.clearance_many(centres) >= self.min_clear).reshape(gx.shape)
        if not free.any():
            raise InputError(
                f"no free space with clearance >= {self.min_clear:.2f} m for the robot",
                field=f"world {self.world.name}",
            )
        comp, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
        d2 = (gx - self.world.start[0]) ** 2 + (gy - self.world.start[1]) ** 2
        d2[~free] = np.inf
        seed_cell = np.unravel_index(int(np.argmin(d2)), free.shape)
        reach = comp == comp[seed_cell]
        return centres[reach.ravel()]

    def _free_xy(self) -> tuple[float, float]:
        if self._cells is None:
            self._cells = self._free_cells()
        c = self.cfg.cell_m
        batch = 64
        for _ in range(max(1, self.cfg.max_anchor_tries // batch)):
            pick = self._cells[self.rng.integers(0, len(self._cells), batch)]
            xy = pick + self.rng.uniform(-c / 2, c / 2, size=(batch, 2))
            ok = np.flatnonzero(self.sim.clearance_many(xy) >= self.min_clear)
            if ok.size:
                return float(xy[ok[0], 0]), float(xy[ok[0], 1])
        raise InputError(
            f"no pose with clearance >= {self.min_clear:.2f} m found in {self.cfg.max_anchor_tries} tries",
            field=f"world {self.world.name}",
        )

    def _anchor(self) -> tuple[float, float, float]:
        x, y = self._free_xy()
        if self.rng.random() < self.cfg.open_view_prob:
            return (x, y, float(self.rng.uniform(-math.pi, math.pi)))
        # A 360° sweep from two 270° scans, beam angles in the world frame.
        headings, ranges = [], []
        for yaw in (0.0, math.pi):
            self.sim.set_pose((x, y, yaw))
            r = np.asarray(self.sim.scan(), dtype=float)
            headings.append(self._angles + yaw)
            ranges.append(r)
        h = np.concatenate(headings)
        r = np.concatenate(ranges)
        ok = np.isfinite(r) & (r > 0)
        target = self.rng.uniform(*self.cfg.target_range_m)
        jitter = self.rng.uniform(-self.cfg.heading_jitter_rad, self.cfg.heading_jitter_rad)
        if not ok.any():
            return (x, y, float(self.rng.uniform(-math.pi, math.pi)))
        cand = np.flatnonzero(ok)
        # Among beams whose range is within 10 % of the target pick one at random, else the nearest one.
        err = np.abs(r[cand] - target)
        near = cand[err <= 0.1 * target]
        beam = int(self.rng.choice(near)) if near.size else int(cand[np.argmin(err)])
        yaw = math.remainder(float(h[beam]) + jitter, 2 * math.pi)
        return (x, y, yaw)

    # -- drives --
    def _blocked_ahead(self) -> bool:
        """True when the robot would touch something within ``lookahead_m`` straight ahead: frames
        taken closer than that to a wall show almost no floor."""
        x, y, yaw = self.sim.pose()
        ahead = np.array([x, y]) + self.cfg.lookahead_m * np.array([math.cos(yaw), math.sin(yaw)])
        return self.sim.clearance(ahead) < self.rig.robot.radius_m

    def _drive(self) -> bool:
        """One short drive; False when it was stopped before half the shortest drive (no new frame)."""
        robot = self.rig.robot
        dist = self.rng.uniform(*self.cfg.drive_m)
        v = self.rng.uniform(0.4, 1.0) * robot.max_speed_mps
        omega = self.rng.uniform(-0.5, 0.5) * robot.max_yaw_rate_rps
        n = max(1, math.ceil(dist / (v * self.cfg.dt_s)))
        start = self.sim.pose()[:2]
        for _ in range(n):
            before = tuple(float(c) for c in self.sim.pose())
            collided = self.sim.step(v, omega, self.cfg.dt_s)
            if collided or self.sim.clearance() < self.min_clear or self._blocked_ahead():
                self.sim.set_pose(before)
                break
            self.clock += self.cfg.dt_s
        # A drive cut short after a few centimetres would give a near-duplicate frame.
        return float(np.hypot(*(self.sim.pose()[:2] - start))) >= 0.5 * self.cfg.drive_m[0]


def sim_seed(seed: int, world_index: int) -> int:
    """The simulator's (lidar noise) seed for a world: distinct for every (seed, world index) pair."""
    return int(np.random.SeedSequence([seed, world_index]).generate_state(1)[0])


def parse_styles(style: str) -> list[str]:
    """``office``, ``office,home,field`` or ``mixed`` (the indoor styles in turn, ``MIXED_STYLES``)."""
    if style.strip() == "mixed":
        return list(MIXED_STYLES)
    styles = [s.strip() for s in style.split(",") if s.strip()]
    bad = [s for s in styles if s not in STYLES]
    if not styles or bad:
        raise InputError(
            f"unknown style {', '.join(bad) or style!r} (valid: {', '.join(STYLES)}, mixed)", field="--style"
        )
    return styles


def world_seed(seed: int, index: int, split: str) -> int:
    """Seed of the ``index``-th generated world.

    Validation worlds get their own seed range so that ``--split val --seed S`` never regenerates the
    training worlds of ``--split train --seed S`` (both use the training appearance).
    """
    return seed + index + (1_000_000 if split == "val" else 0)


def generate_worlds(n: int, style: str, seed: int, split: str) -> list[tuple[Any, int]]:
    """``n`` generated worlds with their seeds; styles cycle through ``parse_styles(style)``."""
    from floorline.worlds.generator import generate_world

    if n < 1:
        raise InputError(f"must be at least 1, got {n}", field="--generate")
    styles = parse_styles(style)
    # The world generator knows train/test appearance; validation worlds use the training appearance.
    gen_split = "test" if split == "test" else "train"
    out = []
    for i in range(n):
        s = world_seed(seed, i, split)
        out.append((generate_world(styles[i % len(styles)], s, gen_split), s))
    return out


@dataclass
class CollectResult:
    """What a collection run did: frames in the dataset, frames written now, wall seconds of the whole run.

    ``failed`` lists the worlds whose task failed in a sharded run (``world``, ``index``, ``kind``,
    ``reason``); the dataset then holds the worlds before the first failed one, and a run with
    ``resume`` retries the failed worlds and reuses the finished shards.
    """

    frames: int
    written: int
    seconds: float
    per_world: dict[str, int] = field(default_factory=dict)
    failed: list[dict[str, Any]] = field(default_factory=list)

    @property
    def frames_per_s(self) -> float:
        return self.written / self.seconds if self.seconds > 0 else float("nan")


def world_frames(
    world: Any,
    world_index: int,
    rig: RigConfig,
    *,
    frames_per_world: int,
    split: str,
    seed: int,
    label_config: Any,
    wander: WanderConfig,
    simulator_factory: Callable[..., Any],
    skip: int = 0,
) -> Iterator[Frame]:
    """The frames of the ``world_index``-th world of a collection, from frame ``skip`` on.

    The trajectory and the lidar noise depend only on ``(seed, world_index)``, so any process gives
    the same frames. Frames before ``skip`` are replayed without rendering (their scans are still
    taken, to keep the noise stream in step).
    """
    from floorline.labeling import ground_truth_mask, weak_label

    rng = np.random.default_rng([seed, world_index])
    sim = simulator_factory(world, rig, seed=sim_seed(seed, world_index))
    try:
        traj = iter(WanderTrajectory(sim, world, rig, rng, wander))
        for k in range(frames_per_world):
            planned = next(traj)
            ranges = np.asarray(sim.scan(), dtype=np.float32)
            if k < skip:
                continue  # already written; the scan above keeps the noise stream in step
            render = sim.render()
            label = np.asarray(weak_label(ranges, rig, label_config), dtype=np.uint8)
            gt = np.asarray(ground_truth_mask(render.floor), dtype=np.uint8)
            yield Frame(
                image=render.rgb,
                label=label,
                scan=ranges,
                world=world.name,
                pose=planned.pose,
                stamp=planned.stamp,
                split=split,
                gt=gt,
            )
    finally:
        sim.close()


def collect(
    worlds: Sequence[Any],
    rig: RigConfig,
    out: str | Path,
    *,
    frames_per_world: int,
    split: str = "train",
    seed: int = 0,
    label_config: Any = None,
    resume: bool = False,
    progress: bool = True,
    wander: WanderConfig | None = None,
    meta: dict[str, Any] | None = None,
    simulator_factory: Callable[..., Any] | None = None,
    save_worlds: bool = False,
    executor: Any = None,
    workers: int = 1,
    ray_address: str | None = None,
    shared_disk: bool | None = None,
) -> CollectResult:
    """Drive each world's wander trajectory and write ``frames_per_world`` labelled frames per world.

    Args:
        worlds: ``World`` objects (from ``load_world`` or ``generate_world``).
        rig: the sensor rig.
        out: dataset folder (created; an existing one needs ``resume``).
        frames_per_world: frames per world (≥ 1).
        split: the dataset split recorded on every frame.
        seed: seeds the trajectories and the simulator (lidar noise).
        label_config: ``LabelConfig`` of the weak labels (default settings when None).
        resume: continue an interrupted dataset (the same worlds, seed and settings are required).
        meta: extra ``meta.json`` entries (e.g. world seeds and sources).
        simulator_factory: ``(world, rig, seed) -> Simulator``; the MuJoCo simulator by default (a
            module-level function when the worlds run in other processes).
        save_worlds: also write each world as ``worlds/NAME.yaml`` in the dataset (for generated
            worlds, so that every frame can be replayed).
        executor: None (or ``local`` with ``workers=1``) collects here, world after world; otherwise
            ``local``/``ray`` or an ``Executor``: one task per world writes its own shard, and the
            shards are merged in world order (:mod:`floorline.dataset_shards`) into the same dataset,
            frame for frame, as the single-process run.
        workers, ray_address: for an executor given by name.
        shared_disk: whether the executor's workers see ``out``; None finds out per task, False makes
            every task send its shard back to this process as an archive.
    """
    from floorline.labeling import LabelConfig

    if frames_per_world < 1:
        raise InputError(f"must be at least 1, got {frames_per_world}", field="--frames-per-world")
    if split not in SPLITS:
        raise InputError(f"must be one of {', '.join(SPLITS)}, got {split!r}", field="--split")
    if not worlds:
        raise InputError("no worlds to collect in")
    cfg = label_config if label_config is not None else LabelConfig()
    wcfg = wander or WanderConfig()
    if simulator_factory is None:
        from floorline.sim import Simulator

        simulator_factory = Simulator
    names = [w.name for w in worlds]
    full_meta = {
        **(meta or {}),
        "worlds": names,
        "label": label_settings(cfg),
        "collect": {"frames_per_world": frames_per_world, "split": split, "seed": seed, "worlds": names},
        "seeds": {**(meta or {}).get("seeds", {}), "collect": seed},
    }
    here = executor is None or (executor == "local" and workers <= 1)
    if here:
        writer = DatasetWriter(out, rig, full_meta, resume=resume)
    else:
        from floorline.dataset_shards import ShardMergeWriter

        writer = ShardMergeWriter(out, rig, full_meta, resume=resume)
    done = writer.next_id
    total = frames_per_world * len(worlds)
    if done > total:
        writer.close()
        raise InputError(f"dataset already holds {done} frames, more than this run's {total}", path=out)
    if save_worlds:
        from floorline.worlds.schema import save_world

        try:
            for w in worlds:
                save_world(w, Path(out) / "worlds" / f"{w.name}.yaml")
        except BaseException:
            writer.close()
            raise
    plan = _Plan(
        rig=rig,
        frames_per_world=frames_per_world,
        split=split,
        seed=seed,
        label_config=cfg,
        wander=wcfg,
        simulator_factory=simulator_factory,
    )
    if here:
        return _collect_here(worlds, plan, writer, done, progress)
    from floorline.dataset_shards import collect_sharded

    return collect_sharded(
        worlds,
        plan,
        writer,
        done,
        executor=executor,
        workers=workers,
        ray_address=ray_address,
        shared_disk=shared_disk,
        progress=progress,
    )


@dataclass(frozen=True)
class _Plan:
    """What every world of one collection shares (picklable: it travels with each world's task)."""

    rig: RigConfig
    frames_per_world: int
    split: str
    seed: int
    label_config: Any
    wander: WanderConfig
    simulator_factory: Callable[..., Any]

    def frames(self, world: Any, world_index: int, skip: int = 0) -> Iterator[Frame]:
        return world_frames(
            world,
            world_index,
            self.rig,
            frames_per_world=self.frames_per_world,
            split=self.split,
            seed=self.seed,
            label_config=self.label_config,
            wander=self.wander,
            simulator_factory=self.simulator_factory,
            skip=skip,
        )


def _collect_here(
    worlds: Sequence[Any], plan: _Plan, writer: DatasetWriter, done: int, progress: bool
) -> CollectResult:
    """The single-process collection: world after world, straight into the dataset."""
    from tqdm import tqdm

    fpw = plan.frames_per_world
    total = fpw * len(worlds)
    written = 0
    t_start = time.perf_counter()
    per_world: dict[str, int] = {}
    bar = tqdm(total=total, initial=done, desc="collect", unit="frame", file=sys.stderr, disable=not progress)
    try:
        for wi, world in enumerate(worlds):
            first = wi * fpw
            per_world[world.name] = fpw
            if first + fpw <= done:
                continue  # world complete in an earlier run
            for frame in plan.frames(world, wi, skip=max(0, done - first)):
                writer.add(frame)
                written += 1
                bar.update(1)
    finally:
        bar.close()
        writer.close()
    seconds = time.perf_counter() - t_start
    return CollectResult(frames=writer.next_id, written=written, seconds=seconds, per_world=per_world)
