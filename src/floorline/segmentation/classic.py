"""The appearance-based floor detector of Ulrich & Nourbakhsh (2000), the classic baseline.

"Appearance-Based Obstacle Detection with Monocular Color Vision" (AAAI 2000), non-adaptive mode, per
image:

1. low-pass the image (the paper uses a 5×5 Gaussian) and convert it to HSV;
2. take a *reference area* — a trapezoid at the bottom centre of the image, the floor just in front of
   the robot — and assume it is floor;
3. build a hue histogram and an intensity (V) histogram of the reference pixels;
4. a pixel is floor when the reference histograms hold enough mass at *both* its hue bin and its
   intensity bin, an obstacle when either bin is below its threshold.

Hue is meaningless for nearly grey or nearly black pixels (the paper's remark on low saturation and
intensity): such pixels are left out of the hue histogram and are judged by intensity alone. The hue
histogram is still normalised by *all* reference pixels, so a grey floor leaves every hue bin nearly
empty and a coloured object on it is rejected by the hue test.

The per-pixel classification is then turned into the same column-wise free space as the labels and
the networks (DESIGN §5.1): per image column the run of floor pixels from the bottom row up to the
first obstacle pixel is drivable, the rest is not. A small median filter before the column scan keeps
a single speckle of texture from cutting a column short (the paper cleans its binary image likewise).

Defaults (thresholds, median size) were picked on a small *train*-split simulated dataset (3 office
worlds, 24 frames: mIoU 0.78 with the paper-like 5 px median and 0.004 thresholds, 0.88 with these);
test worlds were not looked at for the choice.

Images are H×W×3 uint8 RGB; masks are H×W uint8, 1 drivable, 0 not (no ignore value). The detector
works at a reduced resolution (``ClassicConfig.work_size``) and scales the mask back with nearest
neighbour, so the boundary is quantised to ``height / work_height`` rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from floorline.errors import InputError
from floorline.segmentation.runtime import Segmenter, check_rgb


@dataclass(frozen=True)
class ClassicConfig:
    """Parameters of the detector (fractions are of the image size unless stated)."""

    work_size: tuple[int, int] = (320, 240)  # (width, height) the detector runs at, px
    blur_px: int = 5  # Gaussian low-pass kernel at work resolution (odd), px; 0 or 1 disables
    hue_bins: int = 32  # over 0..360°
    intensity_bins: int = 32  # over V in 0..1
    hue_threshold: float = 0.002  # a hue bin must hold this fraction of the reference pixels
    intensity_threshold: float = 0.002  # likewise for the intensity bin
    min_saturation: float = 0.12  # below this S (0..1) hue is undefined: intensity test only
    min_intensity: float = 0.08  # below this V (0..1) hue is undefined as well
    ref_bottom_width: float = 0.5  # trapezoid base width (fraction of image width), on the bottom row
    ref_top_width: float = 0.3  # trapezoid top width (fraction of image width)
    ref_height: float = 0.12  # trapezoid height (fraction of image height)
    median_px: int = 9  # median filter of the floor/obstacle image before the column scan (odd); 1 off

    def validate(self) -> None:
        """Raise ``InputError`` naming the first bad field."""
        w, h = self.work_size
        if w < 8 or h < 8:
            raise InputError(f"work_size must be at least 8×8 px, got {self.work_size}", field="work_size")
        for name in ("blur_px", "median_px"):
            v = getattr(self, name)
            if v < 0 or (v > 1 and v % 2 == 0):
                raise InputError(f"must be 0, 1 or an odd number of px, got {v}", field=name)
        for name in ("hue_bins", "intensity_bins"):
            if getattr(self, name) < 2:
                raise InputError(f"needs at least 2 bins, got {getattr(self, name)}", field=name)
        for name in ("ref_bottom_width", "ref_top_width", "ref_height"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise InputError(f"must be in (0, 1], got {v}", field=name)


def reference_area(width: int, height: int, config: ClassicConfig) -> np.ndarray:
    """Boolean H×W mask of the reference trapezoid at the bottom centre of a ``width``×``height`` image."""
    rows = np.arange(height, dtype=np.float64)[:, None]
    cols = np.arange(width, dtype=np.float64)[None, :]
    top = height * (1.0 - config.ref_height)
    # 0 on the bottom row, 1 on the trapezoid's top edge; the half width is interpolated between them
    t = (height - 1 - rows) / max(height - 1 - top, 1.0)
    half = 0.5 * width * (config.ref_bottom_width + t * (config.ref_top_width - config.ref_bottom_width))
    centre = 0.5 * (width - 1)
    return (rows >= top) & (np.abs(cols - centre) <= half)


def column_free_space(floor: np.ndarray) -> np.ndarray:
    """Column-wise free space of a boolean H×W floor image: per column, the bottom run of floor pixels.

    Returns an H×W uint8 mask, 1 from the bottom row up to (not including) the lowest non-floor pixel.
    """
    height = floor.shape[0]
    obstacle_from_bottom = ~floor[::-1]
    run = np.where(obstacle_from_bottom.any(axis=0), obstacle_from_bottom.argmax(axis=0), height)
    rows = np.arange(height)[:, None]
    return (rows >= height - run[None, :]).astype(np.uint8)


class ClassicSegmenter(Segmenter):
    """Ulrich & Nourbakhsh's floor detector behind the runtime's ``Segmenter`` interface.

    ``predict(rgb)`` takes an H×W×3 uint8 RGB image and returns the H×W uint8 drivable mask (0/1) at
    the input size; ``predict_batch`` (from ``Segmenter``) does the same for several images.
    """

    name = "classic"
    backend = "classic"
    parameters = None

    def __init__(self, config: ClassicConfig | None = None) -> None:
        self.config = config or ClassicConfig()
        self.config.validate()
        w, h = self.config.work_size
        self._reference = reference_area(w, h, self.config)

    def floor_pixels(self, rgb: np.ndarray) -> np.ndarray:
        """Per-pixel classification at work resolution: boolean h×w, True where the pixel looks like floor."""
        cfg = self.config
        rgb = check_rgb(rgb)
        w, h = cfg.work_size
        img = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA) if rgb.shape[:2] != (h, w) else rgb
        if cfg.blur_px > 1:
            img = cv2.GaussianBlur(img, (cfg.blur_px, cfg.blur_px), 0)
        # float32 input: H in [0, 360), S and V in [0, 1]
        hsv = cv2.cvtColor(img.astype(np.float32) / 255.0, cv2.COLOR_RGB2HSV)
        hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        chromatic = (sat >= cfg.min_saturation) & (val >= cfg.min_intensity)
        hue_bin = np.minimum((hue * (cfg.hue_bins / 360.0)).astype(np.int64), cfg.hue_bins - 1)
        val_bin = np.minimum((val * cfg.intensity_bins).astype(np.int64), cfg.intensity_bins - 1)

        ref = self._reference
        n_ref = float(ref.sum())
        ref_chromatic = ref & chromatic
        hue_hist = np.bincount(hue_bin[ref_chromatic], minlength=cfg.hue_bins) / n_ref
        val_hist = np.bincount(val_bin[ref], minlength=cfg.intensity_bins) / n_ref

        hue_ok = ~chromatic | (hue_hist[hue_bin] >= cfg.hue_threshold)
        val_ok = val_hist[val_bin] >= cfg.intensity_threshold
        floor = hue_ok & val_ok
        if cfg.median_px > 1:
            floor = cv2.medianBlur(floor.astype(np.uint8) * 255, cfg.median_px) > 127
        return floor

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """H×W uint8 drivable mask (1 drivable, 0 not) at the input image's size."""
        rgb = check_rgb(rgb)
        mask = column_free_space(self.floor_pixels(rgb))
        height, width = rgb.shape[:2]
        if mask.shape != (height, width):
            mask = cv2.resize(mask, (width, height), interpolation=cv2.INTER_NEAREST)
        return mask

    def __repr__(self) -> str:
        return f"ClassicSegmenter({self.config})"
