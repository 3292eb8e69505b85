"""Where the fault models meet the loop: between the simulator and the stack (issue 12).

:class:`FaultHooks` wraps a :class:`~floorline.navigation.faults.FaultInjector` with the four places
the episode runner calls: the sensors (camera frames and lidar scans), the believed pose (odometry
drift with periodic localisation fixes), the observation's delay (a plan built on an old frame, with
the pose believed when it was taken) and the executed command (noise, wheel slip).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from floorline.navigation.faults import FaultInjector, FaultSpec, load_fault_spec
from floorline.perception.modes import Observation


class _FaultySensors:
    """The simulator's sensors as the faulty robot delivers them (a ``SensorSource``)."""

    def __init__(self, sim: Any, injector: FaultInjector, t: float, v: float, w: float) -> None:
        self._sim, self._inj, self._t, self._v, self._w = sim, injector, t, v, w

    def render(self, floor: bool = True) -> Any:
        frame = self._sim.render(floor=floor)
        if frame is None:
            return None
        rgb = self._inj.camera(frame.rgb, self._t, self._v, self._w)
        return None if rgb is None else replace(frame, rgb=rgb)

    def scan(self) -> NDArray[np.float32]:
        return self._inj.scan(self._sim.scan(), self._t)


class FaultHooks:
    """The runner's fault interface over one :class:`FaultInjector` (one per episode)."""

    def __init__(self, spec: FaultSpec, seed: int) -> None:
        self.spec = spec
        self.injector = FaultInjector(spec, seed=abs(int(seed)))
        self._v = 0.0
        self._w = 0.0

    @classmethod
    def load(cls, spec: str, seed: int) -> FaultHooks | None:
        """From a preset name or YAML path; None for the identity spec (``none``)."""
        fs = load_fault_spec(spec)
        return cls(fs, seed) if fs.active else None

    def wrap_sensors(self, sim: Any, t: float) -> _FaultySensors:
        return _FaultySensors(sim, self.injector, t, self._v, self._w)

    def odometry_pose(self, true_pose: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        return self.injector.odometry_pose(true_pose, t)

    def delay_observation(self, obs: Observation, t: float) -> Observation | None:
        """The newest observation at least the latency old (None: nothing old enough yet)."""
        out = self.injector.delay_stamped(obs, t, stream="observation")
        if out is None:
            return None
        stamp, old = out
        return replace(old, stamp=stamp)

    def command(self, v: float, w: float, t: float) -> tuple[float, float]:
        self._v, self._w = v, w
        return self.injector.command(v, w, t)

    def log_lines(self) -> list[str]:
        counts = {k: n for k, n in self.injector.event_counts().items() if n}
        return [f"{self.spec.name}: " + ", ".join(f"{k} {n}" for k, n in counts.items())] if counts else []
