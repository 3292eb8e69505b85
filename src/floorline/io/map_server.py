"""ROS ``map_server`` maps: the YAML description plus a PGM/PNG image, read and written.

YAML keys (ROS 1 map_server / Nav2 nav2_map_server): ``image`` (path relative to the YAML),
``resolution`` (m/cell), ``origin`` [x, y, yaw] (pose of the *lower-left* pixel's corner in the map
frame, m and rad), ``negate`` (0/1), ``occupied_thresh``, ``free_thresh``, ``mode`` (trinary |
scale | raw; default trinary).

Interpretation, as map_server does it: colour channels are averaged to a value v in 0..255;
``p = (255 − v)/255`` (``v/255`` with ``negate``) is the occupancy probability;

- trinary: p > occupied_thresh → 100, p < free_thresh → 0, else −1 (unknown);
- scale: the same ends, values between mapped linearly to 0..100 (Nav2's rounding), a transparent
  pixel (alpha < 255) unknown;
- raw: the pixel value itself (as int8, so 255 reads −1).

Note what this means for the usual saved-map greys (free 254, occupied 0, unknown 205): grey 205 is
p ≈ 0.196, so with ``free_thresh: 0.25`` (Nav2's default, e.g. ``depot.yaml``) it reads as *free*, and
only with a smaller free_thresh (0.196, 0.1) as unknown. We keep the ROS meaning rather than guess.

:class:`OccupancyMap.data` follows nav_msgs/OccupancyGrid: int8, −1 unknown, 0 free, 100 occupied, row
0 at the *bottom* (lowest y), i.e. flipped up-down from the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from floorline.errors import InputError

MODES = ("trinary", "scale", "raw")
_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
#: Grey levels map_saver writes in trinary mode.
FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY = 254, 0, 205


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A 2D occupancy grid in the ``map`` frame.

    ``data``: (H, W) int8, −1 unknown / 0 free / 100 occupied (values in between from scale maps),
    row 0 = bottom. ``resolution``: m per cell. ``origin``: (x, y, yaw) of the lower-left corner of
    cell (0, 0) in m, rad. ``source``: the YAML it came from (None if built in memory).
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: Path | None = field(default=None)
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.data.shape[0]), int(self.data.shape[1]))

    @property
    def occupied(self) -> np.ndarray:
        """Boolean (H, W): cells with a value ≥ 65 (certainly occupied in trinary maps)."""
        return self.data >= 65

    @property
    def unknown(self) -> np.ndarray:
        return self.data < 0

    @property
    def free(self) -> np.ndarray:
        return self.data == 0

    def _rot(self) -> tuple[float, float]:
        return math.cos(self.origin[2]), math.sin(self.origin[2])

    def cell_to_world(self, row: Any, col: Any) -> tuple[np.ndarray, np.ndarray]:
        """Centre (x, y) in m of cell (row, col); row counts up from the bottom. Vectorised."""
        c, s = self._rot()
        u = (np.asarray(col, dtype=float) + 0.5) * self.resolution
        v = (np.asarray(row, dtype=float) + 0.5) * self.resolution
        return self.origin[0] + c * u - s * v, self.origin[1] + s * u + c * v

    def world_to_cell(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of the cell containing (x, y) m (may lie outside the grid)."""
        c, s = self._rot()
        dx = np.asarray(x, dtype=float) - self.origin[0]
        dy = np.asarray(y, dtype=float) - self.origin[1]
        u = c * dx + s * dy
        v = -s * dx + c * dy
        return (
            np.floor(v / self.resolution).astype(np.int64),
            np.floor(u / self.resolution).astype(np.int64),
        )

    def in_bounds(self, row: Any, col: Any) -> np.ndarray:
        h, w = self.shape
        r, c = np.asarray(row), np.asarray(col)
        return (r >= 0) & (r < h) & (c >= 0) & (c < w)

    def extent(self) -> tuple[float, float, float, float]:
        """Axis-aligned (xmin, ymin, xmax, ymax) in m of the whole grid."""
        h, w = self.shape
        c, s = self._rot()
        corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float) * self.resolution
        xs = self.origin[0] + c * corners[:, 0] - s * corners[:, 1]
        ys = self.origin[1] + s * corners[:, 0] + c * corners[:, 1]
        return (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))


def _num(v: Any, path: Path, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"expected a number, got {v!r}", path=path, field=key)
    return float(v)


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a map_server YAML and its image into an :class:`OccupancyMap`."""
    path = Path(yaml_path)
    if not path.is_file():
        raise InputError("map file not found", path=path)
    try:
        meta = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML ({str(exc).splitlines()[0]})", path=path) from exc
    if not isinstance(meta, dict):
        raise InputError("expected a mapping of map_server keys", path=path)
    for k in meta:
        if k not in _KEYS:
            raise InputError(f"unknown key (valid: {', '.join(_KEYS)})", path=path, field=str(k))
    for k in ("image", "resolution", "origin"):
        if k not in meta:
            raise InputError("missing", path=path, field=k)
    if not isinstance(meta["image"], str):
        raise InputError(f"expected a file name, got {meta['image']!r}", path=path, field="image")
    res = _num(meta["resolution"], path, "resolution")
    if res <= 0:
        raise InputError(f"must be positive, got {res}", path=path, field="resolution")
    org = meta["origin"]
    if not isinstance(org, list) or len(org) != 3:
        raise InputError(f"expected [x, y, yaw], got {org!r}", path=path, field="origin")
    origin = tuple(_num(v, path, "origin") for v in org)
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise InputError(f"expected 0 or 1, got {negate!r}", path=path, field="negate")
    occ_th = _num(meta.get("occupied_thresh", 0.65), path, "occupied_thresh")
    free_th = _num(meta.get("free_thresh", 0.25), path, "free_thresh")
    if not 0 <= free_th <= occ_th <= 1:
        raise InputError(
            f"need 0 <= free_thresh ({free_th}) <= occupied_thresh ({occ_th}) <= 1",
            path=path,
            field="free_thresh",
        )
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise InputError(f"unknown mode {mode!r} (valid: {', '.join(MODES)})", path=path, field="mode")

    img_path = Path(meta["image"])
    if not img_path.is_absolute():
        img_path = path.parent / img_path
    try:
        with Image.open(img_path) as im:
            im.load()
            arr = np.asarray(im)
    except FileNotFoundError as exc:
        raise InputError(f"map image not found: {img_path}", path=path, field="image") from exc
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"cannot read map image {img_path} ({exc})", path=path, field="image") from exc

    alpha = None
    if arr.ndim == 3:
        if arr.shape[2] in (2, 4):
            alpha = arr[..., -1]
            arr = arr[..., :-1]
        grey = arr.astype(np.float64).mean(axis=2)
    else:
        grey = arr.astype(np.float64)
    if arr.dtype == np.uint16:
        grey = grey / 257.0  # 16-bit PGM: bring to 0..255 before the thresholds
    grey = np.flipud(grey)
    alpha = np.flipud(alpha) if alpha is not None else None

    if mode == "raw":
        data = np.rint(grey).astype(np.int64).astype(np.uint8).view(np.int8)
    else:
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
        data = np.full(grey.shape, -1, dtype=np.int8)
        occ = p > occ_th
        free = p < free_th
        if mode == "scale":
            mid = ~occ & ~free
            data[mid] = np.rint((p[mid] - free_th) / max(occ_th - free_th, 1e-12) * 100.0).astype(np.int8)
            if alpha is not None:
                data[alpha < 255] = -1
                occ &= alpha == 255
                free &= alpha == 255
        data[occ] = 100
        data[free] = 0
    return OccupancyMap(
        data=np.ascontiguousarray(data),
        resolution=res,
        origin=(origin[0], origin[1], origin[2]),
        source=path,
        occupied_thresh=occ_th,
        free_thresh=free_th,
    )


def save_map(occ_map: OccupancyMap, yaml_path: str | Path, image_format: str = "pgm") -> Path:
    """Write ``yaml_path`` and its image beside it (same stem) as map_saver does.

    A map holding only −1/0/100 is written in trinary mode (greys 205/254/0, thresholds 0.65/0.196 so
    205 reads back as unknown); other values make a scale-mode map whose greys reproduce them.
    """
    path = Path(yaml_path)
    if image_format not in ("pgm", "png"):
        raise InputError(f"image format must be pgm or png, got {image_format!r}", field="image_format")
    data = np.asarray(occ_map.data).astype(np.int16)
    if data.ndim != 2:
        raise InputError(f"map data must be 2D, got shape {data.shape}", field="data")
    trinary = bool(np.isin(data, (-1, 0, 100)).all())
    img_name = f"{path.stem}.{image_format}"
    if trinary:
        grey = np.full(data.shape, UNKNOWN_GREY, dtype=np.uint8)
        grey[data == 0] = FREE_GREY
        grey[data == 100] = OCCUPIED_GREY
        occ_th, free_th, mode = 0.65, 0.196, "trinary"
        image = Image.fromarray(np.flipud(grey))
    else:
        # scale mode: choose thresholds 1.0/0.0 so p = value/100 exactly, with alpha 0 for unknown
        occ_th, free_th, mode = 1.0, 0.0, "scale"
        v = np.clip(data, 0, 100)
        grey = np.rint(255.0 - v / 100.0 * 255.0).astype(np.uint8)
        if (data < 0).any():
            if image_format == "pgm":
                raise InputError(
                    "a scale-mode map with unknown cells needs an alpha channel: save it as png",
                    field="image_format",
                )
            alpha = np.where(data < 0, 0, 255).astype(np.uint8)
            image = Image.fromarray(np.flipud(np.dstack([grey, alpha])))
        else:
            image = Image.fromarray(np.flipud(grey))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_img = path.with_name(img_name + ".tmp")
    image.save(tmp_img, format="PPM" if image_format == "pgm" else "PNG")
    tmp_img.replace(path.with_name(img_name))
    meta = {
        "image": img_name,
        "mode": mode,
        "resolution": float(occ_map.resolution),
        "origin": [float(v) for v in occ_map.origin],
        "negate": 0,
        "occupied_thresh": occ_th,
        "free_thresh": free_th,
    }
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
    tmp.replace(path)
    return path
