"""Procedural, deterministic textures for floors, walls and obstacles (no downloads).

Texture names are the builtin values of ``texture:`` in ``world.yaml`` (DESIGN §4.1); any other value is
an image path relative to the world file. :func:`texture_image` draws one square image per
(name, size, seed) from numpy alone; every image tiles seamlessly (periodic noise, whole numbers of
planks/tiles/bricks per image) because the simulator repeats it every ``tile_m`` metres. The seed
varies the tint, tones and layout, so two worlds with the same texture name still differ.

Train/test partition (:func:`textures_for_split`): floor, wall and obstacle textures, object colours
and object kinds are split so that test worlds show appearances and objects never seen in training.
"""

from __future__ import annotations

import colorsys
import functools
import zlib

import numpy as np

from floorline.worlds.errors import WorldError

FLOOR_TEXTURES: tuple[str, ...] = (
    "wood",
    "tiles",
    "carpet",
    "marble",
    "concrete_floor",
    "checker",
    "parquet",
    "linoleum",
    "terrazzo",
    "slate",
)
WALL_TEXTURES: tuple[str, ...] = (
    "plaster",
    "brick",
    "paint",
    "wallpaper",
    "panels",
    "concrete",
    "stucco",
    "wall_tiles",
)
OBSTACLE_TEXTURES: tuple[str, ...] = (
    "metal",
    "fabric",
    "plastic",
    "wood_grain",
    "leather",
    "cardboard",
    "laminate",
    "wicker",
)
ALL_TEXTURES: tuple[str, ...] = FLOOR_TEXTURES + WALL_TEXTURES + OBSTACLE_TEXTURES


def is_builtin_texture(name: str) -> bool:
    """True when ``name`` is one of the procedural textures (otherwise it is an image path)."""
    return name in ALL_TEXTURES


# ----------------------------------------------------------------------------------------------
# train / test partition
# ----------------------------------------------------------------------------------------------
_TEST_FLOORS = ("parquet", "terrazzo", "slate")
_TEST_WALLS = ("wallpaper", "stucco", "wall_tiles")
_TEST_OBSTACLE_TEXTURES = ("leather", "laminate", "wicker")

#: Object colours (RGB 0..1); the two sets share no colour.
TRAIN_COLORS: tuple[tuple[float, float, float], ...] = (
    (0.70, 0.20, 0.20),
    (0.20, 0.45, 0.70),
    (0.85, 0.75, 0.30),
    (0.30, 0.60, 0.30),
    (0.55, 0.35, 0.20),
    (0.90, 0.90, 0.88),
    (0.15, 0.15, 0.17),
    (0.60, 0.30, 0.60),
    (0.95, 0.55, 0.15),
    (0.45, 0.45, 0.50),
)
TEST_COLORS: tuple[tuple[float, float, float], ...] = (
    (0.10, 0.65, 0.65),
    (0.85, 0.40, 0.55),
    (0.50, 0.70, 0.15),
    (0.35, 0.25, 0.55),
    (0.75, 0.65, 0.55),
    (0.20, 0.30, 0.25),
    (0.95, 0.85, 0.65),
)
#: Object kinds: shapes of ``world.yaml`` plus ``mesh:<name>`` for the generator's procedural meshes.
TRAIN_OBJECTS: tuple[str, ...] = (
    "box",
    "cylinder",
    "table",
    "chair",
    "shelf",
    "sofa",
    "cabinet",
    "mesh:plant",
    "mesh:vase",
    "pedestal",
    "coatstand",
)
TEST_OBJECTS: tuple[str, ...] = ("sphere", "capsule", "desk", "stool", "bed", "lamp", "bench", "mesh:rock")

_KINDS = ("floor", "wall", "obstacle", "color", "object")


def textures_for_split(kind: str, split: str) -> tuple:
    """What the generator may use for ``kind`` in ``split`` (``train`` or ``test``).

    ``kind``: ``floor``/``wall``/``obstacle`` (texture names), ``color`` (RGB tuples) or ``object``
    (object kinds). Train and test sets are disjoint for every kind.
    """
    if split not in ("train", "test"):
        raise WorldError(f"split must be train or test, got {split!r}", field="split")
    if kind not in _KINDS:
        raise WorldError(f"kind must be one of {', '.join(_KINDS)}, got {kind!r}", field="kind")
    test = split == "test"
    if kind == "color":
        return TEST_COLORS if test else TRAIN_COLORS
    if kind == "object":
        return TEST_OBJECTS if test else TRAIN_OBJECTS
    names, held = {
        "floor": (FLOOR_TEXTURES, _TEST_FLOORS),
        "wall": (WALL_TEXTURES, _TEST_WALLS),
        "obstacle": (OBSTACLE_TEXTURES, _TEST_OBSTACLE_TEXTURES),
    }[kind]
    return tuple(n for n in names if (n in held) == test)


# ----------------------------------------------------------------------------------------------
# building blocks (all periodic over the image so textures tile)
# ----------------------------------------------------------------------------------------------
def _noise(rng: np.random.Generator, size: int, scale: float, aspect: float = 1.0) -> np.ndarray:
    """Periodic smooth noise in 0..1: white noise low-passed in Fourier space; ``scale`` is the
    feature size in pixels, ``aspect`` > 1 stretches features along x (grain, brushing)."""
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.fftfreq(size)[None, :]
    sigma = 1.0 / max(scale, 1e-3)
    filt = np.exp(-0.5 * (((fx * aspect) ** 2 + fy**2) / sigma**2))
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    lo, hi = out.min(), out.max()
    return (out - lo) / (hi - lo + 1e-12)


def _fbm(
    rng: np.random.Generator, size: int, base: float, octaves: int = 4, aspect: float = 1.0
) -> np.ndarray:
    acc = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for k in range(octaves):
        acc += amp * _noise(rng, size, base / 2**k, aspect)
        total += amp
        amp *= 0.5
    return acc / total


def _grid(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates u (x, columns) and v (y, rows) in 0..1."""
    t = (np.arange(size) + 0.5) / size
    return np.meshgrid(t, t)


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1))))


def _jitter(
    rng: np.random.Generator, rgb: np.ndarray, dh: float = 0.03, ds: float = 0.1, dv: float = 0.1
) -> np.ndarray:
    h, s, v = colorsys.rgb_to_hsv(*np.clip(rgb, 0, 1))
    return _hsv(h + rng.uniform(-dh, dh), s * (1 + rng.uniform(-ds, ds)), v * (1 + rng.uniform(-dv, dv)))


def _shade(base: np.ndarray, field: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Colour image base·(lo + (hi − lo)·field)."""
    return base[None, None, :] * (lo + (hi - lo) * field)[..., None]


def _lines(coord: np.ndarray, n: int, width: float) -> np.ndarray:
    """1 on n periodic lines across ``coord`` (0..1) of relative ``width`` (fraction of a period)."""
    f = (coord * n) % 1.0
    return ((f < width / 2) | (f > 1 - width / 2)).astype(float)


def _cells(coord: np.ndarray, n: int) -> np.ndarray:
    return np.floor(coord * n).astype(int) % n


def _per_cell(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    return rng.uniform(0, 1, size=shape)


def _dots(
    rng: np.random.Generator, size: int, count: int, r_min: float, r_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Periodic round dots: (mask of dots, index of the dot covering each pixel or -1)."""
    idx = np.full((size, size), -1, dtype=int)
    yy, xx = np.mgrid[0:size, 0:size]
    cx = rng.uniform(0, size, count)
    cy = rng.uniform(0, size, count)
    rr = rng.uniform(r_min, r_max, count)
    for k in range(count):
        r = rr[k]
        x0, x1 = int(np.floor(cx[k] - r)), int(np.ceil(cx[k] + r)) + 1
        y0, y1 = int(np.floor(cy[k] - r)), int(np.ceil(cy[k] + r)) + 1
        xs = np.arange(x0, x1)
        ys = np.arange(y0, y1)
        X, Y = np.meshgrid(xs, ys)
        inside = (X - cx[k]) ** 2 + (Y - cy[k]) ** 2 <= r * r
        idx[Y[inside] % size, X[inside] % size] = k
    del xx, yy
    return idx >= 0, idx


# ----------------------------------------------------------------------------------------------
# the textures: each returns float RGB (H, W, 3) in 0..1
# ----------------------------------------------------------------------------------------------
def _wood_planks(rng: np.random.Generator, n: int, base: np.ndarray, plank_rows: int = 4) -> np.ndarray:
    u, v = _grid(n)
    row = _cells(v, plank_rows)
    # staggered end joints: each row's planks are offset
    offs = rng.uniform(0, 1, plank_rows)
    along = (u + offs[row]) % 1.0
    plank_len = 2 if rng.uniform() < 0.5 else 1
    plank_id = row * plank_len + _cells(along, plank_len)
    tone = _per_cell(rng, (plank_rows * plank_len,))[plank_id]
    grain = _fbm(rng, n, 18, 3, aspect=8.0)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (v * plank_rows * 3 + grain * 4))
    f = 0.55 + 0.25 * tone + 0.15 * rings + 0.1 * grain
    seam = np.maximum(_lines(v, plank_rows, 0.02), _lines(along, plank_len, 0.006))
    f = f * (1 - 0.55 * seam)
    return _shade(base, f, 0.0, 1.0)


def _tiles(
    rng: np.random.Generator, n: int, base: np.ndarray, k: int, grout_rgb: np.ndarray, grout_w: float
) -> np.ndarray:
    u, v = _grid(n)
    tid = _cells(v, k) * k + _cells(u, k)
    tone = _per_cell(rng, (k * k,))[tid]
    fine = _noise(rng, n, 3)
    img = _shade(base, 0.88 + 0.08 * tone + 0.06 * fine, 0.0, 1.0)
    grout_w = max(grout_w, 2.5 * k / n)  # at least ~2.5 px, so small images keep their grout
    g = np.maximum(_lines(u, k, grout_w), _lines(v, k, grout_w))[..., None]
    return img * (1 - g) + grout_rgb[None, None, :] * g


def _tex_wood(rng, n):
    return _wood_planks(
        rng, n, _jitter(rng, np.array([0.62, 0.42, 0.24])), plank_rows=int(rng.choice([3, 4, 5]))
    )


def _tex_tiles(rng, n):
    base = _jitter(rng, np.array([0.82, 0.80, 0.76]), ds=0.5, dv=0.1)
    return _tiles(rng, n, base, int(rng.choice([2, 4])), np.array([0.55, 0.55, 0.52]), 0.03)


def _tex_carpet(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(0, 1), 0.35, 0.5), dv=0.2)
    f = 0.6 * _noise(rng, n, 1.2) + 0.4 * _fbm(rng, n, 40, 3)
    return _shade(base, f, 0.75, 1.2)


def _tex_marble(rng, n):
    u, v = _grid(n)
    turb = _fbm(rng, n, 50, 5)
    k = int(rng.integers(1, 3))
    veins = np.abs(np.sin(2 * np.pi * (k * (u + v) + 3.0 * turb)))
    veins = veins**0.25
    base = _jitter(rng, np.array([0.92, 0.91, 0.88]), ds=0.5, dv=0.05)
    return _shade(base, 0.55 + 0.45 * veins, 0.0, 1.0)


def _tex_concrete_floor(rng, n):
    base = _jitter(rng, np.array([0.58, 0.58, 0.56]), dv=0.15)
    f = _fbm(rng, n, 60, 5)
    spots, _ = _dots(rng, n, 40, 0.5, 2.0)
    f = f - 0.25 * spots
    return _shade(base, f, 0.8, 1.15)


def _tex_checker(rng, n):
    u, v = _grid(n)
    k = int(rng.choice([2, 4]))
    a = _jitter(rng, np.array([0.9, 0.9, 0.88]), dv=0.05)
    b = _jitter(rng, _hsv(rng.uniform(0, 1), rng.uniform(0, 0.4), 0.2), dv=0.3)
    c = ((_cells(u, k) + _cells(v, k)) % 2)[..., None].astype(float)
    img = a[None, None] * (1 - c) + b[None, None] * c
    return img * (0.95 + 0.05 * _noise(rng, n, 2))[..., None]


def _tex_parquet(rng, n):
    # basket weave: k×k squares, alternate squares hold 3 strips running in x or in y
    u, v = _grid(n)
    k = 4
    cu, cv = _cells(u, k), _cells(v, k)
    horiz = (cu + cv) % 2 == 0
    strips = 3
    lu = (u * k) % 1.0
    lv = (v * k) % 1.0
    across = np.where(horiz, lv, lu)
    strip = np.floor(across * strips).astype(int)
    sid = ((cv * k + cu) * strips + strip) % (k * k * strips)
    tone = _per_cell(rng, (k * k * strips,))[sid]
    grain_x = _fbm(rng, n, 10, 3, aspect=6.0)
    grain_y = _fbm(rng, n, 10, 3, aspect=6.0).T
    grain = np.where(horiz, grain_x, grain_y)
    f = 0.6 + 0.25 * tone + 0.2 * grain
    seam = np.maximum(_lines(across, strips, 0.06), np.maximum(_lines(u, k, 0.01), _lines(v, k, 0.01)))
    f = f * (1 - 0.5 * seam)
    return _shade(_jitter(rng, np.array([0.68, 0.48, 0.28])), f, 0.0, 1.0)


def _tex_linoleum(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(0, 1), 0.25, 0.7), dv=0.15)
    img = _shade(base, _fbm(rng, n, 30, 3), 0.9, 1.05)
    for col in (np.array([0.15, 0.15, 0.15]), np.array([0.95, 0.95, 0.95]), _hsv(rng.uniform(), 0.5, 0.6)):
        m, _ = _dots(rng, n, 260, 0.4, 1.3)
        img[m] = col
    return img


def _tex_terrazzo(rng, n):
    base = _jitter(rng, np.array([0.85, 0.83, 0.78]), dv=0.05)
    img = _shade(base, _noise(rng, n, 20), 0.93, 1.03)
    _, idx = _dots(rng, n, 160, 2.0, 6.0)
    chip_cols = np.array(
        [_hsv(rng.uniform(), rng.uniform(0.1, 0.6), rng.uniform(0.2, 0.9)) for _ in range(6)]
    )
    which = rng.integers(0, 6, size=160)
    m = idx >= 0
    img[m] = chip_cols[which[idx[m]]]
    return img


def _tex_slate(rng, n):
    u, v = _grid(n)
    k = 3
    row = _cells(v, k)
    offs = rng.uniform(0, 1, k)
    along = (u + offs[row]) % 1.0
    tid = row * k + _cells(along, k)
    tone = _per_cell(rng, (k * k,))[tid]
    f = 0.55 + 0.25 * tone + 0.3 * _fbm(rng, n, 12, 4, aspect=3.0)
    g = np.maximum(_lines(v, k, 0.02), _lines(along, k, 0.02))
    f = f * (1 - 0.6 * g)
    return _shade(_jitter(rng, np.array([0.32, 0.34, 0.38]), dv=0.2), f, 0.0, 1.0)


def _tex_plaster(rng, n):
    base = _jitter(rng, np.array([0.90, 0.87, 0.80]), ds=0.6, dv=0.05)
    return _shade(base, _fbm(rng, n, 50, 5), 0.9, 1.04)


def _tex_brick(rng, n):
    u, v = _grid(n)
    rows = int(rng.choice([8, 10, 12]))
    per_row = rows // 3
    r = _cells(v, rows)
    along = (u + 0.5 * (r % 2) / per_row) % 1.0
    bid = r * per_row + _cells(along, per_row)
    tone = _per_cell(rng, (rows * per_row,))[bid]
    base = _jitter(rng, np.array([0.62, 0.28, 0.20]), dh=0.02, dv=0.15)
    img = _shade(base, 0.75 + 0.3 * tone + 0.15 * _fbm(rng, n, 6, 3), 0.0, 1.0)
    mortar = np.maximum(_lines(v, rows, 0.10), _lines(along, per_row, 0.035))[..., None]
    mortar_rgb = _jitter(rng, np.array([0.78, 0.76, 0.72]), dv=0.05)
    return img * (1 - mortar) + mortar_rgb[None, None] * mortar


def _tex_paint(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(0, 1), rng.uniform(0.1, 0.45), rng.uniform(0.6, 0.9)), dv=0.05)
    return _shade(base, _noise(rng, n, 1.5) * 0.5 + _fbm(rng, n, 80, 2) * 0.5, 0.95, 1.03)


def _tex_wallpaper(rng, n):
    u, _ = _grid(n)
    k = int(rng.choice([4, 6, 8]))
    a = _jitter(rng, _hsv(rng.uniform(), 0.25, 0.85))
    b = _jitter(rng, _hsv(rng.uniform(), 0.45, 0.6))
    stripe = (((u * k) % 1.0) < rng.uniform(0.3, 0.6))[..., None].astype(float)
    thin = _lines(u, k, 0.04)[..., None]
    img = a[None, None] * (1 - stripe) + b[None, None] * stripe
    img = img * (1 - 0.3 * thin)
    return img * (0.96 + 0.04 * _noise(rng, n, 2))[..., None]


def _tex_panels(rng, n):
    u, _ = _grid(n)
    k = int(rng.choice([3, 4, 6]))
    pid = _cells(u, k)
    tone = _per_cell(rng, (k,))[pid]
    grain = _fbm(rng, n, 14, 3, aspect=6.0).T
    groove = _lines(u, k, 0.03)
    f = (0.7 + 0.15 * tone + 0.2 * grain) * (1 - 0.5 * groove)
    return _shade(_jitter(rng, np.array([0.70, 0.55, 0.38]), dv=0.2), f, 0.0, 1.0)


def _tex_concrete(rng, n):
    u, v = _grid(n)
    base = _jitter(rng, np.array([0.66, 0.66, 0.64]), dv=0.1)
    f = _fbm(rng, n, 40, 5)
    # formwork joints and tie holes
    joints = np.maximum(_lines(v, 2, 0.01), _lines(u, 1, 0.01))
    holes = (((u * 4) % 1 - 0.5) ** 2 + ((v * 2) % 1 - 0.5) ** 2) < 0.0012
    f = f * (1 - 0.3 * joints) - 0.5 * holes
    return _shade(base, f, 0.85, 1.1)


def _tex_stucco(rng, n):
    h = _fbm(rng, n, 5, 4)
    # emboss: shade by the height field's slope towards a light from the upper left
    gx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / 2  # periodic slope: the image still tiles
    gy = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / 2
    light = np.clip(0.75 + 6.0 * (-gx - gy), 0, 1.3)
    base = _jitter(rng, np.array([0.88, 0.82, 0.70]), ds=0.5, dv=0.05)
    return _shade(base, light, 0.0, 1.0)


def _tex_wall_tiles(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(), rng.uniform(0.0, 0.3), 0.9), dv=0.05)
    return _tiles(rng, n, base, int(rng.choice([6, 8])), np.array([0.75, 0.75, 0.73]), 0.06)


def _tex_metal(rng, n):
    base = _jitter(rng, np.array([0.70, 0.72, 0.75]), dv=0.1)
    f = 0.7 * _noise(rng, n, 1.5, aspect=40.0) + 0.3 * _fbm(rng, n, 60, 2)
    return _shade(base, f, 0.8, 1.1)


def _tex_fabric(rng, n):
    u, v = _grid(n)
    k = n // 4
    weave = (
        0.5
        + 0.25 * np.sin(2 * np.pi * u * k) * np.sin(2 * np.pi * v * k)
        + 0.25 * np.sin(2 * np.pi * (u + v) * k / 2)
    )
    base = _jitter(rng, _hsv(rng.uniform(), 0.4, 0.55), dv=0.2)
    return _shade(base, 0.6 * weave + 0.4 * _fbm(rng, n, 30, 2), 0.7, 1.15)


def _tex_plastic(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(), 0.6, 0.75), dv=0.15)
    return _shade(base, _noise(rng, n, 25), 0.93, 1.05)


def _tex_wood_grain(rng, n):
    u, v = _grid(n)
    turb = _fbm(rng, n, 20, 3, aspect=5.0)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (v * 6 + turb * 3))
    base = _jitter(rng, np.array([0.55, 0.36, 0.20]), dv=0.2)
    del u
    return _shade(base, 0.7 + 0.3 * rings * (0.6 + 0.4 * turb), 0.0, 1.0)


def _tex_leather(rng, n):
    base = _jitter(rng, np.array([0.35, 0.20, 0.12]), dh=0.05, dv=0.3)
    cells = _noise(rng, n, 2.5)
    creases = np.abs(cells - 0.5) < 0.04
    return _shade(base, 0.85 + 0.15 * _fbm(rng, n, 30, 3) - 0.25 * creases, 0.0, 1.0)


def _tex_cardboard(rng, n):
    _, v = _grid(n)
    corr = 0.5 + 0.5 * np.sin(2 * np.pi * v * 24)
    base = _jitter(rng, np.array([0.70, 0.55, 0.35]), dv=0.1)
    return _shade(base, 0.85 + 0.08 * corr + 0.1 * _fbm(rng, n, 20, 3), 0.0, 1.0)


def _tex_laminate(rng, n):
    base = _jitter(rng, _hsv(rng.uniform(), 0.12, 0.85), dv=0.05)
    img = _shade(base, _fbm(rng, n, 40, 3), 0.95, 1.03)
    m, _ = _dots(rng, n, 300, 0.3, 0.9)
    img[m] *= 0.8
    return img


def _tex_wicker(rng, n):
    u, v = _grid(n)
    k = 16
    cu, cv = _cells(u, k), _cells(v, k)
    over = (cu + cv) % 2 == 0
    lu = (u * k) % 1.0
    lv = (v * k) % 1.0
    strand = np.where(over, np.sin(np.pi * lv), np.sin(np.pi * lu))
    base = _jitter(rng, np.array([0.75, 0.60, 0.38]), dv=0.15)
    return _shade(base, 0.5 + 0.5 * strand, 0.0, 1.0)


_BUILDERS = {
    "wood": _tex_wood,
    "tiles": _tex_tiles,
    "carpet": _tex_carpet,
    "marble": _tex_marble,
    "concrete_floor": _tex_concrete_floor,
    "checker": _tex_checker,
    "parquet": _tex_parquet,
    "linoleum": _tex_linoleum,
    "terrazzo": _tex_terrazzo,
    "slate": _tex_slate,
    "plaster": _tex_plaster,
    "brick": _tex_brick,
    "paint": _tex_paint,
    "wallpaper": _tex_wallpaper,
    "panels": _tex_panels,
    "concrete": _tex_concrete,
    "stucco": _tex_stucco,
    "wall_tiles": _tex_wall_tiles,
    "metal": _tex_metal,
    "fabric": _tex_fabric,
    "plastic": _tex_plastic,
    "wood_grain": _tex_wood_grain,
    "leather": _tex_leather,
    "cardboard": _tex_cardboard,
    "laminate": _tex_laminate,
    "wicker": _tex_wicker,
}
assert set(_BUILDERS) == set(ALL_TEXTURES)


@functools.lru_cache(maxsize=128)
def _texture_cached(name: str, size: int, seed: int) -> np.ndarray:
    # a stable per-name stream (crc32, not hash(): Python salts str hashes per process)
    rng = np.random.default_rng([zlib.crc32(name.encode()), seed])
    img = _BUILDERS[name](rng, size)
    out = (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    out.setflags(write=False)
    return out


def texture_image(name: str, size: int = 256, seed: int = 0) -> np.ndarray:
    """The builtin texture ``name`` as a (size, size, 3) uint8 RGB image, seamless when tiled.

    Deterministic in (name, size, seed); the seed varies tint, tones and layout. The array is
    read-only (it is cached): copy it before drawing on it.
    """
    if name not in _BUILDERS:
        raise WorldError(
            f"unknown builtin texture {name!r} (known: {', '.join(ALL_TEXTURES)})", field="texture"
        )
    if isinstance(size, bool) or not isinstance(size, int | np.integer) or not 16 <= size <= 4096:
        raise WorldError(f"texture size must be an integer in 16..4096, got {size!r}", field="size")
    return _texture_cached(name, int(size), int(seed))
