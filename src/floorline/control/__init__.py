"""Path tracking for the differential-drive robot: LQR (default) and pure pursuit (DESIGN §5.6)."""

from __future__ import annotations

from floorline.control.lqr import LQRConfig, LQRController
from floorline.control.path import SpeedLimits, TrackPath
from floorline.control.pure_pursuit import PurePursuit, PurePursuitConfig

__all__ = ["LQRConfig", "LQRController", "PurePursuit", "PurePursuitConfig", "SpeedLimits", "TrackPath"]
