"""Errors shared by every stage.

Each subpackage has its own ``errors.py`` whose classes derive from these, so a caller can catch one
stage's failures or all of floorline's. ``InputError`` is bad user input (a file, a field, a value):
the command line prints its message on one line and exits 2.
"""

from __future__ import annotations


class FloorlineError(Exception):
    """Base class of every error floorline raises on purpose."""


class InputError(FloorlineError, ValueError):
    """Bad input from the user: the message names the file, the field or the value."""

    def __init__(self, message: str, *, path: object | None = None, field: str | None = None) -> None:
        parts = []
        if path is not None:
            parts.append(str(path))
        if field is not None:
            parts.append(field)
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.path = path
        self.field = field
