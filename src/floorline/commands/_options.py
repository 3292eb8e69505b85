"""Click parameter types and options shared by the commands: finite numbers (nan and inf refused by
name), the mode lists, and ``--mirror/--no-mirror``."""

from __future__ import annotations

import math
from typing import Any

import click


class FiniteFloat(click.ParamType):
    """A finite float, optionally bounded below (``min``, inclusive) and above (``max``, inclusive).

    ``click.FloatRange`` lets ``nan`` through (every comparison with it is false) and ``inf`` through
    an open upper end; a time limit of ``nan`` then ended an episode at 0 s, one of ``inf`` never.
    """

    name = "number"

    def __init__(self, min: float | None = None, max: float | None = None) -> None:
        self.min = min
        self.max = max

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        if isinstance(value, float) and math.isfinite(value):
            v = value
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(v):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if self.min is not None and v < self.min:
            self.fail(f"{v:g} is below the minimum {self.min:g}", param, ctx)
        if self.max is not None and v > self.max:
            self.fail(f"{v:g} is above the maximum {self.max:g}", param, ctx)
        return v

    def __repr__(self) -> str:
        return f"FiniteFloat(min={self.min}, max={self.max})"


def check_modes(modes: str, valid: tuple[str, ...] | list[str], field: str = "--modes") -> list[str]:
    """A comma list of perception modes: no empty item, no repeat, each one known."""
    from floorline.errors import InputError

    items = [m.strip() for m in modes.split(",")]
    if not modes.strip() or any(not m for m in items):
        raise InputError(f"empty item in {modes!r} (give a comma list like lidar,oracle)", field=field)
    bad = [m for m in items if m not in valid]
    if bad:
        raise InputError(f"unknown mode(s) {', '.join(bad)} (valid: {', '.join(valid)})", field=field)
    dup = sorted({m for m in items if items.count(m) > 1})
    if dup:
        raise InputError(f"{', '.join(dup)} given twice in {modes!r}", field=field)
    return items


#: ``--thin-weight`` of ``train`` and ``adapt``: the loss weight of thin foreground columns
#: (``floorline.segmentation.losses``); the configs refuse values below 1 with one line.
thin_weight_option = click.option(
    "--thin-weight",
    type=float,
    default=1.0,
    show_default=True,
    help="Loss weight of thin foreground columns (poles, legs); 1: plain cross-entropy.",
)

squeeze_option = click.option(
    "--squeeze",
    type=float,
    default=0.0,
    show_default=True,
    help="Probability of the horizontal-squeeze augmentation (objects drawn thinner); 0: off.",
)

overhangs_option = click.option(
    "--overhangs",
    type=float,
    default=0.0,
    show_default=True,
    help="Probability that a training frame gets 1-2 pasted rounded objects (ellipsoids) that overhang "
    "their floor contact, with exact labels; 0: off.",
)

poles_option = click.option(
    "--poles",
    type=float,
    default=0.0,
    show_default=True,
    help="Probability that a training frame gets 1-3 pasted thin poles with exact labels; 0: off.",
)


#: ``--mirror/--no-mirror`` for the commands that drive ``model`` mode; None keeps the mode's default
#: (``perception.modes.MODEL_MIRROR``).
mirror_option = click.option(
    "--mirror/--no-mirror",
    "mirror",
    default=None,
    help="model mode: average each frame's network logits with its mirror image's (two passes); "
    "default: the mode's own setting.",
)
