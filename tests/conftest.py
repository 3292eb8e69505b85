"""Shared test setup: offscreen rendering without a display; the public Nav2 maps beside the checkout."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


@pytest.fixture(scope="session")
def nav2_maps() -> Path:
    """``../shared/maps/nav2`` beside the checkout (Nav2's depot, tb3_sandbox and warehouse maps).

    A test that needs them is skipped, not failed, in a clone that has no ``shared/`` beside it.
    """
    path = Path(__file__).resolve().parents[2] / "shared" / "maps" / "nav2"
    if not (path / "depot.yaml").is_file():
        pytest.skip(f"the shared Nav2 maps are not beside the checkout ({path})")
    return path
