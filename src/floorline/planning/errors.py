"""Errors raised by the planning stage."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class PlanningError(FloorlineError):
    """A planning failure that is not the user's input (e.g. no path exists)."""


class PlanningInputError(InputError):
    """Bad planning input: a waypoint array, a parameter value."""
