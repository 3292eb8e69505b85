"""A world whose walls come from a real ROS map_server floor plan (Nav2's depot, in ../shared/maps)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from floorline.navigation.episode import load_inputs, run_world


def test_lidar_episode_on_the_depot_map_around_an_unmapped_box(tmp_path: Path, nav2_maps) -> None:
    world = {
        "name": "depot-real-map",
        "prior_map": str(nav2_maps / "depot.yaml"),
        "walls": {"height": 1.2, "thickness": 0.1, "texture": "concrete"},
        "floor": {"texture": "concrete", "tile_m": 2.0},
        "obstacles": [
            {"shape": "box", "size": [0.6, 0.6, 0.7], "pose": [6.0, 7.65, 20], "color": [0.8, 0.5, 0.1]}
        ],
        "lighting": {
            "direction": [1.0, 0.5, 2.0],
            "ambient": 0.5,
            "diffuse": 0.6,
            "specular": 0.1,
            "shadows": False,
        },
        "start": [3.0, 7.65, 0],
        "goal": [9.0, 7.65],
    }
    p = tmp_path / "depot.yaml"
    p.write_text(yaml.safe_dump(world, sort_keys=False))
    w, rig = load_inputs(p, None)
    result = run_world(w, rig, "lidar", max_time_s=45.0)
    assert result.success and not result.collision, result.summary()
    # the box on the straight line was passed at a distance
    assert result.min_clearance_m > 0.0


@pytest.mark.slow
def test_warehouse_map_episode_stays_within_two_gigabytes(tmp_path: Path, nav2_maps) -> None:
    """Nav2's warehouse map (0.03 m cells, 1006 × 1674): the whole `navigate` process, simulator,
    costmap and the referee's shortest path included, stays under 2 GB resident (it grew to 24 GB)."""
    world = {
        "name": "warehouse-real-map",
        "prior_map": str(nav2_maps / "warehouse.yaml"),
        "floor": {"texture": "wood", "tile_m": 1.0},
        "obstacles": [{"shape": "box", "size": [0.6, 0.6, 0.8], "pose": [-3.0, 2.5, 0], "color": [0.7, 0.2, 0.2]}],
        "lighting": {"direction": [1.0, 0.5, 2.0], "ambient": 0.6, "diffuse": 0.5, "specular": 0.1, "shadows": False},
        "start": [-5.0, 0.6, 90],
        "goal": [-6.8, 5.2],
    }  # fmt: skip
    p = tmp_path / "warehouse.yaml"
    p.write_text(yaml.safe_dump(world, sort_keys=False))
    code = (
        "import resource, sys; from floorline.cli import main; sys.argv = ['floorline', 'navigate', "
        f"{str(p)!r}, '--mode', 'lidar', '--max-time', '40', '--json']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('MAXRSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    kb = int(out.stderr.rsplit("MAXRSS_KB", 1)[1].split()[0])
    assert kb < 2 * 1024 * 1024, f"{kb / 1024:.0f} MB resident"
    assert json.loads(out.stdout.strip().splitlines()[-1])["success"]
