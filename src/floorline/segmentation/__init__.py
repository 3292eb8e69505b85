"""Drivable-area segmentation: models, checkpoints, ONNX export and the deployed segmenter.

The only subpackage that imports torch, and only in the modules that need it: importing
``floorline.segmentation`` (or ``.errors``, ``.boundary``) stays torch-free, and ``.runtime`` runs an
exported ONNX model with onnxruntime alone.

- ``models``: ``create_model(name, **kw)`` for ``segnet``, ``unet``, ``fcn32s``, ``fast``;
  ``save_checkpoint`` / ``load_model``.
- ``export``: ``export_onnx(model, path, input_size)`` (dynamo exporter, checked against torch).
- ``runtime``: ``load_segmenter(spec, backend, threads) -> Segmenter`` with ``predict(rgb) -> mask``.
- ``boundary``: ``key_obstacle_pixels(mask)`` (column scan, numpy only).
"""

from __future__ import annotations

MODEL_NAMES: tuple[str, ...] = ("segnet", "unet", "fcn32s", "fast")
"""Architectures known to ``models.create_model`` (kept here so listing them does not import torch)."""
