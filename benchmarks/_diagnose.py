"""Shared by the ``diagnose_*.py`` probes: a world named ``STYLE-SPLIT-SEED``."""

from __future__ import annotations

from typing import Any


def world_named(name: str, train_only: bool = True) -> tuple[Any, int]:
    """The world ``STYLE-SPLIT-SEED`` (e.g. office-train-12012) and its seed. ``train_only``: a
    test-split name exits, because a diagnosis must choose nothing on test worlds (a probe of a
    known test failure, such as the demo's, passes False)."""
    from floorline.worlds.generator import generate_world

    style, split, seed = name.split("-")
    if train_only and split != "train":
        raise SystemExit(f"{name}: a train-split world, please (diagnoses choose nothing on test worlds)")
    return generate_world(style, int(seed), split), int(seed)
