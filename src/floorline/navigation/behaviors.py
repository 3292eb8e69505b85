"""Behaviours (DESIGN §8, after Nav2's behavior server and navigator): the progress checker and the
recovery sequence.

**Progress checker** (Nav2's SimpleProgressChecker, its defaults): the robot must move
``required_movement_m`` (0.5 m) within ``time_allowance_s`` (10 s) of the last check point, or it is
stuck. Time spent in a recovery does not count against it (the checker is reset when one ends).

**Recovery sequence** (Nav2's default behaviour tree: clear costmap, spin, wait, back up, with a
bounded number of retries), in this order, each followed by a global replan:

1. ``clear``: forget the obstacle layer beyond ``clear_keep_radius_m`` of the robot (false obstacles
   far away go; what is next to the robot stays, so nothing it is about to hit is forgotten); the
   first clear of a streak may also keep cells confirmed over several frames
   (``clear_keep_logodds``), and a later one forgets them too;
2. ``spin``: turn in place by ``spin_rad`` to look again (the camera sees only ~80°);
3. ``backup``: drive straight back ``backup_m`` at ``backup_speed_mps`` when the costmap behind is free;
4. ``wait``: stand still ``wait_s`` (a person or a door may move);

then the sequence starts again. After ``max_retries`` recoveries without the robot making
``reset_after_m`` of progress in between, the navigator aborts with the reason.

Every behaviour is a small state machine driven by the stack: ``start(pose, t)`` then
``command(pose, t) -> (v, ω) | None`` at the control rate, ``None`` when it has finished.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from floorline.geometry.transforms import wrap_angle
from floorline.navigation.errors import NavigationInputError

RECOVERY_ORDER = ("clear", "spin", "backup", "wait")


@dataclass(frozen=True)
class ProgressConfig:
    """Nav2 SimpleProgressChecker: ``required_movement_m`` (m) within ``time_allowance_s`` (s)."""

    required_movement_m: float = 0.5
    time_allowance_s: float = 10.0


class ProgressChecker:
    """Is the robot getting anywhere? (see the module docstring)."""

    def __init__(self, config: ProgressConfig | None = None) -> None:
        self.config = config if config is not None else ProgressConfig()
        self._anchor: NDArray[np.float64] | None = None
        self._t0 = 0.0

    def reset(self, pose: NDArray[np.float64], t: float) -> None:
        """Take ``pose`` (x, y, yaw; m, rad) at time ``t`` (s) as the new check point."""
        self._anchor = np.asarray(pose[:2], dtype=float).copy()
        self._t0 = float(t)

    def check(self, pose: NDArray[np.float64], t: float) -> bool:
        """True while the robot progresses; False once it has been stuck for the whole allowance."""
        if self._anchor is None:
            self.reset(pose, t)
            return True
        if float(np.hypot(*(np.asarray(pose[:2]) - self._anchor))) >= self.config.required_movement_m:
            self.reset(pose, t)
            return True
        return (t - self._t0) <= self.config.time_allowance_s

    def stalled_for(self, t: float) -> float:
        """Seconds since the last check point (s)."""
        return float(t - self._t0) if self._anchor is not None else 0.0


@dataclass(frozen=True)
class RecoveryConfig:
    """Recovery parameters (SI units), Nav2's defaults where it has one.

    Attributes:
        clear_keep_radius_m: ``clear`` keeps the obstacle layer within this of the robot (m).
        clear_keep_logodds: the first ``clear`` of a streak also keeps cells whose log-odds has
            reached this (confirmed over several frames: a real object seen from near, not a
            passing misread); a later ``clear`` in the same streak forgets them too (inf: every
            ``clear`` forgets all beyond ``clear_keep_radius_m``; None: the sensor's
            ``Perception.clear_keep_logodds``, set by the episode runner, and inf without one).
        spin_rad: ``spin`` turns by this (rad); a full turn, since the camera sees ~80°.
        spin_rate_rps: turn rate (rad/s).
        backup_m: ``backup`` distance (m), issue 10's 0.3 m.
        backup_speed_mps: ``backup`` speed (m/s).
        wait_s: ``wait`` duration (s).
        max_retries: recoveries allowed without progress in between (Nav2's ``number_of_retries``: 6).
        reset_after_m: progress (m) after which the retry count starts again.
        time_limit_s: a behaviour that has not finished after this is ended (s).
        unpad_m: when the costmap has no route to the goal while its thin-obstacle padding is on,
            the padding (a guess of bases the sensor cannot see) is suspended until the robot has
            driven this far (m) from where that happened; 0: never.
    """

    clear_keep_radius_m: float = 1.0
    clear_keep_logodds: float | None = None
    spin_rad: float = 2.0 * math.pi
    spin_rate_rps: float = 1.0
    backup_m: float = 0.3
    backup_speed_mps: float = 0.1
    wait_s: float = 3.0
    max_retries: int = 8
    reset_after_m: float = 2.0
    time_limit_s: float = 12.0
    unpad_m: float = 2.0

    def __post_init__(self) -> None:
        if self.clear_keep_logodds is not None and math.isnan(self.clear_keep_logodds):
            raise NavigationInputError(
                "must be a number or inf, got nan", field="recovery.clear_keep_logodds"
            )
        if not (math.isfinite(self.unpad_m) and self.unpad_m >= 0):
            raise NavigationInputError(
                f"must be a finite number >= 0, got {self.unpad_m!r}", field="recovery.unpad_m"
            )


class Behavior(abc.ABC):
    """Base of the timed recovery behaviours."""

    name = "behavior"

    def __init__(self, config: RecoveryConfig) -> None:
        self.config = config
        self._t0 = 0.0
        self._pose0 = np.zeros(3)

    def start(self, pose: NDArray[np.float64], t: float) -> None:
        self._t0 = float(t)
        self._pose0 = np.asarray(pose, dtype=float).copy()

    def timed_out(self, t: float) -> bool:
        return t - self._t0 > self.config.time_limit_s

    @abc.abstractmethod
    def command(self, pose: NDArray[np.float64], t: float) -> tuple[float, float] | None:
        """(v, ω) in m/s and rad/s for the believed ``pose`` at time ``t`` (s); None once finished."""


class Spin(Behavior):
    """Turn in place by ``spin_rad`` (counter-clockwise), tracking the yaw actually turned."""

    name = "spin"

    def start(self, pose: NDArray[np.float64], t: float) -> None:
        super().start(pose, t)
        self._turned = 0.0
        self._last_yaw = float(pose[2])

    def command(self, pose: NDArray[np.float64], t: float) -> tuple[float, float] | None:
        self._turned += abs(float(wrap_angle(float(pose[2]) - self._last_yaw)))
        self._last_yaw = float(pose[2])
        if self._turned >= self.config.spin_rad - 1e-3 or self.timed_out(t):
            return None
        return 0.0, self.config.spin_rate_rps


class BackUp(Behavior):
    """Drive straight back ``backup_m``; the stack checks the space behind before starting it."""

    name = "backup"

    def command(self, pose: NDArray[np.float64], t: float) -> tuple[float, float] | None:
        moved = float(np.hypot(*(np.asarray(pose[:2]) - self._pose0[:2])))
        if moved >= self.config.backup_m or self.timed_out(t):
            return None
        return -self.config.backup_speed_mps, 0.0


class Wait(Behavior):
    """Stand still for ``wait_s``."""

    name = "wait"

    def command(self, pose: NDArray[np.float64], t: float) -> tuple[float, float] | None:
        if t - self._t0 >= self.config.wait_s:
            return None
        return 0.0, 0.0


class RecoverySequence:
    """Which recovery comes next, and whether the retries are used up (see the module docstring)."""

    def __init__(self, config: RecoveryConfig | None = None) -> None:
        self.config = config if config is not None else RecoveryConfig()
        self.retries = 0
        self.total = 0
        self._next = 0
        self._progress_anchor: NDArray[np.float64] | None = None

    @property
    def exhausted(self) -> bool:
        return self.retries >= self.config.max_retries

    @property
    def passes(self) -> int:
        """Whole passes through the sequence before the step last returned, in this streak (0 for
        the first ``clear`` since the retry count was last reset)."""
        return max(self._next - 1, 0) // len(RECOVERY_ORDER)

    def next_step(self) -> str:
        """The name of the next recovery (``clear``, ``spin``, ``backup``, ``wait``), counting a retry."""
        name = RECOVERY_ORDER[self._next % len(RECOVERY_ORDER)]
        self._next += 1
        self.retries += 1
        self.total += 1
        return name

    def note_pose(self, pose: NDArray[np.float64]) -> None:
        """Progress since the last recovery resets the retry count (a new obstacle, a new budget)."""
        xy = np.asarray(pose[:2], dtype=float)
        if self._progress_anchor is None or self.retries == 0:
            self._progress_anchor = xy.copy()
            return
        if float(np.hypot(*(xy - self._progress_anchor))) >= self.config.reset_after_m:
            self.retries = 0
            self._next = 0
            self._progress_anchor = xy.copy()

    def make(self, name: str) -> Behavior | None:
        """The behaviour object of a timed recovery (``clear`` is instantaneous: None)."""
        return {"spin": Spin, "backup": BackUp, "wait": Wait}.get(name, lambda c: None)(self.config)
