"""The on-disk dataset (DESIGN §4.3): atomic writing, resuming and reading back.

Layout::

    dataset/
      meta.json        format version, rig, world names, seeds, counts, label settings
      rig.yaml         the rig the frames were taken with
      camera.yaml      ROS camera calibration YAML of the undistorted camera
      frames.jsonl     one JSON object per frame: id, stamp, world, pose [x, y, yaw], image, label, gt, scan, split
      images/000000.png   RGB
      labels/000000.png   weak label (1 drivable, 0 non-drivable, 255 ignore)
      gt/000000.png       simulator ground truth (0/1), only for simulated data
      scans/000000.npy    lidar ranges (float32, inf where no return), in ``LidarMount.angles()`` order

Crash safety: every file is written to a temporary name in its own folder and moved into place with
``os.replace`` (atomic on POSIX), and a frame's line is appended to ``frames.jsonl`` (flushed and
fsynced) only after all of its files exist. ``frames.jsonl`` is therefore the single source of truth:
a frame is in the dataset exactly when its line is complete. An interrupted run leaves a valid, shorter
dataset; ``DatasetWriter(..., resume=True)`` continues after the last complete line and overwrites the
files of a frame that never got its line. ``meta.json`` counts are rewritten on ``close()`` (and on
every resume), so after a crash they may lag behind ``frames.jsonl``; readers count the lines.

Poses are ``(x, y, yaw)`` of ``base_link`` in the world (``map``) frame, metres and radians; stamps are
seconds since the start of the frame's world trajectory.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from floorline.errors import InputError
from floorline.rig import RigConfig

FORMAT_NAME = "floorline-dataset"
FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")
_SUBDIRS = ("images", "labels", "gt", "scans")
# PNG compression: level 3 is ~3x faster to write than the default 6 for rendered frames and only a
# few percent larger; labels are mostly flat and compress well at any level.
_PNG_LEVEL = 3
# Pixel values a weak label (1 drivable, 0 not, 255 ignore) and a ground-truth mask may hold.
_LABEL_VALUES = np.isin(np.arange(256), (0, 1, 255))
_GT_VALUES = np.isin(np.arange(256), (0, 1))
# meta.json entries that a resumed run must repeat exactly: a dataset is one labelling of one collection plan.
_RESUME_MUST_MATCH = ("label", "collect")


@dataclass(frozen=True)
class FrameRecord:
    """One frame's entry in ``frames.jsonl``.

    Attributes:
        id: frame number (file stem ``f"{id:06d}"``), consecutive from 0.
        stamp: seconds since the start of this frame's world trajectory.
        world: name of the world the frame was taken in.
        pose: ``(x, y, yaw)`` of ``base_link`` in the world frame (m, m, rad).
        split: ``train``, ``val`` or ``test``.
    """

    id: int
    stamp: float
    world: str
    pose: tuple[float, float, float]
    split: str


@dataclass(frozen=True)
class Frame:
    """What a collector hands to :meth:`DatasetWriter.add`.

    Attributes:
        image: H×W×3 uint8 RGB (undistorted, the rig camera's size).
        label: H×W uint8 weak label (1 drivable, 0 non-drivable, 255 ignore).
        scan: (N,) float32 lidar ranges in metres, ``inf`` where no return.
        world, pose, stamp, split: as in :class:`FrameRecord`.
        gt: H×W uint8 ground truth (0/1), or None for data without a simulator.
    """

    image: np.ndarray
    label: np.ndarray
    scan: np.ndarray
    world: str
    pose: tuple[float, float, float]
    stamp: float = 0.0
    split: str = "train"
    gt: np.ndarray | None = None


def frame_stem(frame_id: int) -> str:
    return f"{frame_id:06d}"


# --- atomic file helpers -------------------------------------------------------------------------


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and ``os.replace``.

    No temporary file survives a failure (a kill excepted: ``--resume`` and :func:`relabel` sweep
    those); an ``OSError`` (read-only file system, full disk) becomes an ``InputError`` naming ``path``.
    """
    from floorline.io.outputs import atomic_write_bytes

    atomic_write_bytes(path, data)


def _atomic_write_text(path: Path, text: str) -> None:
    _atomic_write_bytes(path, text.encode("utf-8"))


def _encode_png(img: np.ndarray) -> bytes:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, _PNG_LEVEL])
    if not ok:  # pragma: no cover - cv2 fails only on unsupported dtypes, which add() rejects first
        raise InputError("could not encode PNG")
    return buf.tobytes()


def _encode_npy(arr: np.ndarray) -> bytes:
    import io

    bio = io.BytesIO()
    np.save(bio, arr, allow_pickle=False)
    return bio.getvalue()


def _rig_close(a: dict[str, Any], b: dict[str, Any], tol: float = 1e-9) -> bool:
    """Compare two ``RigConfig.to_dict()`` trees with a float tolerance (YAML round trips of degrees)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_rig_close(a[k], b[k], tol) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_rig_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(float(a), float(b), rel_tol=tol, abs_tol=tol)
    return a == b


def _read_jsonl(path: Path) -> tuple[list[dict[str, Any]], int]:
    """Complete lines of ``frames.jsonl`` and the byte length they cover.

    A last line without its newline is the trace of a crash during the append: it is not part of the
    dataset (the writer truncates it on resume). A malformed complete line is corruption: an error.
    """
    data = path.read_bytes()
    rows: list[dict[str, Any]] = []
    good = 0
    pos = 0
    lineno = 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        if nl < 0:
            break  # trailing partial line
        lineno += 1
        line = data[pos:nl].strip()
        if line:
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise InputError(f"line {lineno} is not valid JSON ({exc})", path=path) from exc
            if not isinstance(row, dict):
                raise InputError(f"line {lineno} is not a JSON object", path=path)
            rows.append(row)
        pos = nl + 1
        good = pos
    return rows, good


def _record_from_row(row: dict[str, Any], path: Path, lineno: int) -> FrameRecord:
    try:
        pose = tuple(float(x) for x in row["pose"])
        if len(pose) != 3:
            raise ValueError("pose needs 3 numbers [x, y, yaw]")
        return FrameRecord(
            id=int(row["id"]),
            stamp=float(row["stamp"]),
            world=str(row["world"]),
            pose=pose,
            split=str(row["split"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"line {lineno}: bad frame record ({exc!r})", path=path) from exc


# --- writing -------------------------------------------------------------------------------------


class DatasetWriter:
    """Appends frames to a dataset folder, atomically (see the module docstring).

    Args:
        path: the dataset folder; created if missing. An existing non-empty dataset is refused unless
            ``resume`` is true.
        rig: the rig the frames are taken with; saved as ``rig.yaml`` and ``camera.yaml``. On resume it
            must equal the stored rig.
        meta: extra metadata for ``meta.json`` (e.g. ``seeds``, ``label`` settings, ``worlds``). On
            resume, ``label`` settings must equal the stored ones; other keys are merged in.
        resume: continue an existing dataset after its last complete frame.
    """

    def __init__(
        self, path: str | Path, rig: RigConfig, meta: Mapping[str, Any] | None = None, *, resume: bool = False
    ) -> None:
        self.path = Path(path)
        self.rig = rig
        meta = dict(meta or {})
        self._records: list[FrameRecord] = []
        if self.path.exists() and not self.path.is_dir():
            raise InputError("exists and is not a folder", path=self.path)
        existing = self.path.is_dir() and any(self.path.iterdir())
        jsonl = self.path / "frames.jsonl"
        if existing and not resume:
            raise InputError(
                "dataset folder exists and is not empty (use --resume to continue it)", path=self.path
            )
        if existing and resume:
            if not (self.path / "meta.json").is_file():
                raise InputError("cannot resume: not a floorline dataset (meta.json missing)", path=self.path)
            old = Dataset.open(self.path)
            if not _rig_close(old.rig.to_dict(), rig.to_dict()):
                raise InputError(
                    "cannot resume with a different rig than the one stored", path=self.path / "rig.yaml"
                )
            for key in _RESUME_MUST_MATCH:
                if key in meta and key in old.meta and meta[key] != old.meta[key]:
                    raise InputError(
                        f"cannot resume with {key} settings {meta[key]} (stored: {old.meta[key]})",
                        path=self.path / "meta.json",
                        field=key,
                    )
            merged = dict(old.meta)
            merged.update(
                {k: v for k, v in meta.items() if k not in ("format", "format_version", "rig", "counts")}
            )
            self._meta = merged
            self._records = list(old.frames)
            # Drop a partial last line left by a crash during the append.
            if jsonl.is_file():
                _, good = _read_jsonl(jsonl)
                if good != jsonl.stat().st_size:
                    with open(jsonl, "r+b") as f:
                        f.truncate(good)
                        f.flush()
                        os.fsync(f.fileno())
            self._clean_temp_files()
        else:
            self._meta = meta
        if not existing:
            # A new dataset's skeleton (folders, rig.yaml, camera.yaml, empty frames.jsonl, meta.json)
            # is built under a hidden name and renamed into place: a kill before the rename leaves no
            # folder at all, after it a valid 0-frame dataset that --resume continues (a kill between
            # the first mkdir and meta.json used to leave a folder that neither a rerun nor --resume took).
            from floorline.io.outputs import staged_folder

            final = self.path
            with staged_folder(final) as stage:
                self.path = stage
                try:
                    self._write_skeleton(rig)
                finally:
                    self.path = final
        else:
            for sub in _SUBDIRS:
                (self.path / sub).mkdir(exist_ok=True)
            jsonl.touch(exist_ok=True)
            self._write_meta()
        self._jsonl = open(jsonl, "ab")  # kept open for the writer's lifetime, closed in close()
        self._closed = False

    def _write_skeleton(self, rig: RigConfig) -> None:
        for sub in _SUBDIRS:
            (self.path / sub).mkdir(exist_ok=True)
        _atomic_write_text(self.path / "rig.yaml", yaml.safe_dump(rig.to_dict(), sort_keys=False))
        self._write_camera_yaml()
        (self.path / "frames.jsonl").touch(exist_ok=True)
        self._write_meta()

    # -- properties --
    @property
    def next_id(self) -> int:
        """The id the next :meth:`add` will get (= the number of complete frames)."""
        return len(self._records)

    @property
    def records(self) -> list[FrameRecord]:
        return list(self._records)

    # -- writing --
    def add(self, frame: Frame) -> FrameRecord:
        """Write one frame's files, then its ``frames.jsonl`` line; returns its record."""
        if self._closed:
            raise RuntimeError("DatasetWriter is closed")
        cam = self.rig.camera
        h, w = cam.height, cam.width
        img = np.asarray(frame.image)
        if img.dtype != np.uint8 or img.shape != (h, w, 3):
            raise InputError(
                f"image must be {h}x{w}x3 uint8 to match the calibration, got {img.shape} {img.dtype}",
                field="image",
            )
        label = np.asarray(frame.label)
        if label.dtype != np.uint8 or label.shape != (h, w):
            raise InputError(f"label must be {h}x{w} uint8, got {label.shape} {label.dtype}", field="label")
        gt = None if frame.gt is None else np.asarray(frame.gt)
        if gt is not None and (gt.dtype != np.uint8 or gt.shape != (h, w)):
            raise InputError(f"gt must be {h}x{w} uint8, got {gt.shape} {gt.dtype}", field="gt")
        scan = np.asarray(frame.scan, dtype=np.float32)
        if scan.ndim != 1:
            raise InputError(f"scan must be 1-D, got shape {scan.shape}", field="scan")
        if frame.split not in SPLITS:
            raise InputError(f"split must be one of {', '.join(SPLITS)}, got {frame.split!r}", field="split")
        pose = tuple(float(x) for x in frame.pose)
        if len(pose) != 3 or not all(math.isfinite(x) for x in pose):
            raise InputError(f"pose must be 3 finite numbers, got {frame.pose!r}", field="pose")

        fid = self.next_id
        stem = frame_stem(fid)
        files = {
            "image": f"images/{stem}.png",
            "label": f"labels/{stem}.png",
            "gt": f"gt/{stem}.png" if gt is not None else None,
            "scan": f"scans/{stem}.npy",
        }
        _atomic_write_bytes(self.path / files["image"], _encode_png(img))
        _atomic_write_bytes(self.path / files["label"], _encode_png(label))
        if gt is not None:
            _atomic_write_bytes(self.path / files["gt"], _encode_png(gt))
        else:
            # A stale gt file from an earlier, interrupted attempt at this id must not be read as this frame's.
            stale = self.path / f"gt/{stem}.png"
            if stale.exists():
                stale.unlink()
        _atomic_write_bytes(self.path / files["scan"], _encode_npy(scan))
        rec = FrameRecord(
            id=fid, stamp=float(frame.stamp), world=str(frame.world), pose=pose, split=frame.split
        )
        row = {
            "id": fid,
            "stamp": rec.stamp,
            "world": rec.world,
            "pose": list(pose),
            "split": rec.split,
            **files,
        }
        self._append_line(json.dumps(row, separators=(",", ":")))
        self._records.append(rec)
        return rec

    def _append_line(self, line: str) -> None:
        self._jsonl.write(line.encode("utf-8") + b"\n")
        self._jsonl.flush()
        os.fsync(self._jsonl.fileno())

    def update_meta(self, **items: Any) -> None:
        """Set keys of ``meta.json`` (rewritten atomically now and on close)."""
        self._meta.update(items)
        self._write_meta()

    def close(self) -> None:
        if self._closed:
            return
        self._jsonl.close()
        self._closed = True
        self._write_meta()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals --
    def _write_meta(self) -> None:
        by_split: dict[str, int] = {}
        by_world: dict[str, int] = {}
        for r in self._records:
            by_split[r.split] = by_split.get(r.split, 0) + 1
            by_world[r.world] = by_world.get(r.world, 0) + 1
        worlds = list(self._meta.get("worlds", []))
        for name in by_world:
            if name not in worlds:
                worlds.append(name)
        meta = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            **{
                k: v
                for k, v in self._meta.items()
                if k not in ("format", "format_version", "rig", "counts", "worlds")
            },
            "worlds": worlds,
            "rig": self.rig.to_dict(),
            "counts": {"frames": len(self._records), "by_split": by_split, "by_world": by_world},
        }
        self._meta = {k: v for k, v in meta.items() if k not in ("format", "format_version", "rig", "counts")}
        _atomic_write_text(self.path / "meta.json", json.dumps(meta, indent=2) + "\n")

    def _write_camera_yaml(self) -> None:
        from floorline.geometry.camera_info import write_camera_info

        fd, tmp = tempfile.mkstemp(prefix=".camera.yaml.", suffix=".tmp", dir=self.path)
        os.close(fd)
        try:
            write_camera_info(self.rig.camera.model().undistorted(), tmp)
            os.replace(tmp, self.path / "camera.yaml")
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def _clean_temp_files(self) -> None:
        for folder in (self.path, *(self.path / s for s in _SUBDIRS)):
            if folder.is_dir():
                for p in folder.glob(".*.tmp"):
                    p.unlink()


# --- reading -------------------------------------------------------------------------------------


#: Hidden folder :func:`relabel` writes new labels into before moving them into ``labels/``.
LABEL_STAGING = ".labels.pending"


@dataclass(frozen=True)
class DatasetState:
    """What an interrupted writer left: ``complete`` or ``resumable``, and why.

    Attributes:
        state: ``"complete"`` (every planned frame written, labels of one setting) or ``"resumable"``.
        problems: what is unfinished, each with the command that finishes it (empty when complete).
        notes: harmless traces of an interruption (a partial last line, stale ``meta.json`` counts,
            temporary files), each one sentence.
    """

    state: str
    problems: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def line(self) -> str:
        """One sentence for the command line."""
        parts = [self.state, *self.problems, *self.notes]
        return "; ".join(parts)


class Dataset:
    """A dataset folder opened for reading. Use :meth:`open`.

    ``meta["counts"]`` is always recomputed from ``frames.jsonl`` (the source of truth), so counts a
    killed writer left stale in ``meta.json`` are never used; :meth:`state` says what was left.
    """

    def __init__(self, path: Path, meta: dict[str, Any], rig: RigConfig, rows: list[dict[str, Any]]) -> None:
        self.path = path
        self.meta = meta
        self.rig = rig
        self._rows = {int(r["id"]): r for r in rows}
        self.frames: list[FrameRecord] = [
            _record_from_row(r, path / "frames.jsonl", i + 1) for i, r in enumerate(rows)
        ]
        #: bytes of a last ``frames.jsonl`` line without its newline (an interrupted append); not a frame
        self.partial_tail_bytes = 0
        #: ``meta.json``'s own counts as stored (they lag behind after a kill)
        self.stored_counts = meta.get("counts") if isinstance(meta.get("counts"), dict) else None
        by_split: dict[str, int] = {}
        by_world: dict[str, int] = {}
        for r in self.frames:
            by_split[r.split] = by_split.get(r.split, 0) + 1
            by_world[r.world] = by_world.get(r.world, 0) + 1
        self.meta["counts"] = {"frames": len(self.frames), "by_split": by_split, "by_world": by_world}

    def planned_frames(self) -> int | None:
        """Frames a ``collect`` run planned (frames per world × worlds), or None when not collected."""
        c = self.meta.get("collect")
        if not isinstance(c, dict):
            return None
        try:
            return int(c["frames_per_world"]) * len(c["worlds"])
        except (KeyError, TypeError, ValueError):
            return None

    def state(self) -> DatasetState:
        """Complete or resumable (see :class:`DatasetState`)."""
        problems: list[str] = []
        notes: list[str] = []
        pending = self.meta.get("label_pending")
        if pending is not None:
            problems.append(
                f"an interrupted `floorline label` (to {pending}) may have left labels of two settings: "
                "run `floorline label` again to finish"
            )
        planned = self.planned_frames()
        if planned is not None and len(self.frames) < planned:
            problems.append(
                f"an interrupted collection: {len(self.frames)} of {planned} frames; "
                "continue it with `floorline collect ... --resume`"
            )
        if self.partial_tail_bytes:
            notes.append(
                f"frames.jsonl ends in a partial line ({self.partial_tail_bytes} bytes, an interrupted "
                "append): that frame is not part of the dataset"
            )
        stored = self.stored_counts.get("frames") if self.stored_counts else None
        if stored is not None and stored != len(self.frames):
            notes.append(f"meta.json counts {stored} frames, frames.jsonl holds {len(self.frames)} (stale)")
        temps = [
            p
            for folder in (self.path, *(self.path / d for d in _SUBDIRS))
            if folder.is_dir()
            for p in folder.glob(".*.tmp")
        ]
        if temps:
            notes.append(f"{len(temps)} temporary file(s) of an interrupted write (e.g. {temps[0]})")
        return DatasetState("resumable" if problems else "complete", tuple(problems), tuple(notes))

    def check_trainable(self) -> None:
        """Refuse labels of two settings (an interrupted relabel): training on them is silently wrong."""
        if self.meta.get("label_pending") is not None:
            raise InputError(
                "labels are from an interrupted `floorline label` (two settings may be mixed); "
                "run `floorline label` again first",
                path=self.path / "meta.json",
                field="label_pending",
            )

    @classmethod
    def open(cls, path: str | Path) -> Dataset:
        """Open a dataset folder; errors name the missing or corrupt file."""
        path = Path(path)
        if not path.is_dir():
            raise InputError("dataset folder not found", path=path)
        meta_p = path / "meta.json"
        if not meta_p.is_file():
            raise InputError("not a floorline dataset (meta.json missing)", path=path)
        try:
            meta = json.loads(meta_p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"not valid JSON ({exc})", path=meta_p) from exc
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
            raise InputError(
                f"not a floorline dataset (format must be {FORMAT_NAME!r})", path=meta_p, field="format"
            )
        if meta.get("format_version") != FORMAT_VERSION:
            raise InputError(
                f"unsupported format version {meta.get('format_version')!r} (this floorline reads {FORMAT_VERSION})",
                path=meta_p,
                field="format_version",
            )
        rig = RigConfig.load(path / "rig.yaml")
        cam_p = path / "camera.yaml"
        if cam_p.is_file():
            from floorline.geometry.camera_info import read_camera_info

            cam = read_camera_info(cam_p)
            if (cam.width, cam.height) != (rig.camera.width, rig.camera.height):
                raise InputError(
                    f"calibration is {cam.width}x{cam.height} but rig.yaml says "
                    f"{rig.camera.width}x{rig.camera.height}",
                    path=cam_p,
                )
        jsonl = path / "frames.jsonl"
        if not jsonl.is_file():
            raise InputError("frames.jsonl missing", path=jsonl)
        rows, good = _read_jsonl(jsonl)
        ds = cls(path, meta, rig, rows)
        ds.partial_tail_bytes = jsonl.stat().st_size - good
        ids = [f.id for f in ds.frames]
        if ids != list(range(len(ids))):
            raise InputError("frame ids must run 0, 1, 2, ... in order", path=jsonl)
        return ds

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[FrameRecord]:
        return iter(self.frames)

    def split(self, name: str) -> list[FrameRecord]:
        """Frames of one split."""
        return [f for f in self.frames if f.split == name]

    def _file(self, frame_id: int, key: str) -> Path | None:
        row = self._rows.get(int(frame_id))
        if row is None:
            raise InputError(
                f"no frame with id {frame_id} ({len(self.frames)} frames)", path=self.path / "frames.jsonl"
            )
        rel = row.get(key)
        if rel is None:
            return None
        return self.path / rel

    def _read_png(self, p: Path, flags: int) -> np.ndarray:
        if not p.is_file():
            raise InputError("file missing", path=p)
        data = np.fromfile(p, dtype=np.uint8)
        if data.size == 0:
            raise InputError("empty file (0 bytes), not a PNG image", path=p)
        try:
            img = cv2.imdecode(data, flags)
        except cv2.error:
            img = None
        if img is None:
            raise InputError("not a readable PNG image", path=p)
        return img

    def image(self, frame_id: int) -> np.ndarray:
        """H×W×3 uint8 RGB; refused if its size disagrees with the calibration."""
        p = self._file(frame_id, "image")
        img = self._read_png(p, cv2.IMREAD_COLOR)
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        self._check_size(img, p)
        return img

    def label(self, frame_id: int) -> np.ndarray:
        """H×W uint8 weak label (1 drivable, 0 non-drivable, 255 ignore)."""
        p = self._file(frame_id, "label")
        m = self._read_png(p, cv2.IMREAD_UNCHANGED)
        self._check_mask(m, p)
        self._check_values(m, p, _LABEL_VALUES, "0, 1 or 255")
        return m

    def gt(self, frame_id: int) -> np.ndarray | None:
        """H×W uint8 ground truth (0/1), or None when the frame has none."""
        p = self._file(frame_id, "gt")
        if p is None:
            return None
        m = self._read_png(p, cv2.IMREAD_UNCHANGED)
        self._check_mask(m, p)
        self._check_values(m, p, _GT_VALUES, "0 or 1")
        return m

    def scan(self, frame_id: int) -> np.ndarray:
        """(N,) float32 ranges in metres (inf = no return)."""
        p = self._file(frame_id, "scan")
        if not p.is_file():
            raise InputError("file missing", path=p)
        try:
            arr = np.load(p, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"not a readable .npy array ({exc})", path=p) from exc
        if arr.ndim != 1:
            raise InputError(f"scan must be 1-D, got shape {arr.shape}", path=p)
        return arr.astype(np.float32, copy=False)

    def _check_size(self, img: np.ndarray, p: Path) -> None:
        w, h = self.rig.camera.width, self.rig.camera.height
        if img.shape[:2] != (h, w):
            raise InputError(
                f"image is {img.shape[1]}x{img.shape[0]} but the calibration says {w}x{h}", path=p
            )

    @staticmethod
    def _check_values(m: np.ndarray, p: Path, allowed: np.ndarray, words: str) -> None:
        bad = ~allowed[m]  # a 256-entry lookup: one pass, no sort
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise InputError(f"pixel ({c}, {r}) has value {int(m[r, c])}; must be {words}", path=p)

    def _check_mask(self, m: np.ndarray, p: Path) -> None:
        if m.ndim != 2 or m.dtype != np.uint8:
            raise InputError(f"mask must be single-channel 8-bit, got shape {m.shape} {m.dtype}", path=p)
        self._check_size(m, p)


# --- relabelling ---------------------------------------------------------------------------------


def relabel(dataset: Dataset | str | Path, config: Any, progress: bool = False) -> int:
    """Recompute every frame's weak label from its stored scan with ``config`` (a ``LabelConfig``).

    Atomic and resumable (issue 12): ``meta.json`` first records ``label_pending`` (the new settings);
    the new labels are written to the hidden folder ``.labels.pending/`` (one atomic file each, so a
    file there is complete), then moved over ``labels/`` one ``os.replace`` at a time, and only then
    does ``meta.json`` name the new settings. Until that last write a reader sees ``label_pending``
    (:meth:`Dataset.state` says "resumable", training refuses); running ``relabel`` again with the same
    settings keeps the staged labels and finishes, with other settings it starts over.
    Returns the number of frames relabelled.
    """
    import shutil

    from floorline.io.outputs import writing
    from floorline.labeling import weak_label

    ds = dataset if isinstance(dataset, Dataset) else Dataset.open(dataset)
    settings = label_settings(config)
    stage = ds.path / LABEL_STAGING
    meta = {k: v for k, v in ds.meta.items() if k != "counts"}
    meta["counts"] = ds.meta["counts"]
    with writing(stage):
        if meta.get("label_pending") != settings and stage.exists():
            shutil.rmtree(stage)  # staged labels of other settings
        meta["label_pending"] = settings
        _atomic_write_text(ds.path / "meta.json", json.dumps(meta, indent=2) + "\n")
        stage.mkdir(exist_ok=True)
        for p in stage.glob(".*.tmp"):
            p.unlink()  # a kill during a staged write
    frames: Any = ds.frames
    if progress:
        import sys

        from tqdm import tqdm

        frames = tqdm(frames, desc="label", unit="frame", file=sys.stderr)
    for rec in frames:
        staged = stage / f"{frame_stem(rec.id)}.png"
        if staged.exists():
            continue  # written by an interrupted run with these settings
        mask = weak_label(ds.scan(rec.id), ds.rig, config)
        _atomic_write_bytes(staged, _encode_png(np.asarray(mask, dtype=np.uint8)))
    with writing(ds.path / "labels"):
        for rec in ds.frames:
            staged = stage / f"{frame_stem(rec.id)}.png"
            if staged.exists():  # absent when an interrupted commit moved it already
                os.replace(staged, ds._file(rec.id, "label"))
    meta["label"] = settings
    del meta["label_pending"]
    _atomic_write_text(ds.path / "meta.json", json.dumps(meta, indent=2) + "\n")
    shutil.rmtree(stage, ignore_errors=True)
    ds.meta = meta
    return len(ds.frames)


def label_settings(config: Any) -> dict[str, Any]:
    """A ``LabelConfig`` (a dataclass) as a JSON-ready dictionary for ``meta.json``."""
    from dataclasses import asdict, is_dataclass

    if is_dataclass(config):
        d = asdict(config)
    else:
        d = dict(config)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
