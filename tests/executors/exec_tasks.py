"""Tasks for the executor tests: module-level functions, importable by name in spawned and Ray workers."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path
from typing import Any

from floorline.errors import InputError


def square_or_fail(x: int) -> int:
    """x² for most x; 2 exits the process, 3 raises, 4 is SIGKILLed (as the OOM killer does), 5 a bad input."""
    if x == 2:
        os._exit(3)
    if x == 3:
        raise ValueError("three is not allowed")
    if x == 4:
        os.kill(os.getpid(), signal.SIGKILL)
    if x == 5:
        raise InputError("five is bad input", field="x")
    if x == 6:
        raise MemoryError("cannot allocate")
    return x * x


def pid(_: Any) -> int:
    return os.getpid()


def row_task(spec: dict[str, Any]) -> dict[str, Any]:
    """A sweep row; spec ``{"i", "attempt", "die"}`` exits the process when ``i`` is in ``die``."""
    if spec["i"] in spec.get("die", ()):
        os._exit(7)
    return {"i": spec["i"], "value": spec["i"] ** 2, "attempt": spec["attempt"]}


def episode_or_die(spec: Any) -> dict[str, Any]:
    """``bench navigation``'s unit of work, except that episode 1 kills its process mid-run."""
    from floorline.bench.navigation import run_spec

    if spec.index == 1:
        os._exit(9)
    return run_spec(spec)


def crashing_simulator(world: Any, rig: Any, seed: int) -> Any:
    """The MuJoCo simulator, except in a world named ``bad``, where the process dies while collecting
    when the ``FLOORLINE_TEST_CRASH`` marker file exists (so that a later run can succeed)."""
    from floorline.sim import Simulator

    flag = os.environ.get("FLOORLINE_TEST_CRASH")
    if world.name == "bad" and flag and Path(flag).exists():
        os._exit(11)
    return Simulator(world, rig, seed=seed)


ROOM = [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]]


def small_world(name: str = "tiny", start: tuple[float, float, float] = (1.0, 1.0, 0.0)) -> Any:
    from floorline.worlds.schema import world_from_dict

    return world_from_dict(
        {
            "name": name,
            "walls": {"height": 1.0, "thickness": 0.1, "texture": "plaster", "segments": ROOM},
            "floor": {"texture": "wood", "tile_m": 1.0},
            "obstacles": [
                {"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [2.6, 1.6, 20], "color": [0.7, 0.2, 0.2]},
                {"shape": "cylinder", "radius": 0.15, "height": 0.7, "pose": [1.2, 2.3, 0], "color": [0.2, 0.3, 0.8]},
            ],
            "lighting": {"direction": [1, 0.5, 2], "ambient": 0.6, "diffuse": 0.5, "specular": 0.1, "shadows": False},
            "start": [start[0], start[1], math.degrees(start[2])],
            "goal": [3.5, 2.5],
        }
    )  # fmt: skip


def small_rig() -> Any:
    """A 160x120 camera (the default's field of view) keeps renders cheap."""
    from dataclasses import replace

    from floorline.rig import RigConfig

    cam = RigConfig().camera.model().scaled(160, 120)
    c = replace(RigConfig().camera, width=160, height=120, fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy)
    return RigConfig(camera=c)


def tree(path: str | Path) -> dict[str, bytes]:
    """Every file of a dataset folder (but the shard area) by relative path: for byte-for-byte checks."""
    root = Path(path)
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and ".shards" not in p.relative_to(root).parts
    }


NO_TIMING = ("perception_ms", "planning_ms")


def without_timing(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Episode rows without their wall-clock figures (the rest is simulated and seeded)."""
    return [{k: v for k, v in r.items() if k not in NO_TIMING} for r in rows]
