"""Errors of the segmentation stage.

``SegmentationError`` is anything this stage raises on purpose. ``SegmentationInputError`` and its
subclasses are bad user input (an unknown architecture, a missing or corrupt model file, a bad
``MODEL`` spec, a wrongly shaped image): they are ``InputError`` too, so the command line prints one
line and exits 2. ``ExportError`` is an ONNX export whose output disagrees with torch.
"""

from __future__ import annotations

from floorline.errors import FloorlineError, InputError


class SegmentationError(FloorlineError):
    """Base class of the segmentation stage's errors."""


class SegmentationInputError(SegmentationError, InputError):
    """Bad input to the segmentation stage; the message names the file, field or value."""


class UnknownModelError(SegmentationInputError):
    """An architecture name that the model registry does not know."""


class ModelFileError(SegmentationInputError):
    """A model file (checkpoint, run folder, ONNX) that is missing, unreadable or inconsistent."""


class ExportError(SegmentationError):
    """The exported ONNX graph does not reproduce the torch model's logits."""
