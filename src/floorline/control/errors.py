"""Errors of the control stage."""

from __future__ import annotations

from floorline.errors import InputError


class ControlError(InputError):
    """A path or controller setting that cannot be used (too few points, mismatched arrays, bad gains)."""
