"""Optional recording of a run to a rerun ``.rrd`` file (``--rerun FILE.rrd`` on ``navigate``, ``collect``).

``rerun-sdk`` is the optional extra ``floorline[rerun]``; without it :meth:`Recorder.open` raises an
:class:`~floorline.errors.InputError` saying how to install it, and callers that were not asked to
record use :class:`NullRecorder`, whose methods do nothing. Open a file in the viewer with
``rerun FILE.rrd``.

Entities (times on the ``time`` timeline, seconds of the run):

- ``camera/image`` (RGB) and ``camera/mask`` (segmentation: 1 drivable, 0 not, 255 ignore, with an
  annotation context naming and colouring the classes);
- ``world/...`` in the ``map`` frame (REP 103: x forward, y left, z up; metres): ``world/scan`` (lidar
  points), ``world/occupancy`` (cells with occupancy probability above 0.5, one point per cell),
  ``world/paths/<name>`` (line strips), ``world/robot`` (the base_link pose as a transform, with a
  heading arrow) and ``world/trajectory`` (the poses so far);
- ``map/occupancy``: the probability grid as a grey image, free white and occupied black, north up (the
  grid's row 0 is its lowest y, so the image is flipped vertically, as a map_server PGM).
"""

from __future__ import annotations

import math
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from floorline.errors import InputError

TIMELINE = "time"
#: Mask classes: (id, label, RGB colour).
MASK_CLASSES = (
    (0, "not drivable", (220, 60, 50)),
    (1, "drivable", (60, 200, 90)),
    (255, "ignore", (0, 0, 0)),
)


def _import_rerun(path: Path) -> ModuleType:
    try:
        import rerun as rr
    except ImportError as exc:
        raise InputError(
            f"recording needs the rerun SDK: install floorline[rerun] (pip install 'floorline[rerun]'; {exc})",
            path=path,
            field="--rerun",
        ) from exc
    return rr


class NullRecorder:
    """The recorder used when nothing is recorded: every method does nothing."""

    def log_frame(self, t: float, rgb: ArrayLike, mask: ArrayLike | None = None) -> None:
        """Nothing (see :meth:`Recorder.log_frame`)."""

    def log_scan(self, t: float, pose: ArrayLike, ranges: ArrayLike, angles: ArrayLike) -> None:
        """Nothing (see :meth:`Recorder.log_scan`)."""

    def log_occupancy(self, t: float, prob: ArrayLike, origin: ArrayLike, resolution: float) -> None:
        """Nothing (see :meth:`Recorder.log_occupancy`)."""

    def log_path(self, t: float, name: str, xy: ArrayLike) -> None:
        """Nothing (see :meth:`Recorder.log_path`)."""

    def log_pose(self, t: float, pose: ArrayLike) -> None:
        """Nothing (see :meth:`Recorder.log_pose`)."""

    def close(self) -> None:
        """Nothing."""

    def __enter__(self) -> NullRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Recorder(NullRecorder):
    """Writes a rerun recording to a ``.rrd`` file. Use :meth:`open`."""

    def __init__(self, rr: ModuleType, stream: Any, path: Path) -> None:
        self._rr = rr
        self._rec = stream
        self.path = path
        self._trail: list[tuple[float, float, float]] = []
        self._closed = False

    @classmethod
    def open(cls, path: str | Path, application_id: str = "floorline") -> Recorder:
        """Start a recording into ``path`` (``.rrd``); raises InputError without ``rerun-sdk``."""
        path = Path(path)
        if path.suffix != ".rrd":
            raise InputError("a rerun recording file must end in .rrd", path=path, field="--rerun")
        if not path.parent.is_dir():
            raise InputError("folder of the recording does not exist", path=path, field="--rerun")
        rr = _import_rerun(path)
        stream = rr.RecordingStream(application_id=application_id)
        rr.save(str(path), recording=stream)
        self = cls(rr, stream, path)
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        ctx = rr.AnnotationContext([(i, label, color) for i, label, color in MASK_CLASSES])
        self._log("camera/mask", ctx, static=True)
        self._log(
            "world/robot/heading",
            rr.Arrows3D(origins=[[0.0, 0.0, 0.0]], vectors=[[0.3, 0.0, 0.0]], colors=[[255, 200, 0]]),
            static=True,
        )
        return self

    # -- internals --
    def _log(self, entity: str, data: Any, static: bool = False) -> None:
        if self._closed:
            raise RuntimeError("Recorder is closed")
        self._rr.log(entity, data, static=static, recording=self._rec)

    def _time(self, t: float) -> None:
        rr = self._rr
        if hasattr(rr, "set_time"):  # rerun >= 0.23
            rr.set_time(TIMELINE, duration=float(t), recording=self._rec)
        else:
            rr.set_time_seconds(TIMELINE, float(t), recording=self._rec)

    # -- logging --
    def log_frame(self, t: float, rgb: ArrayLike, mask: ArrayLike | None = None) -> None:
        """A camera image (H×W×3 uint8 RGB) and, if given, its mask (H×W uint8: 1, 0, 255)."""
        self._time(t)
        self._log("camera/image", self._rr.Image(np.asarray(rgb, dtype=np.uint8)))
        if mask is not None:
            self._log("camera/mask", self._rr.SegmentationImage(np.asarray(mask, dtype=np.uint8)))

    def log_scan(self, t: float, pose: ArrayLike, ranges: ArrayLike, angles: ArrayLike) -> None:
        """Lidar returns as map points: ``pose`` = (x, y, yaw) of the laser frame in the map (m, rad),
        ``ranges`` (m, inf/NaN = no return) at beam ``angles`` (rad, counter-clockwise from the laser x)."""
        self._time(t)
        x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
        r = np.asarray(ranges, dtype=float).reshape(-1)
        a = np.asarray(angles, dtype=float).reshape(-1)
        if r.shape != a.shape:
            raise InputError(f"ranges {r.shape} and angles {a.shape} differ in length", field="scan")
        ok = np.isfinite(r)
        pts = np.column_stack(
            [x + r[ok] * np.cos(yaw + a[ok]), y + r[ok] * np.sin(yaw + a[ok]), np.zeros(int(ok.sum()))]
        )
        self._log("world/scan", self._rr.Points3D(pts, colors=[[255, 80, 80]], radii=0.02))

    def log_occupancy(self, t: float, prob: ArrayLike, origin: ArrayLike, resolution: float) -> None:
        """An occupancy probability grid ``prob[row, col]`` (row 0 at the lowest y), its cell (0, 0)
        corner at ``origin`` = (x, y[, yaw]) in the map (m; a yaw other than 0 is refused) and
        ``resolution`` (m per cell)."""
        p = np.asarray(prob, dtype=float)
        o = np.asarray(origin, dtype=float).reshape(-1)
        if p.ndim != 2:
            raise InputError(f"occupancy must be a 2-D grid, got shape {p.shape}", field="prob")
        if o.size == 3 and abs(o[2]) > 1e-12:
            raise InputError(f"rotated grid origins are not supported (yaw {o[2]})", field="origin")
        if not (resolution > 0):
            raise InputError(f"must be positive, got {resolution}", field="resolution")
        self._time(t)
        grey = np.rint(255.0 * (1.0 - np.clip(p, 0.0, 1.0))).astype(np.uint8)
        self._log("map/occupancy", self._rr.Image(np.ascontiguousarray(np.flipud(grey))))
        rows, cols = np.nonzero(p > 0.5)
        pts = np.column_stack(
            [o[0] + (cols + 0.5) * resolution, o[1] + (rows + 0.5) * resolution, np.zeros(rows.size)]
        )
        shade = np.rint(255.0 * (1.0 - p[rows, cols])).astype(np.uint8)
        colors = np.column_stack([np.full(rows.size, 40, np.uint8), shade // 2, shade])
        self._log("world/occupancy", self._rr.Points3D(pts, colors=colors, radii=0.5 * float(resolution)))

    def log_path(self, t: float, name: str, xy: ArrayLike) -> None:
        """A path in the map, (N, 2) metres, as ``world/paths/<name>`` (e.g. ``global``, ``local``)."""
        if not name or "/" in name:
            raise InputError(f"path name must be a non-empty word, got {name!r}", field="name")
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        self._time(t)
        strip = np.column_stack([pts, np.zeros(len(pts))])
        self._log(f"world/paths/{name}", self._rr.LineStrips3D([strip]))

    def log_pose(self, t: float, pose: ArrayLike) -> None:
        """The robot's base_link pose (x, y, yaw) in the map (m, rad), and the trajectory so far."""
        x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
        self._time(t)
        rr = self._rr
        half = 0.5 * yaw
        # Quaternion (x, y, z, w) of a rotation about z: works on every rerun version with Quaternion.
        q = rr.Quaternion(xyzw=[0.0, 0.0, math.sin(half), math.cos(half)])
        self._log("world/robot", rr.Transform3D(translation=[x, y, 0.0], rotation=q))
        self._trail.append((x, y, 0.0))
        self._log("world/trajectory", rr.LineStrips3D([np.asarray(self._trail)]))

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        rr = self._rr
        if hasattr(self._rec, "flush"):
            self._rec.flush()
        rr.disconnect(recording=self._rec)


def open_recorder(path: str | Path | None) -> NullRecorder:
    """A :class:`Recorder` writing ``path``, or a :class:`NullRecorder` when ``path`` is None."""
    return NullRecorder() if path is None else Recorder.open(path)


def record_episode(path: str | Path, world: Any, rig: Any, result: Any) -> Path:
    """Log a finished navigation episode (``EpisodeResult``) to ``path`` (.rrd): the recorded camera
    frames with their masks, the poses along the trajectory, every local plan, the reference line and
    the final occupancy map. Needs ``floorline[rerun]``."""
    rec = Recorder.open(path)
    with rec:
        rec.log_path(0.0, "reference", result.reference_xy)
        for t, pose in zip(result.traj_t[::5], result.trajectory[::5], strict=False):
            rec.log_pose(float(t), pose)
        for t, xy, _ in result.plans:
            rec.log_path(float(t), "local_plan", xy)
        for fr in result.recorded:
            if fr.rgb is not None:
                rec.log_frame(float(fr.t), fr.rgb, fr.mask)
        occ = result.occupancy
        t_end = float(result.traj_t[-1]) if len(result.traj_t) else 0.0
        rec.log_occupancy(t_end, occ.probability(), occ.origin, occ.resolution)
    return Path(path)


def record_dataset(path: str | Path, dataset: str | Path) -> Path:
    """Log a dataset's frames to ``path`` (.rrd): image, weak label, scan and pose per frame, on a
    timeline of frame stamps (worlds one after another). Needs ``floorline[rerun]``."""
    from floorline.dataset import Dataset

    ds = Dataset.open(dataset)
    angles = ds.rig.lidar.angles()
    rec = Recorder.open(path)
    with rec:
        t = 0.0
        for rec_ in ds.frames:
            t += 1.0 / ds.rig.camera.rate_hz
            rec.log_pose(t, rec_.pose)
            rec.log_frame(t, ds.image(rec_.id), ds.label(rec_.id))
            rec.log_scan(t, rec_.pose, ds.scan(rec_.id), angles)
    return Path(path)
