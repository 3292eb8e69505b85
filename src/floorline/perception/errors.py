"""Errors of the perception stage."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class PerceptionError(FloorlineError):
    """A perception failure that is not the user's input."""


class PerceptionInputError(InputError):
    """Bad perception input: a mask of the wrong shape, an unknown mode, a missing model."""
