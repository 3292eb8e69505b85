"""Helpers of the robustness suite: the tiny world, the small rig, a CLI runner, a tree digest."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from click.testing import CliRunner

from floorline.cli import cli

TINY_WORLD = {
    "name": "tiny",
    "walls": {
        "height": 1.0,
        "thickness": 0.1,
        "texture": "plaster",
        "segments": [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]],
    },
    "floor": {"texture": "wood", "tile_m": 1.0},
    "obstacles": [
        {"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [2.6, 1.6, 20], "color": [0.7, 0.2, 0.2]}
    ],
    "lighting": {"direction": [1, 0.5, 2], "ambient": 0.6, "diffuse": 0.5, "specular": 0.1, "shadows": False},
    "start": [0.8, 0.8, 0],
    "goal": [3.2, 2.2],
}

# A small rig: 160x120 frames keep rendering and labelling fast.
SMALL_RIG = "camera:\n  width: 160\n  height: 120\n  hfov_deg: 80\n"


def run_cli(args: list[object]):
    return CliRunner().invoke(cli, [str(a) for a in args])


def tree_digest(root: Path) -> dict[str, str]:
    """Relative path → sha1 of every file under ``root`` (folders as entries too)."""
    out: dict[str, str] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root) + "/"] = "dir"
        for f in filenames:
            p = os.path.join(dirpath, f)
            out[os.path.relpath(p, root)] = hashlib.sha1(Path(p).read_bytes()).hexdigest()
    return out
