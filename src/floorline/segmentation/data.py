"""Training data for the segmentation networks: splits, augmentation and a torch ``Dataset``.

Training uses the dataset's *weak* labels only (``labels/``, 1 drivable, 0 not, 255 ignore); the
simulator's ground truth (``gt/``) is for evaluation and never reaches this module's tensors.

Validation is split by *world*: whole worlds of the train split are held out, chosen deterministically
from the seed, so model selection never sees a world the network trained on. Frames the dataset marks
``val`` are used as the validation set instead when there are any; ``test`` frames are never touched.

Augmentation works on float32 H×W×3 RGB in [0, 1] and is drawn from a numpy generator seeded by
``(seed, epoch, index)``: a sample's augmentation depends on nothing else (not the worker, not the
order), which is what makes a run repeatable with the same seed.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset

from floorline.errors import InputError
from floorline.labeling.floor_guard import FloorGuardConfig, guard_floor_labels
from floorline.segmentation.overhangs import OverhangConfig, paste_overhangs
from floorline.segmentation.poles import FloorGeometry, PoleConfig, paste_poles

IGNORE = 255


@dataclass(frozen=True)
class AugmentConfig:
    """Photometric and geometric augmentation; each factor is drawn uniformly in ``1 ± value``.

    The photometric steps change only the image; the flip mirrors image and label together.
    """

    brightness: float = 0.3  # multiplicative gain 1 ± b
    contrast: float = 0.3  # contrast about the image mean, 1 ± c
    saturation: float = 0.3  # blend towards / away from grey, 1 ± s
    # rotation of the colours about the grey axis, ± degrees: a full turn by default, because the test
    # worlds have floor and wall colours the training worlds never show
    hue_deg: float = 180.0
    noise_std: float = 0.03  # additive Gaussian noise, σ drawn in [0, noise_std] (image units 0..1)
    blur_prob: float = 0.3  # probability of a Gaussian blur
    blur_sigma_px: float = 1.2  # its σ drawn in [0.3, blur_sigma_px], pixels at the training size
    flip_prob: float = 0.5  # horizontal flip
    channel_shuffle_prob: float = 0.3  # permute R, G, B (colour is a weak cue for "floor")
    grayscale_prob: float = 0.1  # drop colour altogether
    # horizontal squeeze (off by default): with this probability the frame is narrowed by a factor
    # drawn in [squeeze_min, 1] and the rest of the width is filled by mirroring (see ``squeeze_columns``).
    # Every object gets thinner, so that a pole 3.6 cm wide might teach the network poles of 2 cm; a
    # column's label stays exact, because each column's boundary is a property of that column alone.
    # Measured in round 13 (a 3-epoch refresh at 0.5): it taught no thinner poles (BENCHMARKS.md)
    squeeze_prob: float = 0.0
    squeeze_min: float = 0.6
    # thin poles pasted on the floor with exact labels (off by default; ``segmentation.poles``): the
    # weak labels know a pole only where the scan plane meets it, and no training pole is below 3.6 cm.
    # Needs the camera's floor geometry (``SegmentationFrames`` takes it from the dataset's rig)
    poles: PoleConfig = field(default_factory=PoleConfig)
    # rounded objects (ellipsoids) pasted on the floor with exact labels (off by default;
    # ``segmentation.overhangs``): the floor seen beneath an object's bulge is not drivable, and the
    # training worlds hold few objects that overhang their contact. Needs the floor geometry too.
    # Measured in round 24 (a 3-epoch refresh at 0.5, BENCHMARKS.md): false near obstacles +26 % on
    # held-out train worlds, and it drove 11/24 against the bundled model's 15/24; not kept
    overhangs: OverhangConfig = field(default_factory=OverhangConfig)

    @classmethod
    def from_dict(cls, d: dict) -> AugmentConfig:
        """The inverse of ``dataclasses.asdict`` (a stored run's config; ranges may come back as lists)."""
        d = dict(d)
        poles = d.pop("poles", None)
        if isinstance(poles, dict):
            d["poles"] = PoleConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in poles.items()})
        elif isinstance(poles, PoleConfig):
            d["poles"] = poles
        over = d.pop("overhangs", None)
        if isinstance(over, dict):
            d["overhangs"] = OverhangConfig(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in over.items()}
            )
        elif isinstance(over, OverhangConfig):
            d["overhangs"] = over
        return cls(**d)

    def validate(self) -> None:
        self.poles.validate()
        self.overhangs.validate()
        for name in ("brightness", "contrast", "saturation"):
            v = getattr(self, name)
            if not 0.0 <= v < 1.0:
                raise InputError(f"must be in [0, 1), got {v}", field=f"augment.{name}")
        for name in ("blur_prob", "flip_prob", "channel_shuffle_prob", "grayscale_prob", "squeeze_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"must be a probability in [0, 1], got {v}", field=f"augment.{name}")
        if self.noise_std < 0 or self.hue_deg < 0 or self.blur_sigma_px < 0:
            raise InputError("noise_std, hue_deg and blur_sigma_px must be ≥ 0", field="augment")
        if not 0.0 < self.squeeze_min <= 1.0:
            raise InputError(f"must be in (0, 1], got {self.squeeze_min}", field="augment.squeeze_min")


NO_AUGMENT = AugmentConfig(
    brightness=0.0,
    contrast=0.0,
    saturation=0.0,
    hue_deg=0.0,
    noise_std=0.0,
    blur_prob=0.0,
    flip_prob=0.0,
    channel_shuffle_prob=0.0,
    grayscale_prob=0.0,
)


def _hue_rotation(angle_rad: float) -> np.ndarray:
    """3×3 rotation of RGB vectors about the grey axis (1, 1, 1)/√3 (Rodrigues' formula)."""
    k = np.full(3, 1.0 / math.sqrt(3.0))
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * kx + (1.0 - math.cos(angle_rad)) * (kx @ kx)


def augment(
    image: np.ndarray,
    label: np.ndarray,
    rng: np.random.Generator,
    config: AugmentConfig,
    floor: FloorGeometry | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Augment one sample.

    Args:
        image: H×W×3 float32 RGB in [0, 1].
        label: H×W uint8 (0/1/255).
        rng: the sample's generator; every draw comes from it.
        config: the ranges.
        floor: the camera's floor geometry at this size; pasted poles (``config.poles``) need it and
            are skipped without it.

    Returns:
        (image, label): float32 H×W×3 in [0, 1] and the label, flipped with the image if it was.
    """
    img = image.astype(np.float32, copy=True)
    if config.poles.prob and floor is not None:
        # a child generator: the other steps' draws stay what they were without poles. Pasted first,
        # so that the photometric steps, the blur and the flip treat a pole like the rest of the frame
        (pole_rng,) = rng.spawn(1)
        if pole_rng.uniform() < config.poles.prob:
            img, label, _ = paste_poles(img, label, pole_rng, floor, config.poles)
    if config.overhangs.prob and floor is not None:
        # its own child generator, spawned after the poles' one, for the same reason: turning this on
        # leaves every other draw as it was. Pasted after the poles: each paste checks the label as it
        # stands, so an ellipsoid goes only in front of whatever is drawn already, poles included
        (over_rng,) = rng.spawn(1)
        if over_rng.uniform() < config.overhangs.prob:
            img, label, _ = paste_overhangs(img, label, over_rng, floor, config.overhangs)
    # every draw happens whether or not its step is active, so changing one range keeps the others
    gain, contrast, sat, hue_u, noise_u, blur_u, sigma_u, flip_u = rng.uniform(-1.0, 1.0, size=8)
    if config.brightness:
        img *= 1.0 + config.brightness * gain
    if config.contrast:
        mean = float(img.mean())
        img = (img - mean) * (1.0 + config.contrast * contrast) + mean
    if config.saturation:
        grey = img.mean(axis=2, keepdims=True)
        img = grey + (img - grey) * (1.0 + config.saturation * sat)
    if config.hue_deg:
        rot = _hue_rotation(math.radians(config.hue_deg * hue_u)).astype(np.float32)
        img = img @ rot.T
    if config.blur_prob and (blur_u + 1.0) / 2.0 < config.blur_prob:
        sigma = 0.3 + (sigma_u + 1.0) / 2.0 * max(config.blur_sigma_px - 0.3, 0.0)
        img = cv2.GaussianBlur(img, (0, 0), sigmaX=sigma)
    if config.noise_std:
        sigma = config.noise_std * (noise_u + 1.0) / 2.0
        img = img + rng.normal(0.0, sigma, size=img.shape).astype(np.float32)
    if config.flip_prob and (flip_u + 1.0) / 2.0 < config.flip_prob:
        img = img[:, ::-1]
        label = label[:, ::-1]
    shuffle_u, gray_u = rng.uniform(0.0, 1.0, size=2)
    perm = rng.permutation(3)
    if shuffle_u < config.channel_shuffle_prob:
        img = img[..., perm]
    if gray_u < config.grayscale_prob:
        img = np.repeat(img.mean(axis=2, keepdims=True), 3, axis=2)
    # drawn last, so that a config without the squeeze gets the same draws as before it existed
    if config.squeeze_prob:
        squeeze_u, factor_u, offset_u = rng.uniform(0.0, 1.0, size=3)
        if squeeze_u < config.squeeze_prob:
            factor = config.squeeze_min + factor_u * (1.0 - config.squeeze_min)
            img, label = squeeze_columns(img, label, factor, offset_u)
    return np.ascontiguousarray(np.clip(img, 0.0, 1.0, dtype=np.float32)), np.ascontiguousarray(label)


def squeeze_columns(
    image: np.ndarray, label: np.ndarray, factor: float, offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """Narrow a frame horizontally by ``factor`` and fill the freed width by mirroring.

    The image (H×W×C float) is area-resampled to ``round(factor·W)`` columns, placed ``offset`` (0..1)
    of the freed width from the left, and the bands either side are its mirror image (reflection
    without repeating the edge column, as ``cv2.BORDER_REFLECT_101``), so no seam appears. The label
    (H×W, 0 non-drivable, 1 drivable, 255 ignore) goes the same way, each output pixel taking the most
    cautious of the source pixels it covers: non-drivable if any is, else ignore if any is, else
    drivable. A thin obstacle therefore never vanishes from the label, however narrow it becomes, and a
    column's label stays top-down (non-drivable above, drivable below) because a union of top segments
    is one.
    """
    h, w = label.shape[:2]
    ws = max(1, min(w, round(factor * w)))
    if ws == w:
        return image, label
    small = cv2.resize(image, (ws, h), interpolation=cv2.INTER_AREA)
    # the covering source columns of output column j: [j·w/ws, (j+1)·w/ws)
    edges = np.arange(ws + 1) * (w / ws)
    lo = np.floor(edges[:-1] + 1e-9).astype(np.int64)
    hi = np.maximum(np.ceil(edges[1:] - 1e-9).astype(np.int64), lo + 1)
    blocked = np.zeros((h, ws), dtype=bool)
    unknown = np.zeros((h, ws), dtype=bool)
    lab = np.asarray(label)
    for k in range(int((hi - lo).max())):
        src = np.minimum(lo + k, w - 1)
        inside = (lo + k) < hi
        blocked |= (lab[:, src] == 0) & inside
        unknown |= (lab[:, src] == IGNORE) & inside
    small_label = np.where(blocked, 0, np.where(unknown, IGNORE, 1)).astype(lab.dtype)
    left = round(offset * (w - ws))
    right = w - ws - left
    img = cv2.copyMakeBorder(small, 0, 0, left, right, cv2.BORDER_REFLECT_101)
    lbl = cv2.copyMakeBorder(small_label, 0, 0, left, right, cv2.BORDER_REFLECT_101)
    if img.ndim == 2:  # copyMakeBorder drops a single channel axis
        img = img[..., None]
    return img.astype(image.dtype, copy=False), lbl


@dataclass(frozen=True)
class Split:
    """Frame ids for training and validation, and the worlds behind them."""

    train_ids: tuple[int, ...]
    val_ids: tuple[int, ...]
    train_worlds: tuple[str, ...]
    val_worlds: tuple[str, ...]
    source: str  # "val-split" (the dataset's own val frames), "held-out-worlds" or "none"


def split_by_world(frames: Sequence, val_fraction: float = 0.2, seed: int = 0) -> Split:
    """Training and validation frames of a dataset, validation by held-out world.

    Args:
        frames: the dataset's ``FrameRecord`` list (``id``, ``world``, ``split``).
        val_fraction: fraction of the train split's worlds held out (at least one when there are two or
            more worlds; none when there is only one, and then there is no validation).
        seed: picks the held-out worlds (the same seed, the same worlds).
    """
    if not 0.0 <= val_fraction < 1.0:
        raise InputError(f"must be in [0, 1), got {val_fraction}", field="val_fraction")
    train = [f for f in frames if f.split == "train"]
    val = [f for f in frames if f.split == "val"]
    if not train:
        raise InputError("dataset has no frames in the train split", field="split")
    if val:
        return Split(
            tuple(f.id for f in train),
            tuple(f.id for f in val),
            tuple(sorted({f.world for f in train})),
            tuple(sorted({f.world for f in val})),
            "val-split",
        )
    worlds = sorted({f.world for f in train})
    n_val = 0
    if val_fraction > 0 and len(worlds) >= 2:
        n_val = min(max(1, round(val_fraction * len(worlds))), len(worlds) - 1)
    shuffled = list(worlds)
    random.Random(seed).shuffle(shuffled)
    held = set(shuffled[:n_val])
    return Split(
        tuple(f.id for f in train if f.world not in held),
        tuple(f.id for f in train if f.world in held),
        tuple(w for w in worlds if w not in held),
        tuple(w for w in worlds if w in held),
        "held-out-worlds" if held else "none",
    )


def resize_pair(image: np.ndarray, label: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Resize an H×W×3 uint8 image (area / linear) and its label (nearest, so 255 stays 255) to (W, H)."""
    w, h = size
    if image.shape[:2] != (h, w):
        shrink = w < image.shape[1] and h < image.shape[0]
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    if label.shape[:2] != (h, w):
        label = cv2.resize(label, (w, h), interpolation=cv2.INTER_NEAREST)
    return image, label


def floor_geometry(dataset: object, input_size: tuple[int, int]) -> FloorGeometry | None:
    """The dataset's camera over the floor at the training size ``(W, H)``, or None without a rig.

    Intrinsics scale with the resize (pixel-centre convention, as ``PinholeCamera.scaled``).
    """
    rig = getattr(dataset, "rig", None)
    cam = getattr(rig, "camera", None)
    if cam is None:
        return None
    w, h = input_size
    return FloorGeometry(cam.model().scaled(w, h), float(cam.height_m), float(cam.tilt_rad))


class SegmentationFrames(TorchDataset):
    """Frames of a dataset as ``(image (3,H,W) float32 in [0,1], label (H,W) int64)`` at ``input_size``.

    Labels are the weak labels (255 ignore), resized with nearest neighbour. ``set_epoch`` changes the
    augmentation draws; index ``i`` in epoch ``e`` always gets the same augmentation for a seed.
    With ``cache`` the resized uint8 frames are kept in memory (input_size W·H·4 bytes per frame).
    With ``floor_guard`` (and a rig), augmented items first pass their weak label through
    :func:`floorline.labeling.floor_guard.guard_floor_labels` at the training size (near-obstacle floor
    that does not look like floor is ignored); un-augmented items (validation) keep the weak label.
    """

    def __init__(
        self,
        dataset,
        ids: Sequence[int],
        input_size: tuple[int, int],
        augment_config: AugmentConfig | None = None,
        seed: int = 0,
        cache: bool = True,
        floor_guard: FloorGuardConfig | None = None,
    ) -> None:
        self.dataset = dataset
        self.ids = tuple(int(i) for i in ids)
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.augment_config = augment_config
        if augment_config is not None:
            augment_config.validate()
        self.seed = int(seed)
        self.epoch = 0
        self.cache = cache
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.floor = floor_geometry(dataset, self.input_size)
        self.floor_guard = floor_guard
        self._guarded: dict[int, np.ndarray] = {}

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def without_augmentation(self) -> SegmentationFrames:
        """The same frames, un-augmented, sharing this one's cache."""
        view = SegmentationFrames(self.dataset, self.ids, self.input_size, None, self.seed, self.cache)
        view._cache = self._cache
        return view

    def __len__(self) -> int:
        return len(self.ids)

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """The resized uint8 image and label of item ``index`` (no augmentation)."""
        frame_id = self.ids[index]
        hit = self._cache.get(frame_id)
        if hit is not None:
            return hit
        image = np.asarray(self.dataset.image(frame_id))
        label = self.dataset.label(frame_id)
        if label is None or np.asarray(label).shape[:2] != image.shape[:2]:
            raise InputError(
                f"label of frame {frame_id} is missing or not the image's size", field=f"labels/{frame_id}"
            )
        pair = resize_pair(image, np.asarray(label, dtype=np.uint8), self.input_size)
        if self.cache:
            self._cache[frame_id] = pair
        return pair

    def guarded_label(self, index: int) -> np.ndarray:
        """Item ``index``'s resized label after the floor guard (the label itself without a guard or a
        rig). Deterministic per frame, so it is cached with the frames."""
        image_u8, label = self.load(index)
        if self.floor_guard is None or self.floor is None:
            return label
        frame_id = self.ids[index]
        hit = self._guarded.get(frame_id)
        if hit is None:
            hit = guard_floor_labels(image_u8, label, self.floor, self.floor_guard)
            if self.cache:
                self._guarded[frame_id] = hit
        return hit

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        image_u8, label = self.load(index)
        image = image_u8.astype(np.float32) / 255.0
        if self.augment_config is not None:
            label = self.guarded_label(index)
            rng = np.random.default_rng([self.seed, self.epoch, index])
            image, label = augment(image, label, rng, self.augment_config, self.floor)
        return (
            torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))),
            torch.from_numpy(label.astype(np.int64)),
        )
