"""Errors of the navigation loop."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class NavigationError(FloorlineError):
    """The loop cannot run (e.g. no global path exists)."""


class NavigationInputError(InputError):
    """Bad navigation input: an unknown mode, a missing model."""
