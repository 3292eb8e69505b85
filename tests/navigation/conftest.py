"""Small worlds for closed-loop tests (written as world.yaml, loaded through the schema)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

ROOM_WITH_BOX = {
    "name": "room-box",
    "walls": {"height": 1.5, "thickness": 0.1, "texture": "plaster",
              "segments": [[0, 0, 6, 0], [6, 0, 6, 3.5], [6, 3.5, 0, 3.5], [0, 3.5, 0, 0]]},
    "floor": {"texture": "wood", "tile_m": 1.0},
    # not in the prior map: the robot has to see it
    "obstacles": [{"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [3.0, 1.75, 0], "color": [0.7, 0.2, 0.2]}],
    "lighting": {"direction": [1.0, 0.5, 2.0], "ambient": 0.5, "diffuse": 0.6, "specular": 0.1, "shadows": False},
    "start": [0.8, 1.75, 0],
    "goal": [5.2, 1.75],
}  # fmt: skip

# Two ways around a block of wall; a box the floor plan lacks shuts the short (lower) one.
TWO_ROUTES = {
    "name": "two-routes",
    "walls": {"height": 1.5, "thickness": 0.1, "texture": "plaster",
              "segments": [[0, 0, 10, 0], [10, 0, 10, 6.2], [10, 6.2, 0, 6.2], [0, 6.2, 0, 0],
                           [3, 2.8, 7, 2.8], [7, 2.8, 7, 4.8], [7, 4.8, 3, 4.8], [3, 4.8, 3, 2.8]]},
    "floor": {"texture": "tiles", "tile_m": 1.0},
    "obstacles": [{"shape": "box", "size": [0.6, 2.75, 0.8], "pose": [5.0, 1.4, 0], "color": [0.2, 0.3, 0.7]}],
    "lighting": {"direction": [1.0, 0.5, 2.0], "ambient": 0.5, "diffuse": 0.6, "specular": 0.1, "shadows": False},
    "start": [1.0, 1.4, 0],
    "goal": [9.0, 1.4],
}  # fmt: skip


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / f"{data['name']}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.fixture
def room_box(tmp_path: Path) -> Path:
    return _write(tmp_path, ROOM_WITH_BOX)


@pytest.fixture
def two_routes(tmp_path: Path) -> Path:
    return _write(tmp_path, TWO_ROUTES)
