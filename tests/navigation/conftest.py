"""Small worlds for closed-loop tests (written as world.yaml, loaded through the schema)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from nav_worlds import ROOM_WITH_BOX, TWO_ROUTES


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
