"""Errors of the geometry stage (camera models, calibration files)."""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class GeometryError(FloorlineError):
    """A geometric computation that cannot be done (a degenerate pose, a ray parallel to the floor)."""


class CalibrationError(InputError):
    """A camera calibration file that cannot be used; the message names the file and the field."""
