"""Procedural, deterministic textures for floors, walls and obstacles (no downloads).

Texture names are the builtin values of ``texture:`` in ``world.yaml`` (DESIGN §4.1); any other value is
an image path relative to the world file.
"""

from __future__ import annotations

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
