"""A world whose walls come from a real ROS map_server floor plan (Nav2's depot, in ../shared/maps)."""

from __future__ import annotations

from pathlib import Path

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
