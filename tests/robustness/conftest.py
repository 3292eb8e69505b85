"""Shared good inputs for the robustness suite: a tiny world, a rig, a 2-frame dataset and its bag.

Built once per session through the CLI itself (a few seconds); every case derives its bad input from
these, in its own folder, so the good inputs are never changed (a test checks that).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from robust_helpers import SMALL_RIG, TINY_WORLD, run_cli

from floorline.worlds.schema import save_world, world_from_dict


@pytest.fixture(scope="session")
def good(tmp_path_factory) -> dict[str, Path]:
    """Paths of good inputs: world, rig, dataset, bag (a rosbag2 folder) and a torch model file."""
    root = tmp_path_factory.mktemp("good")
    world = root / "world.yaml"
    save_world(world_from_dict(TINY_WORLD), world)
    rig = root / "rig.yaml"
    rig.write_text(SMALL_RIG)
    ds = root / "ds"
    res = run_cli(["collect", world, "--rig", rig, "--frames-per-world", "2", "--out", ds])
    assert res.exit_code == 0, res.output
    bag = root / "ds_bag"
    res = run_cli(["export-bag", ds, "--out", bag])
    assert res.exit_code == 0, res.output
    return {"root": root, "world": world, "rig": rig, "ds": ds, "bag": bag}
