"""Errors of the worlds stage."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class WorldError(InputError):
    """A world file (or a value in it) is invalid; the message names the file and the key path."""


class GenerationError(FloorlineError):
    """The procedural generator could not build a valid world for a seed (it retries first)."""
