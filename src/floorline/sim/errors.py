"""Errors of the simulator stage."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class SimError(FloorlineError):
    """The simulator could not build or run a scene (MuJoCo refused the model, rendering failed)."""


class SimInputError(InputError):
    """A world or rig asks for something the simulator cannot build (a bad texture image, a mesh)."""
