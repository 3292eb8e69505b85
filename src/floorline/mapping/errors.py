"""Errors raised by the mapping stage (occupancy grid, prior map)."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class MappingError(FloorlineError):
    """A mapping failure that is not the user's input."""


class MappingInputError(InputError):
    """Bad mapping input: a parameter, a map file, a world without walls."""
