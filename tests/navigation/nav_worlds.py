"""Small worlds for closed-loop tests (as world.yaml dictionaries)."""

from __future__ import annotations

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
