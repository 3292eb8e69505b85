"""The deployed segmenter: camera frame in, drivable mask out, with torch or onnxruntime.

``load_segmenter(spec, backend="onnx", threads=2)`` accepts every ``MODEL`` of the command line:

- a run folder (its ``best.pt``, else ``model.pt``, else ``last.pt``) or a ``.pt`` checkpoint;
- a ``.onnx`` file written by ``export.export_onnx`` (onnxruntime only);
- ``default``: the bundled model, ``floorline/assets/default_model.onnx``;
- ``init:ARCH[@WIDTH]``: a randomly initialised ``ARCH`` (for timing only);
- ``classic``: the appearance-based baseline (``floorline.segmentation.classic``).

A torch model asked for with ``backend="onnx"`` is exported to a temporary file first (and checked
against torch). ``Segmenter.predict(rgb)`` takes an H×W×3 uint8 RGB frame and returns an H×W uint8
mask at the same size, 1 = drivable, 0 = not: resizing to the network and the argmax are included,
so timing ``predict`` times the whole deployed step.

``mirror=True`` (a network's option, not the classic baseline's) runs the network on the frame and on
its left-right mirror image and averages the two passes' logits, the mirrored one flipped back, before
the argmax: test-time mirror averaging. The networks are trained with mirrored frames
(``segmentation.data``), so the two passes see equally familiar images and their errors are partly
independent; the result is exactly mirror-equivariant, and it costs a second pass.

An ONNX graph has a fixed frame size (480×640 unless exported otherwise); a frame of another size is
resized to it (OpenCV, area when shrinking, bilinear when enlarging) and the mask resized back
(nearest). The torch backend accepts any size directly. This module imports neither torch nor
onnxruntime until a backend needs it: running a ``.onnx`` model needs onnxruntime alone.
"""

from __future__ import annotations

import abc
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from floorline.segmentation import MODEL_NAMES
from floorline.segmentation.errors import ModelFileError, SegmentationError, SegmentationInputError

DEFAULT_MODEL_PATH = Path(__file__).resolve().parent.parent / "assets" / "default_model.onnx"
BACKENDS = ("onnx", "torch")
SPEC_HELP = "a run folder, a .pt, a .onnx, 'default', 'init:ARCH[@WIDTH]' or 'classic'"


def check_rgb(rgb: Any) -> np.ndarray:
    """``rgb`` as a C-contiguous H×W×3 uint8 array, or ``SegmentationInputError``."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        desc = (
            f"{rgb.dtype} array of shape {rgb.shape}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        )
        raise SegmentationInputError(f"expected an HxWx3 uint8 RGB image, got {desc}", field="image")
    if rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise SegmentationInputError(f"empty image of shape {rgb.shape}", field="image")
    return np.ascontiguousarray(rgb)


class Segmenter(abc.ABC):
    """Frame in, mask out. ``backend`` and ``name`` describe it; ``parameters`` is None if unknown."""

    backend: str = ""
    name: str = ""
    parameters: int | None = None
    #: Average each frame's logits with those of its mirror image (module docstring).
    mirror: bool = False

    @abc.abstractmethod
    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """H×W uint8 mask (1 drivable, 0 not) for an H×W×3 uint8 RGB frame."""

    def predict_batch(self, images: Sequence[np.ndarray] | np.ndarray) -> np.ndarray | list[np.ndarray]:
        """Masks for several frames: an (N, H, W) array when all frames share a size, else a list."""
        masks = [self.predict(img) for img in images]
        if masks and all(m.shape == masks[0].shape for m in masks):
            return np.stack(masks)
        return masks

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, backend={self.backend!r})"


class OnnxSegmenter(Segmenter):
    """An exported graph (``export.export_onnx``) in onnxruntime, ``threads`` intra-op threads."""

    backend = "onnx"

    def __init__(
        self,
        model: str | os.PathLike | bytes,
        threads: int = 2,
        name: str | None = None,
        mirror: bool = False,
    ) -> None:
        import onnxruntime as ort

        self.mirror = bool(mirror)
        source = model if isinstance(model, bytes) else str(model)
        label = "<bytes>" if isinstance(model, bytes) else str(model)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(source, sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own pybind types for bad files
            reason = " ".join(str(exc).split())[:200]
            raise ModelFileError(f"not a loadable ONNX model ({reason})", path=label) from exc
        inputs = self.session.get_inputs()
        outputs = [o.name for o in self.session.get_outputs()]
        shape = inputs[0].shape if len(inputs) == 1 else None
        if (
            shape is None
            or inputs[0].name != "image"
            or inputs[0].type != "tensor(uint8)"
            or len(shape) != 4
            or shape[0] != 1
            or shape[3] != 3
            or not all(isinstance(s, int) for s in shape)
            or "mask" not in outputs
        ):
            found = [(i.name, i.type, i.shape) for i in inputs]
            raise ModelFileError(
                f"not a floorline segmentation graph: expected input 'image' uint8 (1, H, W, 3) and "
                f"output 'mask', found inputs {found} and outputs {outputs}",
                path=label,
            )
        self.image_size = (int(shape[2]), int(shape[1]))  # (width, height)
        meta = self.session.get_modelmeta().custom_metadata_map.get("floorline")
        self.metadata: dict[str, Any] = json.loads(meta) if meta else {}
        params = self.metadata.get("parameters")
        self.parameters = int(params) if params is not None else None
        self.name = name or label

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        rgb = check_rgb(rgb)
        h, w = rgb.shape[:2]
        gw, gh = self.image_size
        if (w, h) != (gw, gh):
            import cv2

            interp = cv2.INTER_AREA if w > gw and h > gh else cv2.INTER_LINEAR
            frame = cv2.resize(rgb, (gw, gh), interpolation=interp)
        else:
            frame = rgb
        if self.mirror:
            mask = floor_mask(self._mirrored_logits(frame))
        else:
            mask = self.session.run(["mask"], {"image": frame[None]})[0][0]
        if (w, h) != (gw, gh):
            import cv2

            mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_NEAREST)
        return mask

    def predict_with_confidence(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mask and, per pixel, P(drivable) in [0, 1] (float32, the softmax of the two logits)."""
        rgb = check_rgb(rgb)
        h, w = rgb.shape[:2]
        gw, gh = self.image_size
        import cv2

        frame = rgb if (w, h) == (gw, gh) else cv2.resize(rgb, (gw, gh), interpolation=cv2.INTER_AREA)
        if self.mirror:
            logits = self._mirrored_logits(frame)
            mask = floor_mask(logits)
        else:
            both, masks = self.session.run(["logits", "mask"], {"image": frame[None]})
            logits, mask = both[0], masks[0]
        z = np.clip(logits[1] - logits[0], -30.0, 30.0)
        prob = (1.0 / (1.0 + np.exp(-z))).astype(np.float32)
        if (w, h) != (gw, gh):
            mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_NEAREST)
            prob = cv2.resize(prob, (w, h), interpolation=cv2.INTER_LINEAR)
        return mask, prob

    def _mirrored_logits(self, frame: np.ndarray) -> np.ndarray:
        """(2, H, W) mirror-averaged logits of a frame at the graph's size."""
        logits = self.session.run(["logits"], {"image": frame[None]})[0][0]
        flipped = self.session.run(["logits"], {"image": np.ascontiguousarray(frame[None, :, ::-1])})[0][0]
        return mirror_mean(logits, flipped)


def mirror_mean(logits: np.ndarray, mirrored: np.ndarray) -> np.ndarray:
    """The mean of ``logits`` (..., H, W) and of ``mirrored``, the logits of the mirrored frame, flipped back
    along the last (width) axis. The sum is taken in one order for both, so the result is exactly
    mirror-equivariant: swapping the frame for its mirror image mirrors the result bit for bit."""
    return 0.5 * (logits + mirrored[..., ::-1])


def floor_mask(logits: np.ndarray) -> np.ndarray:
    """uint8 mask (1 drivable) of logits (..., 2, H, W). The graph's ArgMax keeps the first index on a
    tie, so a pixel is floor only when its drivable logit is strictly larger, as here."""
    return (logits[..., 1, :, :] > logits[..., 0, :, :]).astype(np.uint8)


class TorchSegmenter(Segmenter):
    """A torch model (``SegmentationModel``) in inference mode, torch limited to ``threads`` threads."""

    backend = "torch"

    def __init__(self, model: Any, threads: int = 2, name: str | None = None, mirror: bool = False) -> None:
        import torch

        from floorline.segmentation.export import DeployModule

        torch.set_num_threads(threads)
        self._torch = torch
        self.model = model.eval()
        self.module = DeployModule(self.model).eval()
        self.parameters = model.num_parameters()
        self.name = name or f"{model.name}@{model.width:g}"
        self.mirror = bool(mirror)

    def _run(self, batch: np.ndarray) -> np.ndarray:
        with self._torch.inference_mode():
            if not self.mirror:
                return self.module(self._torch.from_numpy(batch))[1].numpy()
            logits = self.module(self._torch.from_numpy(batch))[0].numpy()
            flipped = self.module(self._torch.from_numpy(np.ascontiguousarray(batch[:, :, ::-1])))[0].numpy()
        return floor_mask(mirror_mean(logits, flipped))

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        return self._run(check_rgb(rgb)[None])[0]

    def predict_batch(self, images: Sequence[np.ndarray] | np.ndarray) -> np.ndarray | list[np.ndarray]:
        frames = [check_rgb(img) for img in images]
        if frames and all(f.shape == frames[0].shape for f in frames):
            return self._run(np.stack(frames))
        return [self._run(f[None])[0] for f in frames]


class DelegatingSegmenter(Segmenter):
    """Wraps an object with ``predict(rgb) -> mask`` (the classic baseline) in this interface."""

    def __init__(self, inner: Any, name: str, backend: str) -> None:
        self.inner = inner
        self.name = name
        self.backend = backend

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        return np.asarray(self.inner.predict(check_rgb(rgb)), dtype=np.uint8)


def parse_init_spec(spec: str) -> tuple[str, float]:
    """``init:ARCH[@WIDTH]`` -> (arch, width)."""
    body = spec[len("init:") :]
    arch, _, width_text = body.partition("@")
    arch = arch.strip().lower()
    if arch not in MODEL_NAMES:
        raise SegmentationInputError(
            f"unknown architecture {arch!r} in {spec!r}; valid names: {', '.join(MODEL_NAMES)}", field="model"
        )
    if not width_text:
        return arch, 1.0
    try:
        width = float(width_text)
    except ValueError:
        raise SegmentationInputError(f"bad width {width_text!r} in {spec!r}", field="model") from None
    return arch, width


def _classic() -> Segmenter:
    try:
        from floorline.segmentation.classic import ClassicSegmenter
    except ImportError as exc:
        raise SegmentationError(f"the classic segmenter is not available: {exc}") from exc
    inner = ClassicSegmenter()
    if isinstance(inner, Segmenter):
        return inner
    return DelegatingSegmenter(inner, name="classic", backend="classic")


def _torch_to_onnx(model: Any, threads: int, name: str, mirror: bool = False) -> OnnxSegmenter:
    from floorline.segmentation.export import export_onnx

    with tempfile.TemporaryDirectory(prefix="floorline-onnx-") as tmp:
        path = Path(tmp) / "model.onnx"
        export_onnx(model, path)
        data = path.read_bytes()
    return OnnxSegmenter(data, threads=threads, name=name, mirror=mirror)


def load_segmenter(
    spec: str | os.PathLike, backend: str = "onnx", threads: int = 2, mirror: bool = False
) -> Segmenter:
    """A ``Segmenter`` for ``spec`` (see the module docstring) on ``backend`` with ``threads`` threads;
    ``mirror`` turns on mirror averaging (networks only)."""
    if backend not in BACKENDS:
        raise SegmentationInputError(
            f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}", field="backend"
        )
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise SegmentationInputError(f"threads must be a positive integer, got {threads!r}", field="threads")
    if not isinstance(mirror, bool):
        raise SegmentationInputError(f"mirror must be True or False, got {mirror!r}", field="mirror")
    text = os.fspath(spec)
    if text == "classic":
        if mirror:
            raise SegmentationInputError(
                "mirror averaging is for a network's logits; the classic segmenter has none", field="mirror"
            )
        return _classic()
    if text == "default":
        if not DEFAULT_MODEL_PATH.is_file():
            raise ModelFileError(
                "the bundled default model is not installed; train and export one "
                "(floorline train ... then floorline export RUN --out "
                "src/floorline/assets/default_model.onnx) or pass " + SPEC_HELP,
                path=DEFAULT_MODEL_PATH,
            )
        text = str(DEFAULT_MODEL_PATH)
    if text.startswith("init:"):
        arch, width = parse_init_spec(text)
        from floorline.segmentation.models import create_model

        model = create_model(arch, width=width).eval()
        name = f"init:{arch}@{width:g}"
    elif text.lower().endswith(".onnx"):
        path = Path(text)
        if not path.is_file():
            raise ModelFileError("no such ONNX file", path=path)
        if backend != "onnx":
            raise SegmentationInputError(
                f"{path}: an ONNX model runs only with the onnx backend, not {backend!r}", field="backend"
            )
        return OnnxSegmenter(path, threads=threads, name=str(spec), mirror=mirror)
    else:
        path = Path(text)
        if not path.exists():
            raise ModelFileError(f"no such model file or run folder; MODEL is {SPEC_HELP}", path=path)
        from floorline.segmentation.models import load_model

        model = load_model(path)
        name = str(spec)
    if backend == "torch":
        return TorchSegmenter(model, threads=threads, name=name, mirror=mirror)
    return _torch_to_onnx(model, threads, name, mirror=mirror)
