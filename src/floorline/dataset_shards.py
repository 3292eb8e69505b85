"""Datasets written by many workers: one shard per world, merged into one dataset (DESIGN §4.3).

A sharded collection (``collect(..., executor=...)``) runs one task per world. The task writes its
world's frames with a :class:`~floorline.dataset.DatasetWriter` into its own shard, a complete little
dataset in ``OUT/.shards/NNNNN-WORLD/`` (ids 0 … frames_per_world - 1, every file atomic, resumable on
its own). The driver merges the shards in world order into ``OUT`` as they come in: a frame's files
are hard-linked (copied across file systems) under the dataset's next id and its ``frames.jsonl``
line is appended after them, exactly as ``DatasetWriter.add`` does, so ids are unique and consecutive,
``meta.json`` counts every frame, and the result is, file for file, the dataset a single process
writes (same frames, same ids, same ``frames.jsonl`` and ``meta.json``). ``OUT/.shards`` is removed
once every world is in.

Shared disk or not: the driver leaves a marker file in ``OUT/.shards``. A task that sees it writes its
shard there; a task on a node that does not (a cluster without a shared file system) writes the shard
in a local temporary folder and returns it as a tar archive, which the driver unpacks into
``OUT/.shards`` before merging. ``shared_disk=False`` makes every task return its archive.

Failures: a world whose task fails is reported (``CollectResult.failed``); the worlds before it are
merged, later finished shards stay in ``OUT/.shards``, and ``collect --resume`` reruns only the worlds
without a complete shard.

:func:`merge_shards` merges any list of datasets with the same rig and label settings the same way.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import socket
import tarfile
import tempfile
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from floorline.dataset import Dataset, DatasetWriter, FrameRecord, _atomic_write_bytes, _rig_close, frame_stem
from floorline.errors import InputError

SHARDS_DIR = ".shards"
# frames.jsonl file keys and the folder each lives in
_FILE_KEYS = (("image", "images"), ("label", "labels"), ("gt", "gt"), ("scan", "scans"))


def shard_name(world_index: int, world_name: str) -> str:
    return f"{world_index:05d}-{world_name}"


class ShardMergeWriter(DatasetWriter):
    """A :class:`DatasetWriter` that can also take frames already encoded in another dataset."""

    def add_from(self, src: Dataset, frame_id: int) -> FrameRecord:
        """Append frame ``frame_id`` of ``src`` under the next id: files first, then its line."""
        if self._closed:
            raise RuntimeError("DatasetWriter is closed")
        row = src._rows[int(frame_id)]
        rec = src.frames[int(frame_id)]  # Dataset.open checked that ids run 0, 1, 2, ...
        fid = self.next_id
        stem = frame_stem(fid)
        files: dict[str, str | None] = {}
        for key, folder in _FILE_KEYS:
            rel = row.get(key)
            if rel is None:
                files[key] = None
                stale = self.path / folder / f"{stem}.png"
                if key == "gt" and stale.exists():
                    stale.unlink()  # as in add(): an earlier attempt's gt must not pass for this frame's
                continue
            source = src.path / rel
            if not source.is_file():
                raise InputError("file missing", path=source)
            dst_rel = f"{folder}/{stem}{Path(rel).suffix}"
            _place(source, self.path / dst_rel)
            files[key] = dst_rel
        out = {"id": fid, "stamp": rec.stamp, "world": rec.world, "pose": list(rec.pose), "split": rec.split}
        self._append_line(json.dumps({**out, **files}, separators=(",", ":")))
        new = FrameRecord(id=fid, stamp=rec.stamp, world=rec.world, pose=rec.pose, split=rec.split)
        self._records.append(new)
        return new


def _place(source: Path, dest: Path) -> None:
    """Put ``source``'s bytes at ``dest`` atomically: a hard link renamed into place (no copy), or a
    copy through a temporary file where the two are on different file systems."""
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        os.link(source, tmp)
    except OSError:
        _atomic_write_bytes(dest, source.read_bytes())
        return
    try:
        os.replace(tmp, dest)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise


def _check_compatible(writer: DatasetWriter, src: Dataset) -> None:
    if not _rig_close(src.rig.to_dict(), writer.rig.to_dict()):
        raise InputError("shard was written with another rig", path=src.path / "rig.yaml")
    label = writer._meta.get("label")
    if label is not None and src.meta.get("label") not in (None, label):
        raise InputError("shard has other label settings", path=src.path / "meta.json", field="label")


def merge_shards(
    shards: Sequence[str | Path], out: str | Path, *, meta: dict[str, Any] | None = None, resume: bool = False
) -> Dataset:
    """Merge dataset folders ``shards`` (same rig and label settings) into the dataset ``out``.

    Frames keep their order, shard after shard, under new consecutive ids. ``meta`` (default: the
    first shard's, with the world names of all) goes into ``meta.json`` with the merged counts. With
    ``resume`` an interrupted merge continues after the frames ``out`` already holds.
    """
    if not shards:
        raise InputError("no shards to merge")
    opened = [Dataset.open(p) for p in shards]
    first = opened[0]
    if meta is None:
        meta = {k: v for k, v in first.meta.items() if k not in ("format", "format_version", "rig", "counts")}
        meta["worlds"] = list(dict.fromkeys(w for ds in opened for w in ds.meta.get("worlds", [])))
        meta["merged_from"] = [str(Path(p)) for p in shards]
    writer = ShardMergeWriter(out, first.rig, meta, resume=resume)
    try:
        skip = writer.next_id
        for ds in opened:
            _check_compatible(writer, ds)
            for rec in ds.frames:
                if skip > 0:
                    skip -= 1
                    continue
                writer.add_from(ds, rec.id)
    finally:
        writer.close()
    return Dataset.open(out)


# --- one task per world ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ShardTask:
    """One world of a sharded collection (picklable; the worker builds the simulator from it).

    Attributes:
        plan: the collection's shared settings (``floorline.collect._Plan``).
        world: the ``World`` (plain data; never a MuJoCo model).
        world_index: its position in the collection (seeds its trajectory and lidar noise).
        shard_dir: where the shard goes when this node sees the driver's disk.
        marker: a file the driver made beside the shards; visible = shared disk.
        shared_disk: False makes the task return its shard as an archive whatever it sees.
    """

    plan: Any
    world: Any
    world_index: int
    shard_dir: str
    marker: str
    shared_disk: bool | None = None

    @property
    def task_name(self) -> str:
        return f"{self.world_index}:{self.world.name}"


@dataclass(frozen=True)
class ShardResult:
    """What a world's task sends back: frames in its shard, frames rendered now, the archive (when the
    shard was written off the driver's disk), seconds of work and the host that did it."""

    world_index: int
    world: str
    frames: int
    written: int
    seconds: float
    host: str
    archive: bytes | None = None


def _shard_meta(plan: Any, world: Any, world_index: int) -> dict[str, Any]:
    from floorline.dataset import label_settings

    return {
        "worlds": [world.name],
        "label": label_settings(plan.label_config),
        "collect": {
            "frames_per_world": plan.frames_per_world,
            "split": plan.split,
            "seed": plan.seed,
            "world": world.name,
            "world_index": world_index,
        },
    }


def _write_shard(task: ShardTask, path: Path) -> tuple[int, int]:
    """Write (or finish) the shard at ``path``; returns (frames in it, frames written now)."""
    plan = task.plan
    resume = path.is_dir() and any(path.iterdir())
    writer = DatasetWriter(path, plan.rig, _shard_meta(plan, task.world, task.world_index), resume=resume)
    written = 0
    try:
        if writer.next_id < plan.frames_per_world:
            for frame in plan.frames(task.world, task.world_index, skip=writer.next_id):
                writer.add(frame)
                written += 1
    finally:
        writer.close()
    return writer.next_id, written


def _pack(folder: Path) -> bytes:
    """The folder as an uncompressed tar (PNG and .npy are already compact; gzip would only cost time)."""
    bio = io.BytesIO()
    with tarfile.open(fileobj=bio, mode="w") as tar:
        tar.add(folder, arcname=".")
    return bio.getvalue()


def _unpack(data: bytes, dest: Path) -> None:
    """Unpack a shard archive into ``dest`` (replacing it), via a temporary folder beside it."""
    tmp = dest.with_name(f".{dest.name}.unpack")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        tar.extractall(tmp, filter="data")  # no absolute paths, links out of the folder, devices
    if dest.exists():
        shutil.rmtree(dest)
    os.replace(tmp, dest)


def collect_shard(task: ShardTask) -> ShardResult:
    """The task of one world: write its shard (see the module docstring) and report."""
    t0 = time.perf_counter()
    host = socket.gethostname()
    if task.shared_disk is not False and os.path.isfile(task.marker):
        frames, written = _write_shard(task, Path(task.shard_dir))
        return ShardResult(task.world_index, task.world.name, frames, written, time.perf_counter() - t0, host)
    with tempfile.TemporaryDirectory(prefix="floorline-shard-") as tmp:
        folder = Path(tmp) / "shard"
        frames, written = _write_shard(task, folder)
        archive = _pack(folder)
    return ShardResult(
        task.world_index, task.world.name, frames, written, time.perf_counter() - t0, host, archive
    )


def _complete_shard(path: Path, plan: Any, world: Any, world_index: int) -> bool:
    """True when ``path`` holds this world's whole shard of this collection."""
    if not (path / "meta.json").is_file():
        return False
    ds = Dataset.open(path)
    return (
        len(ds) >= plan.frames_per_world
        and ds.meta.get("collect") == _shard_meta(plan, world, world_index)["collect"]
    )


def collect_sharded(
    worlds: Sequence[Any],
    plan: Any,
    writer: DatasetWriter,
    done: int,
    *,
    executor: Any,
    workers: int,
    ray_address: str | None,
    shared_disk: bool | None,
    progress: bool,
) -> Any:
    """The sharded collection behind ``collect(..., executor=...)``; returns a ``CollectResult``."""
    from floorline.collect import CollectResult
    from floorline.executors import as_executor

    t_start = time.perf_counter()
    fpw = plan.frames_per_world
    out = writer.path
    root = out / SHARDS_DIR
    root.mkdir(exist_ok=True)
    marker = root / f".driver-{uuid.uuid4().hex}"
    marker.write_text(socket.gethostname() + "\n")
    n = len(worlds)
    next_wi = min(done // fpw, n)  # the first world not wholly in the dataset
    paths = [root / shard_name(i, w.name) for i, w in enumerate(worlds)]
    ready: set[int] = set()
    tasks: list[ShardTask] = []
    for wi in range(next_wi, n):
        if _complete_shard(paths[wi], plan, worlds[wi], wi):
            ready.add(wi)  # finished by an earlier, interrupted run
        else:
            tasks.append(
                ShardTask(plan, worlds[wi], wi, str(paths[wi].resolve()), str(marker.resolve()), shared_disk)
            )
    per_world = {w.name: fpw for w in worlds[:next_wi]}
    failed: list[dict[str, Any]] = []
    written = 0

    def merge_ready() -> None:
        nonlocal next_wi, written
        while next_wi in ready:
            ds = Dataset.open(paths[next_wi])
            _check_compatible(writer, ds)
            skip = max(0, writer.next_id - next_wi * fpw)
            for rec in ds.frames[skip:fpw]:
                writer.add_from(ds, rec.id)
                written += 1
            per_world[worlds[next_wi].name] = fpw
            next_wi += 1

    try:
        merge_ready()
        if tasks:
            ex, owned = as_executor(executor, workers=workers, ray_address=ray_address)
            try:
                outcomes = ex.map_unordered(
                    collect_shard,
                    tasks,
                    progress=progress,
                    desc="collect",
                    unit="world",
                    initial=n - len(tasks),
                    total=n,
                )
                for outcome in outcomes:
                    task: ShardTask = outcome.spec
                    if not outcome.ok:
                        assert outcome.failure is not None
                        failed.append(
                            {
                                "world": task.world.name,
                                "index": task.world_index,
                                "kind": outcome.failure.kind,
                                "reason": outcome.failure.reason,
                            }
                        )
                        continue
                    res: ShardResult = outcome.result
                    if res.archive is not None:
                        _unpack(res.archive, paths[task.world_index])
                    ready.add(task.world_index)
                    merge_ready()
            finally:
                if owned:
                    ex.close()
    finally:
        marker.unlink(missing_ok=True)
        writer.close()
    if not failed and next_wi == n:
        shutil.rmtree(root, ignore_errors=True)
    failed.sort(key=lambda f: f["index"])
    return CollectResult(
        frames=writer.next_id,
        written=written,
        seconds=time.perf_counter() - t_start,
        per_world=per_world,
        failed=failed,
    )
