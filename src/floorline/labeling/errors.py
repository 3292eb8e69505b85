"""Errors of the labelling stage."""

from __future__ import annotations

from floorline.errors import InputError


class LabelError(InputError):
    """Bad labelling input: a scan of the wrong length, a mask of the wrong shape, a bad setting."""
