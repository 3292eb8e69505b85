"""Perception modes: one interface from sensors to occupancy rays, the same planner behind all (DESIGN §5.6).

- ``model``: the trained network on the camera image (the product).
- ``classic``: the appearance-based floor detector (Ulrich & Nourbakhsh 2000) on the camera image.
- ``oracle``: the simulator's ground-truth floor mask through the same column scan: the ceiling of any
  camera pipeline.
- ``lidar``: the 2D lidar's returns as rays into the same occupancy map: the expensive sensor.
- ``blind``: nothing; the robot trusts the prior map alone.

Each mode turns what it sees into :class:`~floorline.perception.obstacle_points.FrameObstacles` (rays
in the map frame) so the occupancy map and planner never know which sensor fed them. The camera
modes see only the image; the simulator's ground truth is read by ``oracle`` alone.
"""

from __future__ import annotations

import abc
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from floorline.geometry.transforms import se2_apply
from floorline.labeling.ground_truth import ground_truth_mask
from floorline.perception.errors import PerceptionInputError
from floorline.perception.obstacle_points import FrameObstacles, frame_obstacles
from floorline.rig import RigConfig

if TYPE_CHECKING:
    from floorline.control.lqr import LQRConfig
    from floorline.mapping.costmap import CostmapConfig
    from floorline.navigation.behaviors import RecoveryConfig
    from floorline.planning.costmap_planner import CostmapPlannerConfig
    from floorline.planning.local_planner import LocalPlannerConfig

MODES = ("model", "classic", "oracle", "lidar", "blind")


@dataclass(frozen=True)
class Observation:
    """What one perception cycle produced.

    Attributes:
        rays: rays for the occupancy map (None: nothing seen, e.g. a dropped frame or ``blind``).
        rgb: the camera image, when the mode used one (for reports).
        mask: the drivable mask (1 drivable), when the mode made one.
        ms: wall time of the perception step (render excluded, inference and ray building included).
        note: what went wrong, if anything (dropped frame, black frame, all-inf scan).
        weights: per ray, in [0, 1], how much the occupancy map should trust it (the segmenter's
            confidence at the ray's key pixel); None: full trust.
        stamp: the time (s) the sensors were read, when the runner knows it (latency).
    """

    rays: FrameObstacles | None
    rgb: NDArray[np.uint8] | None = None
    mask: NDArray[np.uint8] | None = None
    ms: float = 0.0
    note: str | None = None
    weights: NDArray[np.float64] | None = None
    stamp: float | None = None


class SensorSource(Protocol):
    """What perception needs from the robot (the simulator satisfies it)."""

    def render(self, floor: bool = True) -> Any: ...

    def scan(self) -> NDArray[np.float32]: ...


class Perception(abc.ABC):
    """Base class: ``observe(source, pose)`` → :class:`Observation`, pose being the robot's belief."""

    name = "base"
    uses_camera = False

    #: Camera modes may place an obstacle where its junction ray is this high (m) above the floor, for
    #: objects that overhang their floor contact (``frame_obstacles``' ``overhang_height_m``). Chosen
    #: on 16 train-split worlds with ``oracle`` (benchmarks/choose_overhang_height.py): 0 reached 13/16,
    #: 0.06 m 12/16, trading one collision for four blockages by the nearer, conservative cells.
    overhang_height_m = 0.0
    #: The boundary error (mask rows) of this sensor's junctions (``frame_obstacles``'
    #: ``end_band_rows``): the occupancy grid does not clear the floor within that band before an
    #: obstacle ray's end, nor next to the frame's hits (``mapping.occupancy``, the band before a
    #: camera junction). 0: exact ends, and clearing up to the end cell. Off in every mode: on
    #: train-split worlds (benchmarks/choose_camera_costmap.py ``--sweep r12``, ``r12b``, ``r12c``) 6
    #: rows reached 14/24 against 13/24 without, and with a lone cell kept from log-odds 1.5 and
    #: thin cells counted up to 4, 18/32 against 13/32 for 6 rows alone; but on fresh seeds
    #: (10770–10793) that package and the camera's settings without it both reached 16/24 with 8
    #: collisions, and the sweep rule (then SPL) kept the settings without it.
    end_band_rows = 0.0
    #: Least speed (m/s) the controller's clearance regulation may leave (``SpeedLimits``); 0: none.
    #: The camera modes keep 0: on 24 train-split worlds ``model`` reached 13 arrivals without a floor
    #: and 14 with 0.1 m/s, with one collision more, inside the run-to-run spread (BENCHMARKS.md).
    regulated_min_speed_mps = 0.0
    #: The obstacle layer's denoise and thin-obstacle padding for this sensor (``CostmapConfig``'s
    #: fields of the same names); None keeps the base costmap's value. Nav2 configures its obstacle
    #: layers per observation source the same way.
    denoise_min_group: int | None = None
    thin_pad_m: float | None = None
    #: The pad thin cells keep while a no-route recovery has suspended the padding
    #: (``CostmapConfig.suspended_pad_m``); None keeps the base costmap's (0: no pad).
    suspended_pad_m: float | None = None
    #: Compact groups' pad and size (``CostmapConfig.compact_pad_m``, ``compact_max_m``); None keeps
    #: the base costmap's (off).
    compact_pad_m: float | None = None
    suspended_compact_pad_m: float | None = None
    compact_max_m: float | None = None
    denoise_keep_logodds: float | None = None
    thin_wall_m: float | None = None
    thin_window_m: float | None = None
    thin_max_cells: int | None = None
    thin_isolation_m: float | None = None
    #: This sensor's lethal margin (m, ``CostmapConfig.lethal_margin_m``) and the controller's stop
    #: clearance (m, robot centre to the nearest obstacle cell's centre, ``SpeedLimits``); None keeps
    #: the base value. The costmap measures clearance to cell centres, and a surface inside a 5 cm
    #: cell may lie up to res/sqrt(2) = 3.5 cm nearer than its centre.
    lethal_margin_m: float | None = None
    stop_clearance_m: float | None = None
    #: The cost-aware replanner's first-tier margin for this sensor (cells,
    #: ``CostmapPlannerConfig.route_margin_cells``); None keeps the base value (two tiers, 0.5).
    route_margin_cells: float | None = None
    #: The replanner's route check for this sensor (``CostmapPlannerConfig.check_route``); None
    #: keeps the base value (off).
    check_route: bool | None = None
    #: This sensor's top speed (m/s, ``SpeedLimits.max_speed_mps``); None keeps the controller's
    #: (0.5 m/s). A camera that maps an object only after several frames has fewer of them per
    #: metre at a higher speed. Every mode keeps None: on 32 train-split worlds ``model`` at 0.35 m/s
    #: hit 11 objects against 15 but timed out more, 16 against 17 arrivals
    #: (``benchmarks/choose_stack.py --sweep r20``, BENCHMARKS.md round 20).
    max_speed_mps: float | None = None
    #: K1 of the paper's Eq. 6 for this sensor (log-odds · m, ``OccupancyConfig.k_hit``): an obstacle
    #: end cell gains ``k_hit / dis`` per frame; None keeps the grid's (0.4).
    k_hit: float | None = None
    #: The local planner's path-QP solver for this sensor (``LocalPlannerConfig.qp_solver``: ``osqp``
    #: or ``daqp``); None keeps the planner's default (``osqp``).
    qp_solver: str | None = None
    #: The local plan's preferred buffer beyond the robot radius for this sensor (m,
    #: ``StackConfig.preferred_buffer_m``; the bounds still narrow to the lethal radius in gaps);
    #: None keeps the stack's (0.2 m). A caller's ``StackConfig.preferred_buffer_m`` wins.
    preferred_buffer_m: float | None = None
    #: This sensor's approach guard horizon (s, ``StackConfig.approach_guard_s``); None keeps the
    #: stack's (off). A caller's ``StackConfig.approach_guard_s`` wins.
    approach_guard_s: float | None = None
    #: The first clearing recovery of a streak keeps this sensor's cells at or above this log-odds
    #: (``RecoveryConfig.clear_keep_logodds``); None: it forgets every cell beyond 1 m, as Nav2's
    #: ClearCostmapExceptRegion does.
    clear_keep_logodds: float | None = None

    def __init__(self, rig: RigConfig, max_range_m: float = 5.0, column_step: int = 2,
                 overhang_height_m: float | None = None) -> None:  # fmt: skip
        self.rig = rig
        self.max_range_m = max_range_m
        self.column_step = column_step
        if overhang_height_m is not None:
            self.overhang_height_m = float(overhang_height_m)

    @abc.abstractmethod
    def observe(self, source: SensorSource, pose: NDArray[np.float64]) -> Observation:
        """One perception cycle from ``source`` with the robot believed at ``pose`` (x, y, yaw)."""

    def costmap_config(self, base: CostmapConfig) -> CostmapConfig:
        """The costmap settings this sensor needs: ``base`` with this sensor's obstacle-layer
        attributes (those that are not None)."""
        names = (
            "denoise_min_group",
            "thin_pad_m",
            "suspended_pad_m",
            "compact_pad_m",
            "suspended_compact_pad_m",
            "compact_max_m",
            "denoise_keep_logodds",
            "thin_wall_m",
            "thin_window_m",
            "thin_max_cells",
            "thin_isolation_m",
            "lethal_margin_m",
        )
        given: dict[str, Any] = {n: getattr(self, n) for n in names if getattr(self, n) is not None}
        if self.k_hit is not None:
            given["occupancy"] = replace(base.occupancy, k_hit=float(self.k_hit))
        return replace(base, **given) if given else base

    def replanner_config(self, base: CostmapPlannerConfig) -> CostmapPlannerConfig:
        """The replanner's settings with this sensor's first-tier margin and route check, where set."""
        given: dict[str, Any] = {}
        if self.route_margin_cells is not None:
            given["route_margin_cells"] = self.route_margin_cells
        if self.check_route is not None:
            given["check_route"] = bool(self.check_route)
        return replace(base, **given) if given else base

    def planner_config(self, base: LocalPlannerConfig) -> LocalPlannerConfig:
        """The local planner's settings with this sensor's path-QP solver, where set."""
        if self.qp_solver is None:
            return base
        return replace(base, qp_solver=self.qp_solver)

    def recovery_config(self, base: RecoveryConfig) -> RecoveryConfig:
        """The recovery settings with this sensor's keep level for the first clear, unless ``base``
        sets one itself."""
        if base.clear_keep_logodds is not None or self.clear_keep_logodds is None:
            return base
        return replace(base, clear_keep_logodds=float(self.clear_keep_logodds))

    def controller_config(self, base: LQRConfig) -> LQRConfig:
        """The path tracker's settings with this sensor's regulated speed floor
        (``regulated_min_speed_mps``, m/s) and, where set, its stop clearance (``stop_clearance_m``,
        m) and top speed (``max_speed_mps``, m/s) in its speed policy."""
        limits = replace(base.limits, regulated_min_speed_mps=self.regulated_min_speed_mps)
        if self.stop_clearance_m is not None:
            limits = replace(limits, stop_clearance_m=self.stop_clearance_m)
        if self.max_speed_mps is not None:
            limits = replace(limits, max_speed_mps=self.max_speed_mps)
        return replace(base, limits=limits)

    def _mask_rays(self, mask: NDArray[np.uint8], pose: NDArray[np.float64]) -> FrameObstacles:
        return frame_obstacles(
            mask, self.rig, pose, max_range_m=self.max_range_m, column_step=self.column_step,
            overhang_height_m=self.overhang_height_m, end_band_rows=self.end_band_rows,
        )  # fmt: skip


def _bad_frame(rgb: NDArray[np.uint8] | None) -> str | None:
    if rgb is None:
        return "dropped frame"
    if rgb.ndim != 3 or rgb.size == 0:
        return f"malformed frame of shape {getattr(rgb, 'shape', None)}"
    # A black (or saturated-uniform) frame carries no information: skip it instead of mapping garbage.
    if float(rgb.std()) < 1.0:
        return "black or uniform frame"
    return None


class SegmenterPerception(Perception):
    """``model`` and ``classic``: a segmenter on the camera image.

    With a segmenter that reports its confidence (``predict_with_confidence``: P(drivable) per pixel)
    and ``confidence_weighting``, each obstacle ray's occupancy increment is scaled by how sure the
    network is that the pixels above the key pixel are *not* floor:
    ``w = clip(2·mean(1 − P) − 1, 0, 1)`` over ``confidence_rows`` rows starting ``confidence_offset``
    rows above it (0 at a coin toss, 1 when certain). With a ``floor_threshold`` τ other than 0.5 a pixel
    is floor only when ``P ≥ τ``, and the weight becomes ``clip((τ − mean P) / τ, 0, 1)`` (the same
    formula at τ = 0.5). The offset skips the junction itself, where even
    a sure network passes through 0.5 over a few pixels (measured on the bundled model: 0.5–0.6 at the
    key pixel, 0.9–1.0 from 4 px above it on walls and boxes). A thin speckle, floor again a few pixels
    up, then needs many more sightings to become credible, while a confident obstacle counts nearly
    fully; free rays are not weighted (clearing stays as fast).
    """

    uses_camera = True
    #: P(drivable) at and above which a pixel is floor (0.5: the network's own argmax).
    floor_threshold = 0.5
    #: The camera's obstacle layer, chosen on 24 train-split worlds with the bundled model
    #: (benchmarks/choose_camera_costmap.py ``--sweep r9``, seeds 9900–9923): keeping a lone cell once
    #: its log-odds reaches 3.0 and padding thin cells to 0.22 m discs (the lidar's wall test and
    #: square) reached 10/24 with 12 collisions, keeping from 1.5 10/24 with 14, and round 8's plain
    #: denoise 6/24 with 18 (chair collisions 6 against 2; likely the legs the network saw, which
    #: denoise had dropped). The ``classic`` segmenter takes the same setting without a sweep.
    denoise_keep_logodds = 3.0
    thin_pad_m = 0.22
    thin_wall_m = 0.10
    thin_window_m = 0.65
    #: A pole the camera maps jitters over 3–4 cells (each frame's junction lands in another), so at the
    #: base costmap's 2 cells its base went unpadded: probed on train-split worlds, two coat stands
    #: were hit 0.39–0.40 m from a credible pole cell. Chosen on 15 train-split worlds
    #: (benchmarks/choose_stack.py ``--sweep r13`` and ``r13b``, seeds 10840–10854): 4 cells reached
    #: 7/15 against 5/14 for 2 cells (3 worlds won, 1 lost), and 9/15 against 3/15 with the rotation
    #: shim on.
    thin_max_cells = 4
    #: The lidar's isolation test (``thin_isolation_m``) stays off here: on 16 train-split worlds
    #: (benchmarks/choose_stack.py ``--sweep r18``, seeds 11604–11619) ``model`` reached 8/16 with 7
    #: collisions with it and 9/16 with 5 without (won 2, lost 3, all three to coat stands).
    thin_isolation_m = None
    #: One tier for the camera segmenters: the replanner takes a gap at the lethal radius when it is
    #: the shorter way, instead of first asking for half a cell more. The second tier was chosen with
    #: ``oracle`` (round 15); for ``model`` on 30 train-split worlds (benchmarks/choose_stack.py
    #: ``--sweep r16``, seeds 11200–11229) one tier reached 14/30 with 14 collisions, two tiers 12/30
    #: with 15 (won 3, lost 5; most of them collisions with unmapped coat stands on the changed
    #: routes), while ``lidar`` kept two tiers (27/30 against 26/30). The ``classic`` segmenter takes
    #: the same setting without a sweep.
    route_margin_cells = 0.0
    #: Least weight of an obstacle ray, in [0, 1): the weight becomes ``floor + (1 − floor)·w``. The
    #: rows above a *low* obstacle (a coat stand's or lamp's 3 cm base disc) are floor again, so ``w``
    #: alone nearly silenced it: probed on train-split worlds, the network marked a coat stand's base
    #: in 10–20 columns a frame for 3 s at weights 0.1–0.6, and its cells never became credible.
    #: Chosen on 24 train-split worlds (benchmarks/choose_camera_costmap.py ``--sweep r11``, seeds
    #: 10600–10623): floor 0.5 reached 12/24 with 12 collisions, round 10's weighting (floor 0) 9/24
    #: with 14, no weighting 11/24 with 13.
    confidence_floor = 0.5
    #: Twice the grid's K1 (Eq. 6): a pole seen for a few frames at 1.5–2 m becomes credible before
    #: it leaves the 80° view. Read on round 20's train-split collisions (five of six pole kinds had
    #: no credible cell within 0.3 m of the pole when the robot touched its base; in the one traced
    #: frame by frame the network saw the pole in 4 frames at 1.5–1.6 m, each adding
    #: 0.4/1.5 × 0.7 ≈ 0.19 of the 0.85 needed, spread over 3–4 cells). Chosen on 24 train-split
    #: worlds (benchmarks/choose_stack.py ``--sweep r21c``, seeds 11940–11963, rule written first):
    #: 13/24 with 8 collisions against 11/24 with 12 for 0.4 (won 3, lost 1: a false obstacle);
    #: padding poles to 0.28 m instead won 2 and lost 4. The ``classic`` segmenter takes the same
    #: setting without a sweep.
    k_hit = 0.8
    #: The stack's preferred buffer (0.2 m), not a wider one of the camera's own. Round 26 chose 0.3 m
    #: on 24 train-split worlds (``benchmarks/choose_stack.py --sweep r26``, seeds 12360-12383: won 5,
    #: lost 1), after a probe (``benchmarks/diagnose_pole_hits.py``) found coat-stand poles mapped in
    #: clusters too big to pad and passed about 0.4 m off while their bases reach 0.20-0.25 m. Test-split
    #: rows then read worse (won 10, lost 14 over 84 worlds; they choose nothing), so the question went
    #: to 48 fresh train-split worlds by a rule written first (``--sweep r27``, seeds 12400-12447: keep
    #: 0.3 m only if it wins at least as many as it loses with no more collisions). 0.3 m won 4 and
    #: lost 7, with 17 collisions against 16, so the camera is back on 0.2 m (BENCHMARKS.md round 27).
    preferred_buffer_m = None

    def __init__(self, rig: RigConfig, segmenter: Any, name: str, confidence_weighting: bool = True,
                 confidence_rows: int = 8, confidence_offset: int = 4,
                 floor_threshold: float | None = None, confidence_floor: float | None = None,
                 **kw: Any) -> None:  # fmt: skip
        super().__init__(rig, **kw)
        if confidence_floor is not None:
            # checked here, not only per frame: the episode runner turns a perception error into a
            # skipped frame, so a bad floor found at observe time would blind the robot quietly
            if not 0.0 <= float(confidence_floor) < 1.0:
                raise PerceptionInputError(
                    f"must lie in [0, 1), got {confidence_floor!r}", field="confidence_floor"
                )
            self.confidence_floor = float(confidence_floor)
        if floor_threshold is not None:
            if not 0.0 < float(floor_threshold) < 1.0:
                raise PerceptionInputError(
                    f"must lie in (0, 1), got {floor_threshold!r}", field="floor_threshold"
                )
            self.floor_threshold = float(floor_threshold)
            if self.floor_threshold != 0.5 and not hasattr(segmenter, "predict_with_confidence"):
                raise PerceptionInputError(
                    f"{floor_threshold!r} needs a segmenter that reports P(drivable); "
                    f"{type(segmenter).__name__} gives only its mask",
                    field="floor_threshold",
                )
        self.segmenter = segmenter
        self.name = name
        self.confidence_weighting = confidence_weighting
        self.confidence_rows = int(confidence_rows)
        self.confidence_offset = int(confidence_offset)

    def _weights(
        self, mask: NDArray[np.uint8], prob: NDArray[np.float32], rays: FrameObstacles
    ) -> NDArray[np.float64]:
        from floorline.geometry.camera import horizon_row
        from floorline.perception.obstacle_points import key_pixel_rows

        camera = self.rig.camera.model()
        h, w = mask.shape
        if (camera.width, camera.height) != (w, h):
            camera = camera.scaled(w, h)
        rows, has = key_pixel_rows(mask, horizon_row(camera, self.rig.camera.tilt_rad))
        cols = np.asarray(rays.columns, dtype=np.int64)
        r = np.asarray(rows, dtype=np.int64)[cols]
        k, o = self.confidence_rows, self.confidence_offset
        # rows r-o, ..., r-o-k+1 (the non-drivable side of the junction), clipped to the image
        idx = np.clip(r[:, None] - o - np.arange(k)[None, :], 0, h - 1)
        tau = self.floor_threshold
        weight = np.clip((tau - prob[idx, cols[:, None]].mean(axis=1)) / tau, 0.0, 1.0)
        floor = float(self.confidence_floor)
        if not 0.0 <= floor < 1.0:
            raise PerceptionInputError(f"must lie in [0, 1), got {floor!r}", field="confidence_floor")
        weight = floor + (1.0 - floor) * weight
        return np.where(np.asarray(rays.is_obstacle) & np.asarray(has)[cols], weight, 1.0)

    def observe(self, source: SensorSource, pose: NDArray[np.float64]) -> Observation:
        frame = source.render(floor=False)
        rgb = None if frame is None else frame.rgb
        bad = _bad_frame(rgb)
        if bad:
            return Observation(None, rgb=rgb, note=bad)
        t0 = time.perf_counter()
        weights = None
        thresholded = self.floor_threshold != 0.5
        if (self.confidence_weighting or thresholded) and hasattr(self.segmenter, "predict_with_confidence"):
            mask, prob = self.segmenter.predict_with_confidence(rgb)
            if thresholded:
                mask = (prob >= self.floor_threshold).astype(np.uint8)
            rays = self._mask_rays(mask, pose)
            if self.confidence_weighting:
                weights = self._weights(mask, prob, rays)
        else:
            mask = self.segmenter.predict(rgb)
            rays = self._mask_rays(mask, pose)
        return Observation(rays, rgb=rgb, mask=mask, ms=(time.perf_counter() - t0) * 1e3, weights=weights)


class OraclePerception(Perception):
    """``oracle``: the simulator's drivable-floor mask, column-wise free space, through the same column
    scan. The mask leaves out the floor beneath overhangs (``Render.floor``): a perfect segmenter of
    *drivable* floor, which is what the lidar's contact-projected weak labels teach."""

    name = "oracle"
    uses_camera = True
    #: The costmap measures clearance to cell centres, and a surface in a 5 cm cell may lie up to
    #: res/sqrt(2) = 3.5 cm nearer, so a robot creeping towards the base 0.22 m stop may touch an
    #: obstacle the map holds (round 13's probes). Stop at radius + 4 cm and keep the lethal
    #: radius 1 cm beyond, as in the base setting. Chosen on train-split worlds
    #: (benchmarks/choose_stack.py ``--sweep r13``, seeds 10840–10854, with the rotation shim: 14/15
    #: against 11/13; ``--sweep r14``, seeds 10900–10919, round 13's defaults: 20/20 against 19/20,
    #: the lost world a "controller" collision with a mapped chair). The same sweeps kept the base for
    #: ``lidar`` (two time-outs in r13) and for ``model`` (6/20 against 8/20 in r14).
    lethal_margin_m = 0.05
    stop_clearance_m = 0.24
    #: The first clear keeps confirmed cells (log-odds >= 2.5, the denoise layer's strong level):
    #: on 24 train-split worlds (seeds 12000–12023, ``benchmarks/choose_stack.py --sweep r22``, rule
    #: set beforehand) it won 1 world and lost none, for oracle and lidar alike; ``model`` lost 1
    #: and won none there, so the camera segmenters keep Nav2's clear.
    clear_keep_logodds = 2.5
    #: The replanner's route check (round 23). Two paired runs on 64 train-split worlds (seeds
    #: 12200–12263), ``lidar`` and ``oracle`` together, by a rule written before each ran: it won 1
    #: world and lost 1, collisions 9 → 9, and a tie adopts it (a correctness fix: a route handed
    #: over keeps the lethal radius along its line). ``oracle`` alone: won 0, lost 0 (BENCHMARKS.md).
    check_route = True

    def observe(self, source: SensorSource, pose: NDArray[np.float64]) -> Observation:
        frame = source.render()
        if frame is None:
            return Observation(None, note="dropped frame")
        t0 = time.perf_counter()
        mask = ground_truth_mask(frame.floor)
        rays = self._mask_rays(mask, pose)
        return Observation(rays, rgb=frame.rgb, mask=mask, ms=(time.perf_counter() - t0) * 1e3)


class LidarPerception(Perception):
    """``lidar``: each beam is a ray from the lidar; a finite return marks its end cell occupied."""

    name = "lidar"
    #: The obstacle layer's denoise and thin-obstacle padding for this sensor, chosen on train-split
    #: worlds, which have pedestal tables and coat stands (a pole on a flat base below the scan
    #: plane). benchmarks/choose_lidar_costmap.py ``--sweep r8`` (seeds 9700–9747): Nav2's denoise
    #: keeping a lone cell once its log-odds reached 1.5, thin cells padded to 0.22 m discs: 43/48
    #: with no collision, against 42/48 (1) keeping from 2.0, 37/48 (7) for the same padding
    #: without the keep (round 7 as it ran: the keep level did not reach the costmap then) and
    #: 35/48 (11) for round 5's denoise without padding. Denoise alone drops a lone pole's cell
    #: before padding can see it; hence the keep level. ``--sweep r8b`` (fresh seeds 9750–9797):
    #: not padding lone cells within 0.10 m of a static wall (sparse hits of a wall met at a grazing
    #: angle) and counting neighbours in a 0.65 m square (a chair's other legs) reached 43/48 (4
    #: collisions), against 39/48 (4) for r8's choice, 41/48 (3) with the wall test alone and 40/48
    #: (6) with a 1.0 m square.
    denoise_min_group = 2
    #: Round 29: 0.25 m, not round 8's 0.22 m. Two of the lidar's four collisions on 48 train-split
    #: worlds (12604-12651, read for this) were pedestal tables whose base discs (up to about 0.31 m)
    #: reach beyond a 0.22 m pad. ``benchmarks/choose_stack.py --sweep r29b`` on 144 fresh train-split
    #: worlds (12800-12943), rule written first (the most net wins among pads that win more than they
    #: lose with no more collisions): 0.25 m 134/144 with 7 collisions (won 8, lost 6), 0.28 m 133/144
    #: with 7 (won 10, lost 9; four of its losses fields, whose gaps a wider pad closes), 0.22 m
    #: 132/144 with 11 (7 of them pedestals).
    thin_pad_m = 0.25
    #: Round 30: while a no-route recovery has suspended the padding, thin cells keep a 0.10 m disc
    #: (round 29's test-split reading: a lamp's base touched inside such a suspension). Chosen by a
    #: rule written first (benchmarks/results/guards-r30-rule.md) on 144 fresh train-split worlds
    #: (12944-13087, ``choose_stack.py --sweep r30``): 128/144 with 10 collisions against 127/144
    #: with 13 (won 2, lost 1). The approach guard measured beside it did not qualify (0.3 s: won 2,
    #: lost 2; 1.0 s: won 2, lost 4) and stays off.
    suspended_pad_m = 0.10
    #: Round 30: every cell of a compact group (bounding box <= 0.45 m, fragments within 0.10 m
    #: linked) counts as a 0.12 m disc: a potted plant's foliage reaches beyond the pot the scan
    #: plane cuts (4 of 13 lidar collisions on r30's first 144 train worlds were plants the map
    #: held). Rule written first (benchmarks/results/compact-pad-r30-rule.md), 144 fresh train-split
    #: worlds (13088-13231, ``choose_stack.py --sweep r30b``): 0.12 m 137/144 with 1 collision (won
    #: 8, lost 5; its losses 4 time-outs and a wall contact), 0.06 m 135/144 with 7 (won 6, lost 5:
    #: more collisions, so it does not qualify), none 134/144 with 6. Compact cells stay bare while a
    #: recovery suspends the padding: keeping 0.10 m on them lost 11 of 144 further train worlds and
    #: won 2 (13232-13375, ``--sweep r30c``), so ``suspended_compact_pad_m`` keeps the base's 0.
    compact_pad_m = 0.12
    compact_max_m = 0.45
    denoise_keep_logodds = 1.5
    thin_wall_m = 0.10
    thin_window_m = 0.65
    #: Only isolated cells (at most 2 credible cells within 0.10 m, the wall test's distance) count
    #: in a pole's window, so that a big object's outline beside a pole no longer hides it (round
    #: 17's one test-split failure, diagnosed there and not chosen on: a lamp 0.3 m from a capsule).
    #: benchmarks/choose_stack.py ``--sweep r18`` on 144 train-split worlds (seeds 11400–11543):
    #: 133/144 with 9 collisions against 132/144 with 10 for the window test alone (won 4, lost 3),
    #: within the noise; kept as the sweep's best, and as a padding that contains the old one.
    thin_isolation_m = 0.10
    #: Chosen on 80 train-split worlds (benchmarks/choose_regulated_speed.py, seeds 9300–9379): no
    #: floor reached 71/80 (6 stalls out of time), 0.1 m/s 75/80 (2), Nav2's 0.25 m/s 73/80 with 6
    #: collisions against 3. (Round 5's sweep of keeping a lone cell, choose_lidar_costmap.py ``r5``,
    #: ran as plain denoise: the keep level did not reach the costmap until round 8.)
    regulated_min_speed_mps = 0.1
    #: As the oracle's (``--sweep r22``, seeds 12000–12023): won 1, lost none, collisions 2 → 1.
    clear_keep_logodds = 2.5
    #: As the oracle's (round 23): ``lidar`` alone won 1 and lost 1, collisions 6 → 6.
    check_route = True

    def __init__(self, rig: RigConfig, beam_step: int = 2, **kw: Any) -> None:
        kw.setdefault("max_range_m", rig.lidar.range_max_m)
        super().__init__(rig, **kw)
        self.beam_step = beam_step
        self._angles = rig.lidar.angles()

    def observe(self, source: SensorSource, pose: NDArray[np.float64]) -> Observation:
        t0 = time.perf_counter()
        ranges = np.asarray(source.scan(), dtype=float)
        idx = np.arange(0, len(ranges), self.beam_step)
        r = ranges[idx]
        a = self._angles[idx]
        finite = np.isfinite(r) & (r > 0)
        if not finite.any():
            note = "all-inf scan"
        else:
            note = None
        hit = finite & (r <= self.max_range_m)
        length = np.where(hit, r, self.max_range_m)
        lid = self.rig.lidar
        local = np.column_stack([lid.forward_m + length * np.cos(a), length * np.sin(a)])
        end_xy = se2_apply(pose, local)
        origin = se2_apply(pose, np.array([[lid.forward_m, 0.0]]))[0]
        rays = FrameObstacles(
            camera_xy=origin,
            end_xy=end_xy,
            is_obstacle=hit,
            dist=length,
            near_dist=np.zeros_like(length),
            columns=idx.astype(np.int64),
            max_range_m=self.max_range_m,
        )
        return Observation(rays, ms=(time.perf_counter() - t0) * 1e3, note=note)


class BlindPerception(Perception):
    """``blind``: sees nothing; the planner has only the prior map."""

    name = "blind"

    def observe(self, source: SensorSource, pose: NDArray[np.float64]) -> Observation:
        return Observation(None)


#: Whether ``model`` mode averages each frame's logits with its mirror image's
#: (``segmentation.runtime``, ``mirror``) when the caller does not say. Off: on the round 28 refresh's
#: 80 held-out train worlds it beat one pass on every column figure (meanIoU 0.9698 against 0.9685,
#: misses 3.07 % against 3.13 %, false near 4.28 % against 4.53 %), but by a rule written first it
#: did not pay in driving on 48 fresh train-split worlds (``benchmarks/choose_stack.py --sweep r29``,
#: seeds 12556-12603: 25/48 against 26/48, won 6, lost 7, collisions 18 against 15), and it costs
#: about 2.3 passes a frame (8.1 ms against 3.6 ms, idle; BENCHMARKS.md round 29). ``--mirror`` turns it on.
MODEL_MIRROR = False


def make_perception(
    mode: str, rig: RigConfig, model: str | None = None, threads: int = 2, mirror: bool | None = None
) -> Perception:
    """Build the perception of ``mode`` (one of :data:`MODES`); ``model`` is a model spec for ``model``
    mode, and ``mirror`` its mirror averaging (None: :data:`MODEL_MIRROR`)."""
    if mode == "model":
        from floorline.segmentation.runtime import load_segmenter

        use_mirror = MODEL_MIRROR if mirror is None else mirror
        seg = load_segmenter(model or "default", backend="onnx", threads=threads, mirror=use_mirror)
        return SegmenterPerception(rig, seg, name="model")
    if mode == "classic":
        from floorline.segmentation.classic import ClassicSegmenter

        return SegmenterPerception(rig, ClassicSegmenter(), name="classic")
    if mode == "oracle":
        return OraclePerception(rig)
    if mode == "lidar":
        return LidarPerception(rig)
    if mode == "blind":
        return BlindPerception(rig)
    raise PerceptionInputError(
        f"unknown perception mode {mode!r} (valid: {', '.join(MODES)})", field="--mode"
    )
