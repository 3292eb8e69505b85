"""Fault models for the closed loop (issue 12 item 1): a realistic robot instead of an ideal one.

A :class:`FaultSpec` says which faults to inject and how hard; a :class:`FaultInjector` applies them,
deterministically per seed, to what the episode runner passes through it:

- ``camera(rgb, t, v, w)``: dropped frames (``None``), black and over-exposed frames, motion blur
  (a line kernel whose length is fixed or scales with the commanded speeds), JPEG artefacts;
- ``scan(ranges, t)``: NaN, +inf and dropped beams, alone or in bursts of adjacent beams;
- ``odometry_pose(true_pose, t)``: dead reckoning from the true motion increments with a random walk
  in the distance travelled, optional per-episode biases, and a periodic localisation correction;
- ``delay(item, t)``: perception latency, a FIFO keyed by time that hands out the newest item at
  least ``latency`` old (push ``(observation, believed_pose)`` to plan on an old frame with the pose
  believed when it was taken);
- ``command(v, w, t)``: Gaussian command noise and wheel slip (the executed motion is a random
  fraction of the commanded one for a while).

Every injected fault is logged as a :class:`FaultEvent` ``(t, kind, count)`` for the run's report.

Units are SI (m, s, rad, m/s, rad/s) in the dataclasses; the YAML files give angles in degrees where
the key says ``_deg``. Poses are ``(x, y, yaw)`` in the world (``map``) frame, REP 103. Nothing here
imports the simulator: the module is pure numpy + OpenCV.

Random streams: each fault family draws from its own generator (spawned from the seed), and draws the
same numbers whatever its probabilities, so two specs differing in one family see the same faults in
the others, and a stronger probability hits a superset of the frames a weaker one hits.

A spec file (all sections and keys optional; defaults are no fault)::

    description: free text
    camera:   {drop_prob, black_prob, overexposed_prob, overexposure_gain, blur_prob, blur_px,
               blur_px_per_rad_s, blur_px_per_m_s, blur_max_px, jpeg_prob, jpeg_quality}
    lidar:    {nan_prob, inf_prob, drop_prob, drop_value, burst_prob, burst_min_beams,
               burst_max_beams, burst_kind}
    odometry: {translation_std_m_per_sqrt_m, heading_std_deg_per_sqrt_m, heading_std_deg_per_turn,
               scale_bias_std, heading_bias_std_deg_per_m, correction_period_s,
               correction_residual_m, correction_residual_deg}
    latency:  {latency_s, jitter_s}
    command:  {v_noise_std_mps, w_noise_std_rps, v_noise_frac, w_noise_frac, slip_rate_hz,
               slip_duration_s, slip_fraction_min, slip_fraction_max}
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from floorline.errors import InputError

T = TypeVar("T")

#: Two times closer than this (s) count as equal: frames stamped k/30 s must be "at least 0.1 s old"
#: 3 frames later despite rounding.
TIME_EPS_S = 1e-9

# ----------------------------------------------------------------------------------------------
# value checks (shared by the YAML loader, which names the file and key, and by __post_init__)
# ----------------------------------------------------------------------------------------------
Check = Callable[[object], "str | None"]


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _finite(v: object) -> str | None:
    if not _is_number(v):
        return f"expected a number, got {v!r}"
    if not math.isfinite(float(v)):  # type: ignore[arg-type]
        return f"must be finite, got {v!r}"
    return None


def _nonneg(v: object) -> str | None:
    err = _finite(v)
    if err is None and float(v) < 0:  # type: ignore[arg-type]
        return f"must be ≥ 0, got {v!r}"
    return err


def _prob(v: object) -> str | None:
    err = _finite(v)
    if err is None and not 0.0 <= float(v) <= 1.0:  # type: ignore[arg-type]
        return f"a probability must lie in [0, 1], got {v!r}"
    return err


def _at_least_one(v: object) -> str | None:
    err = _finite(v)
    if err is None and float(v) < 1.0:  # type: ignore[arg-type]
        return f"must be ≥ 1, got {v!r}"
    return err


def _int_in(lo: int, hi: int) -> Check:
    def check(v: object) -> str | None:
        if not isinstance(v, int) or isinstance(v, bool):
            return f"expected an integer, got {v!r}"
        if not lo <= v <= hi:
            return f"must lie in [{lo}, {hi}], got {v!r}"
        return None

    return check


def _one_of(*options: str) -> Check:
    def check(v: object) -> str | None:
        if v not in options:
            return f"expected one of {', '.join(options)}, got {v!r}"
        return None

    return check


def _f(default: Any, check: Check, *, yaml_key: str | None = None, scale: float = 1.0) -> Any:
    """A dataclass field with its check, and its YAML key and unit scale (SI value = YAML value × scale)."""
    return field(default=default, metadata={"check": check, "yaml": yaml_key, "scale": scale})


def _yaml_key(f: Any) -> str:
    return f.metadata.get("yaml") or f.name


_DEG = math.pi / 180.0


class _Section:
    """Shared behaviour of the spec sections: validation on construction, YAML (de)serialisation."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        values = {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]
        problems = _problems(type(self), values, yaml_names=False)
        if problems:
            key, msg = problems[0]
            raise InputError(msg, path="<faults>", field=f"{self.SECTION}.{key}")

    @classmethod
    def _cross(cls, values: Mapping[str, Any]) -> list[tuple[str, str]]:
        """Checks between fields (field name, message); values are those of well-typed fields."""
        return []

    def to_dict(self) -> dict[str, Any]:
        """The section as in a spec file (YAML keys and units)."""
        out: dict[str, Any] = {}
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            scale = f.metadata.get("scale", 1.0)
            out[_yaml_key(f)] = v / scale if scale != 1.0 else v
        return out


def _problems(cls: type, values: Mapping[str, Any], *, yaml_names: bool) -> list[tuple[str, str]]:
    """(key, message) for every bad value, then cross-field problems once every value is well typed."""
    out = []
    by_name = {f.name: f for f in fields(cls)}
    for f in by_name.values():
        if f.name in values:
            err = f.metadata["check"](values[f.name])
            if err is not None:
                out.append((_yaml_key(f) if yaml_names else f.name, err))
    if not out:
        merged = {f.name: values.get(f.name, getattr(cls, f.name, f.default)) for f in by_name.values()}
        for name, msg in cls._cross(merged):  # type: ignore[attr-defined]
            out.append((_yaml_key(by_name[name]) if yaml_names else name, msg))
    return out


# ----------------------------------------------------------------------------------------------
# the spec
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CameraFaults(_Section):
    """Faults of the camera image, drawn independently per frame.

    Attributes:
        drop_prob: probability that a frame never arrives (``camera`` returns ``None``).
        black_prob: probability of an all-black frame (a lens cap, an exposure failure).
        overexposed_prob: probability of an over-exposed frame (a lamp, the sun through a window).
        overexposure_gain: intensity gain of an over-exposed frame (≥ 1), clipped at 255.
        blur_prob: probability that motion blur is applied to a frame (when its length is ≥ 1 px).
        blur_px: fixed blur length (px, horizontal), applied even when the robot stands still.
        blur_px_per_rad_s: blur length per rad/s of commanded yaw rate (px·s/rad), horizontal:
            ``fx · exposure``, e.g. 381 px × 20 ms ≈ 7.6 px per rad/s.
        blur_px_per_m_s: blur length per m/s of commanded speed (px·s/m), vertical (the floor's image
            flow below the horizon runs downwards when driving forward).
        blur_max_px: cap on the blur length (px).
        jpeg_prob: probability that a frame goes through JPEG compression.
        jpeg_quality: JPEG quality (1–100; OpenCV's ``IMWRITE_JPEG_QUALITY``).
    """

    SECTION: ClassVar[str] = "camera"
    drop_prob: float = _f(0.0, _prob)
    black_prob: float = _f(0.0, _prob)
    overexposed_prob: float = _f(0.0, _prob)
    overexposure_gain: float = _f(4.0, _at_least_one)
    blur_prob: float = _f(1.0, _prob)
    blur_px: float = _f(0.0, _nonneg)
    blur_px_per_rad_s: float = _f(0.0, _nonneg)
    blur_px_per_m_s: float = _f(0.0, _nonneg)
    blur_max_px: float = _f(40.0, _at_least_one)
    jpeg_prob: float = _f(0.0, _prob)
    jpeg_quality: int = _f(30, _int_in(1, 100))

    @property
    def blur_active(self) -> bool:
        return self.blur_prob > 0 and (
            self.blur_px > 0 or self.blur_px_per_rad_s > 0 or self.blur_px_per_m_s > 0
        )

    @property
    def active(self) -> bool:
        """Whether any camera fault can happen."""
        return (
            self.drop_prob > 0
            or self.black_prob > 0
            or (self.overexposed_prob > 0 and self.overexposure_gain > 1)
            or self.blur_active
            or self.jpeg_prob > 0
        )


@dataclass(frozen=True)
class LidarFaults(_Section):
    """Faults of the 2D lidar scan (ranges in ``LidarMount.angles()`` order).

    Each beam independently becomes NaN (an erroneous reading, REP 117), +inf (a spurious "no
    return") or dropped (it reads ``drop_value``; 0 is what many drivers report for an invalid
    point, below ``range_min`` so a REP 117 consumer must discard it), with the given probabilities
    (exclusive, so they must sum to ≤ 1). On top, with ``burst_prob`` per scan, a run of
    ``burst_min_beams``–``burst_max_beams`` adjacent beams becomes ``burst_kind`` (dirt on the window,
    a reflective surface, a lost packet).
    """

    SECTION: ClassVar[str] = "lidar"
    nan_prob: float = _f(0.0, _prob)
    inf_prob: float = _f(0.0, _prob)
    drop_prob: float = _f(0.0, _prob)
    drop_value: float = _f(0.0, _nonneg)
    burst_prob: float = _f(0.0, _prob)
    burst_min_beams: int = _f(5, _int_in(1, 1_000_000))
    burst_max_beams: int = _f(30, _int_in(1, 1_000_000))
    burst_kind: str = _f("drop", _one_of("nan", "inf", "drop"))

    @classmethod
    def _cross(cls, values: Mapping[str, Any]) -> list[tuple[str, str]]:
        out = []
        total = values["nan_prob"] + values["inf_prob"] + values["drop_prob"]
        if total > 1.0 + 1e-12:
            out.append(("drop_prob", f"nan_prob + inf_prob + drop_prob must be ≤ 1, got {total:g}"))
        if values["burst_min_beams"] > values["burst_max_beams"]:
            out.append(("burst_max_beams", "must be ≥ burst_min_beams"))
        return out

    @property
    def active(self) -> bool:
        return self.nan_prob > 0 or self.inf_prob > 0 or self.drop_prob > 0 or self.burst_prob > 0


@dataclass(frozen=True)
class OdometryFaults(_Section):
    """Odometry drift: the believed pose is dead-reckoned from the true motion increments, with noise.

    Per increment of ``ds`` metres travelled and ``dθ`` turned (in the robot frame at its start):

    - translation: ``dx·(1+ε) + σ_t·√ds·n₁`` forward and ``dy·(1+ε) + σ_t·√ds·n₂`` sideways;
    - heading: ``dθ + κ·ds + √(σ_h²·ds + σ_r²·|dθ|)·n₃``;

    with ``n`` standard normal. The noise terms are a random walk in the distance travelled: the
    variance grows in proportion to it, whatever the step size, and a robot standing still does not
    drift. After a straight run of ``D`` m: along-track σ² = σ_t²·D + (σ_ε·D)², cross-track
    σ² = σ_t²·D + σ_h²·D³/3 + σ_κ²·D⁴/4 (small angles). ``ε ~ N(0, scale_bias_std²)`` and
    ``κ ~ N(0, heading_bias_std²)`` are drawn once per injector (a wheel radius off, a wheelbase off)
    and give errors in proportion to the distance itself.

    Every ``correction_period_s`` the pose is reset to the truth plus Gaussian residual
    (``correction_residual_m`` per axis, ``correction_residual_rad``): a localisation fix (AMCL, a
    marker), which bounds the error.

    Attributes:
        translation_std_m_per_sqrt_m: σ_t (m/√m); 0.015 gives 1.5 cm after 1 m, 4.7 cm after 10 m.
        heading_std_rad_per_sqrt_m: σ_h (rad/√m); YAML ``heading_std_deg_per_sqrt_m`` (°/√m).
        heading_std_rad_per_sqrt_rad: σ_r, heading noise when turning (rad/√rad); YAML
            ``heading_std_deg_per_turn``: σ in degrees after one full turn in place.
        scale_bias_std: σ_ε, the 1-σ odometry scale error (fraction of the distance).
        heading_bias_std_rad_per_m: σ_κ (rad/m); YAML ``heading_bias_std_deg_per_m``.
        correction_period_s: time between localisation corrections (s); 0 = never.
        correction_residual_m: 1-σ position error per axis just after a correction (m).
        correction_residual_rad: 1-σ heading error just after a correction (rad); YAML ``_deg``.
    """

    SECTION: ClassVar[str] = "odometry"
    translation_std_m_per_sqrt_m: float = _f(0.0, _nonneg)
    heading_std_rad_per_sqrt_m: float = _f(0.0, _nonneg, yaml_key="heading_std_deg_per_sqrt_m", scale=_DEG)
    heading_std_rad_per_sqrt_rad: float = _f(
        0.0, _nonneg, yaml_key="heading_std_deg_per_turn", scale=_DEG / math.sqrt(2 * math.pi)
    )
    scale_bias_std: float = _f(0.0, _nonneg)
    heading_bias_std_rad_per_m: float = _f(0.0, _nonneg, yaml_key="heading_bias_std_deg_per_m", scale=_DEG)
    correction_period_s: float = _f(0.0, _nonneg)
    correction_residual_m: float = _f(0.0, _nonneg)
    correction_residual_rad: float = _f(0.0, _nonneg, yaml_key="correction_residual_deg", scale=_DEG)

    @property
    def drift_active(self) -> bool:
        return (
            self.translation_std_m_per_sqrt_m > 0
            or self.heading_std_rad_per_sqrt_m > 0
            or self.heading_std_rad_per_sqrt_rad > 0
            or self.scale_bias_std > 0
            or self.heading_bias_std_rad_per_m > 0
        )

    @property
    def active(self) -> bool:
        # A correction with a residual but no drift still perturbs the pose.
        return self.drift_active or (
            self.correction_period_s > 0
            and (self.correction_residual_m > 0 or self.correction_residual_rad > 0)
        )


@dataclass(frozen=True)
class LatencyFaults(_Section):
    """Perception latency: an item pushed at ``t`` is handed out from ``t + latency_s + U(0, jitter_s)``.

    Items come out in the order they went in (a later frame is never ready before an earlier one).
    ``latency_s = 0.1, jitter_s = 0.1`` is "a plan built on a frame 100–200 ms old".
    """

    SECTION: ClassVar[str] = "latency"
    latency_s: float = _f(0.0, _nonneg)
    jitter_s: float = _f(0.0, _nonneg)

    @property
    def active(self) -> bool:
        return self.latency_s > 0 or self.jitter_s > 0


@dataclass(frozen=True)
class CommandFaults(_Section):
    """Actuation: Gaussian noise on the commanded (v, ω), and wheel slip.

    ``v_exec = f · (v + σ_v·n₁)`` with ``σ_v = √(v_noise_std_mps² + (v_noise_frac·|v|)²)``, the same
    for ω. ``f = 1`` normally; slips start as a Poisson process of rate ``slip_rate_hz``, last
    ``slip_duration_s`` and during one ``f ~ U(slip_fraction_min, slip_fraction_max)`` (one draw per
    slip, applied to v and ω alike: the wheels spin, the robot moves less than commanded).
    """

    SECTION: ClassVar[str] = "command"
    v_noise_std_mps: float = _f(0.0, _nonneg)
    w_noise_std_rps: float = _f(0.0, _nonneg)
    v_noise_frac: float = _f(0.0, _nonneg)
    w_noise_frac: float = _f(0.0, _nonneg)
    slip_rate_hz: float = _f(0.0, _nonneg)
    slip_duration_s: float = _f(0.5, _nonneg)
    slip_fraction_min: float = _f(0.3, _prob)
    slip_fraction_max: float = _f(0.8, _prob)

    @classmethod
    def _cross(cls, values: Mapping[str, Any]) -> list[tuple[str, str]]:
        out = []
        if values["slip_fraction_min"] > values["slip_fraction_max"]:
            out.append(("slip_fraction_max", "must be ≥ slip_fraction_min"))
        if values["slip_rate_hz"] > 0 and values["slip_duration_s"] <= 0:
            out.append(("slip_duration_s", "must be > 0 when slip_rate_hz > 0"))
        return out

    @property
    def noise_active(self) -> bool:
        return (
            self.v_noise_std_mps > 0
            or self.w_noise_std_rps > 0
            or self.v_noise_frac > 0
            or self.w_noise_frac > 0
        )

    @property
    def active(self) -> bool:
        return self.noise_active or (self.slip_rate_hz > 0 and self.slip_fraction_min < 1.0)


_SECTIONS: dict[str, type[_Section]] = {
    "camera": CameraFaults,
    "lidar": LidarFaults,
    "odometry": OdometryFaults,
    "latency": LatencyFaults,
    "command": CommandFaults,
}


@dataclass(frozen=True)
class FaultSpec:
    """Which faults to inject (see the section classes); the default is no fault at all.

    Attributes:
        name: the preset's name or the spec file's path (for the report).
        description: free text from the spec file.
    """

    camera: CameraFaults = field(default_factory=CameraFaults)
    lidar: LidarFaults = field(default_factory=LidarFaults)
    odometry: OdometryFaults = field(default_factory=OdometryFaults)
    latency: LatencyFaults = field(default_factory=LatencyFaults)
    command: CommandFaults = field(default_factory=CommandFaults)
    name: str = "none"
    description: str = ""

    @property
    def active(self) -> bool:
        """Whether any fault can happen (``False`` for the ``none`` preset)."""
        return any(getattr(self, s).active for s in _SECTIONS)

    def to_dict(self) -> dict[str, Any]:
        """The spec as in a spec file (YAML keys and units), for the run's report or to save."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for s in _SECTIONS:
            out[s] = getattr(self, s).to_dict()
        return out

    @classmethod
    def from_dict(cls, data: object, source: str | Path = "<faults>", name: str | None = None) -> FaultSpec:
        """Build from a parsed spec file; unknown keys and bad values raise InputError naming the key."""
        if data is None:
            raise InputError("empty fault spec; use the preset 'none' for no faults", path=source)
        if not isinstance(data, dict):
            raise InputError(
                f"expected a mapping of sections ({', '.join(_SECTIONS)}), got {type(data).__name__}",
                path=source,
            )
        allowed = {*_SECTIONS, "name", "description"}
        for key in data:
            if key not in allowed:
                raise InputError(
                    f"unknown key; expected one of {', '.join(sorted(allowed))}", path=source, field=str(key)
                )
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise InputError(f"expected text, got {data[key]!r}", path=source, field=key)
        kwargs: dict[str, Any] = {}
        for sname, scls in _SECTIONS.items():
            if sname not in data:
                continue
            sec = data[sname]
            if not isinstance(sec, dict) or not sec:
                raise InputError(
                    f"must be a non-empty mapping of fault settings, got {sec!r}", path=source, field=sname
                )
            by_yaml = {_yaml_key(f): f for f in fields(scls)}  # type: ignore[arg-type]
            for key in sec:
                if key not in by_yaml:
                    raise InputError(
                        f"unknown key; expected one of {', '.join(by_yaml)}",
                        path=source,
                        field=f"{sname}.{key}",
                    )
            raw = {by_yaml[k].name: v for k, v in sec.items()}
            problems = _problems(scls, raw, yaml_names=True)
            if problems:
                key, msg = problems[0]
                raise InputError(msg, path=source, field=f"{sname}.{key}")
            si = {}
            for n, v in raw.items():
                f_n = next(f for f in fields(scls) if f.name == n)  # type: ignore[arg-type]
                scale = f_n.metadata["scale"]
                si[n] = v * scale if scale != 1.0 else v
            kwargs[sname] = scls(**si)
        spec_name = data.get("name", name if name is not None else str(source))
        return cls(**kwargs, name=spec_name, description=data.get("description", ""))


# ----------------------------------------------------------------------------------------------
# loading
# ----------------------------------------------------------------------------------------------
def _presets_dir() -> Any:
    return resources.files("floorline").joinpath("assets", "faults")


def preset_names() -> list[str]:
    """The names of the fault presets shipped with floorline (``none``, ``camera``, ..., ``all``)."""
    return sorted(p.name[: -len(".yaml")] for p in _presets_dir().iterdir() if p.name.endswith(".yaml"))


def _parse_yaml(text: str, source: str | Path) -> object:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        # One line: PyYAML's message spans several with a context excerpt.
        msg = " ".join(str(exc).split()) or "syntax error"
        raise InputError(f"not valid YAML ({msg})", path=source) from exc


def load_fault_spec(spec: str | Path) -> FaultSpec:
    """A preset by name (see :func:`preset_names`) or a spec YAML file by path.

    A bare word that names a preset is the preset, even if a file of that name exists in the working
    directory (write ``./camera`` for the file). Bad input raises :class:`InputError` naming the file
    and the key.
    """
    s = str(spec)
    names = preset_names()
    if s in names:
        res = _presets_dir().joinpath(f"{s}.yaml")
        return FaultSpec.from_dict(
            _parse_yaml(res.read_text(encoding="utf-8"), f"preset {s}"), f"preset {s}", name=s
        )
    if not s.strip():
        raise InputError(
            f"empty fault spec; give a preset ({', '.join(names)}) or a YAML file", field="faults"
        )
    path = Path(s)
    if not path.exists():
        raise InputError(f"neither a fault preset ({', '.join(names)}) nor a file", path=path)
    if path.is_dir():
        raise InputError("is a directory, expected a fault spec YAML file", path=path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", path=path) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError("not a text (UTF-8) file", path=path) from exc
    return FaultSpec.from_dict(_parse_yaml(text, path), path, name=str(path))


# ----------------------------------------------------------------------------------------------
# image operations
# ----------------------------------------------------------------------------------------------
def motion_blur_kernel(length_px: float, angle_rad: float = 0.0) -> NDArray[np.float32]:
    """A normalised line kernel: the average of the image shifted along a segment of ``length_px``.

    The segment is centred and points at ``angle_rad`` from the image x axis (towards +y, i.e.
    downwards, for positive angles). Sub-pixel shifts are bilinear, so the kernel is exact for
    non-integer lengths and any angle: its variance along the segment is ``length²/12 + 1/6``
    (uniform motion convolved with the bilinear hat).
    """
    if not math.isfinite(length_px) or length_px < 0:
        raise ValueError(f"blur length must be finite and ≥ 0, got {length_px}")
    half = length_px / 2.0
    r = math.ceil(half) + 1
    size = 2 * r + 1
    k = np.zeros((size, size), np.float64)
    # Midpoints of m equal sub-segments: the uniform shift distribution up to O(1/m²) in its variance.
    m = max(1, math.ceil(8 * length_px))
    s = (np.arange(m) + 0.5) / m * length_px - half
    x = r + s * math.cos(angle_rad)
    y = r + s * math.sin(angle_rad)
    x0 = np.floor(x).astype(int)
    y0 = np.floor(y).astype(int)
    fx = x - x0
    fy = y - y0
    np.add.at(k, (y0, x0), (1 - fx) * (1 - fy))
    np.add.at(k, (y0, x0 + 1), fx * (1 - fy))
    np.add.at(k, (y0 + 1, x0), (1 - fx) * fy)
    np.add.at(k, (y0 + 1, x0 + 1), fx * fy)
    return (k / k.sum()).astype(np.float32)


def _check_image(img: object) -> NDArray[np.uint8]:
    if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise ValueError("expected a uint8 image of shape (H, W) or (H, W, 3)")
    if img.ndim == 3 and img.shape[2] != 3:
        raise ValueError(f"expected 3 channels, got {img.shape[2]}")
    return img


def apply_motion_blur(img: NDArray[np.uint8], length_px: float, angle_rad: float = 0.0) -> NDArray[np.uint8]:
    """``img`` blurred by :func:`motion_blur_kernel` (borders reflected); same shape and dtype."""
    _check_image(img)
    if length_px < 1.0:
        return img.copy()
    # uint8 in and out: OpenCV accumulates in float and saturates, half the time of a float32 round trip.
    return cv2.filter2D(img, -1, motion_blur_kernel(length_px, angle_rad), borderType=cv2.BORDER_REFLECT_101)


def apply_jpeg(img: NDArray[np.uint8], quality: int) -> NDArray[np.uint8]:
    """``img`` (RGB or grey) encoded as JPEG at ``quality`` and decoded; same shape and dtype."""
    _check_image(img)
    colour = img.ndim == 3
    # OpenCV's encoder expects BGR (its colour transform weights the channels differently).
    src = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if colour else img
    ok, buf = cv2.imencode(".jpg", src, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("OpenCV failed to encode a JPEG")
    dec = cv2.imdecode(buf, cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
    return cv2.cvtColor(dec, cv2.COLOR_BGR2RGB) if colour else dec


def _wrap(a: float) -> float:
    """Angle in [-π, π); an angle already inside is returned bit for bit (no drift from re-wrapping)."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2 * math.pi) - math.pi


# ----------------------------------------------------------------------------------------------
# the injector
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaultEvent:
    """One injected fault: at time ``t`` (s, episode time), of ``kind``, ``count`` items (beams) hit."""

    t: float
    kind: str
    count: int = 1


#: Event kinds, for the report.
EVENT_KINDS = (
    "camera_drop",
    "camera_black",
    "camera_overexposed",
    "camera_blur",
    "camera_jpeg",
    "lidar_nan",
    "lidar_inf",
    "lidar_drop",
    "lidar_burst",
    "odometry_correction",
    "latency_skipped",
    "wheel_slip",
)


class DelayBuffer(Generic[T]):
    """A FIFO keyed by time: items come out once ready, newest ready first, each at most once.

    ``push(item, t, ready_at)`` queues an item taken at ``t``; ``pop(t)`` returns ``(stamp, item)`` of the
    newest item whose ready time is ≤ ``t`` and discards the older ready ones (their number is in
    ``skipped``), or ``None`` when nothing new is ready. Ready times are made non-decreasing, so items
    come out in the order they went in.
    """

    def __init__(self) -> None:
        self._queue: deque[tuple[float, float, T]] = deque()
        self._last_ready = -math.inf
        self.skipped = 0

    def __len__(self) -> int:
        return len(self._queue)

    def push(self, item: T, t: float, ready_at: float) -> None:
        self._last_ready = max(self._last_ready, ready_at)
        self._queue.append((self._last_ready, t, item))

    def pop(self, t: float) -> tuple[float, T] | None:
        out: tuple[float, T] | None = None
        n = 0
        while self._queue and self._queue[0][0] <= t + TIME_EPS_S:
            _, stamp, item = self._queue.popleft()
            out = (stamp, item)
            n += 1
        if n > 1:
            self.skipped += n - 1
        return out


class FaultInjector:
    """Applies a :class:`FaultSpec`, deterministically for a given ``seed`` (an integer ≥ 0).

    One injector per episode: it keeps the odometry, delay and slip state. Times ``t`` are episode
    times (s) and must not decrease from one call of a method to the next. No method modifies its
    input; with the ``none`` spec every method returns its input unchanged (the same array for
    ``camera`` and ``scan``, an equal copy for ``odometry_pose``).

    Attributes:
        events: the injected faults, in order (see :data:`EVENT_KINDS`).
        scale_bias: this injector's odometry scale error ε (fraction).
        heading_bias: this injector's heading bias κ (rad/m).
    """

    def __init__(self, spec: FaultSpec, seed: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise InputError(f"must be an integer ≥ 0, got {seed!r}", field="seed")
        self.spec = spec
        self.seed = int(seed)
        # One stream per fault family, so enabling one family does not change the draws of another.
        streams = np.random.SeedSequence(self.seed).spawn(5)
        self._rng_camera, self._rng_lidar, self._rng_odo, self._rng_delay, self._rng_cmd = (
            np.random.default_rng(s) for s in streams
        )
        self.events: list[FaultEvent] = []
        o = spec.odometry
        bias = self._rng_odo.standard_normal(2)
        self.scale_bias = float(o.scale_bias_std * bias[0])
        self.heading_bias = float(o.heading_bias_std_rad_per_m * bias[1])
        self._odo_prev: NDArray[np.float64] | None = None
        self._believed = np.zeros(3)
        self._odo_t = -math.inf
        self._next_correction = math.inf
        self._buffers: dict[str, DelayBuffer[Any]] = {}
        self._delay_t: dict[str, float] = {}
        self._cmd_t: float | None = None
        self._slip_until = -math.inf
        self._slip_fraction = 1.0
        self._camera_t = -math.inf
        self._scan_t = -math.inf

    # -- bookkeeping -----------------------------------------------------------------------------
    def _log(self, t: float, kind: str, count: int = 1) -> None:
        self.events.append(FaultEvent(float(t), kind, int(count)))

    @staticmethod
    def _advance(last: float, t: float, what: str) -> float:
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"{what}: time must be finite, got {t}")
        if t < last - TIME_EPS_S:
            raise ValueError(f"{what}: time went backwards ({t} s after {last} s)")
        return t

    def event_counts(self) -> dict[str, int]:
        """Injected faults per kind, every kind listed (beams for the lidar kinds, bursts included)."""
        c: Counter[str] = Counter()
        for e in self.events:
            c[e.kind] += e.count
        return {k: c.get(k, 0) for k in EVENT_KINDS}

    # -- camera ----------------------------------------------------------------------------------
    def camera(
        self, rgb: NDArray[np.uint8], t: float, v: float = 0.0, w: float = 0.0
    ) -> NDArray[np.uint8] | None:
        """The frame as the robot receives it, or ``None`` if it was dropped.

        Args:
            rgb: the rendered frame, uint8 (H, W, 3) RGB (or (H, W) grey).
            t: the frame's time (s).
            v, w: the commanded speed (m/s) and yaw rate (rad/s) while it was exposed (motion blur).

        Order: drop; black or else over-exposed; blur; JPEG. Shape and dtype are kept.
        """
        self._camera_t = self._advance(self._camera_t, t, "camera")
        c = self.spec.camera
        if not c.active:
            return rgb
        _check_image(rgb)
        u = self._rng_camera.random(5)  # always five draws: common random numbers across specs
        if u[0] < c.drop_prob:
            self._log(t, "camera_drop")
            return None
        out = rgb
        if u[1] < c.black_prob:
            out = np.zeros_like(rgb)
            self._log(t, "camera_black")
        elif u[2] < c.overexposed_prob and c.overexposure_gain > 1:
            out = np.clip(rgb.astype(np.float32) * c.overexposure_gain, 0, 255).astype(np.uint8)
            self._log(t, "camera_overexposed")
        if c.blur_active and u[3] < c.blur_prob:
            length, angle = self.blur_length(v, w)
            if length >= 1.0:
                out = apply_motion_blur(out, length, angle)
                self._log(t, "camera_blur")
        if u[4] < c.jpeg_prob:
            out = apply_jpeg(out, c.jpeg_quality)
            self._log(t, "camera_jpeg")
        return out

    def blur_length(self, v: float, w: float) -> tuple[float, float]:
        """Motion blur ``(length px, angle rad from the image x axis)`` for commanded v (m/s), w (rad/s)."""
        c = self.spec.camera
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"commanded speeds must be finite, got v={v}, w={w}")
        # Turning left (w > 0) sweeps the scene to the right in the image; the fixed part has no sign.
        lh = c.blur_px + c.blur_px_per_rad_s * abs(w)
        lv = c.blur_px_per_m_s * abs(v)
        length = min(math.hypot(lh, lv), c.blur_max_px)
        angle = math.atan2(lv, lh if w >= 0 else -lh)
        return length, angle

    # -- lidar -----------------------------------------------------------------------------------
    def scan(self, ranges: NDArray[np.floating], t: float) -> NDArray[np.floating]:
        """The scan with faulty beams (a new array of the same shape and dtype; the input if none apply)."""
        self._scan_t = self._advance(self._scan_t, t, "scan")
        lf = self.spec.lidar
        if not lf.active:
            return ranges
        r = np.array(ranges, copy=True)
        if r.ndim != 1 or not np.issubdtype(r.dtype, np.floating):
            raise ValueError("expected a 1-D float array of ranges")
        n = r.size
        rng = self._rng_lidar
        u = rng.random(n)
        # Burst draws every scan too (common random numbers).
        b_u = rng.random()
        b_len = int(rng.integers(lf.burst_min_beams, lf.burst_max_beams + 1))
        b_start_u = rng.random()
        p1, p2, p3 = lf.nan_prob, lf.nan_prob + lf.inf_prob, lf.nan_prob + lf.inf_prob + lf.drop_prob
        m_nan = u < p1
        m_inf = (u >= p1) & (u < p2)
        m_drop = (u >= p2) & (u < p3)
        r[m_nan] = np.nan
        r[m_inf] = np.inf
        r[m_drop] = lf.drop_value
        for kind, m in (("lidar_nan", m_nan), ("lidar_inf", m_inf), ("lidar_drop", m_drop)):
            k = int(m.sum())
            if k:
                self._log(t, kind, k)
        if n and b_u < lf.burst_prob:
            length = min(b_len, n)
            start = int(b_start_u * (n - length + 1))
            value = {"nan": np.nan, "inf": np.inf, "drop": lf.drop_value}[lf.burst_kind]
            r[start : start + length] = value
            self._log(t, "lidar_burst", length)
        return r

    # -- odometry --------------------------------------------------------------------------------
    def odometry_pose(self, true_pose: NDArray[np.floating], t: float) -> NDArray[np.float64]:
        """The believed ``(x, y, yaw)`` (m, m, rad, world frame) given the true pose at time ``t``.

        The first call sets the believed pose to the true one (the start is known). Later calls
        dead-reckon the true increment since the previous call, with the noise of
        :class:`OdometryFaults`, and apply a localisation correction when one is due. Call it whenever
        the pose is needed (at least at the control rate: the increments are taken as straight).
        """
        self._odo_t = self._advance(self._odo_t, t, "odometry_pose")
        p = np.asarray(true_pose, dtype=np.float64).reshape(3)
        o = self.spec.odometry
        if not o.active:
            return p.copy()
        if self._odo_prev is None:
            self._odo_prev = p.copy()
            self._believed = p.copy()
            if o.correction_period_s > 0:
                self._next_correction = t + o.correction_period_s
            return self._believed.copy()
        prev = self._odo_prev
        c, s = math.cos(prev[2]), math.sin(prev[2])
        dx, dy = p[0] - prev[0], p[1] - prev[1]
        fx, fy = c * dx + s * dy, -s * dx + c * dy  # the increment in the robot frame at its start
        dth = _wrap(p[2] - prev[2])
        ds = math.hypot(fx, fy)
        n = self._rng_odo.standard_normal(3)
        st = o.translation_std_m_per_sqrt_m * math.sqrt(ds)
        sh = math.sqrt(o.heading_std_rad_per_sqrt_m**2 * ds + o.heading_std_rad_per_sqrt_rad**2 * abs(dth))
        ox = fx * (1.0 + self.scale_bias) + st * n[0]
        oy = fy * (1.0 + self.scale_bias) + st * n[1]
        oth = dth + self.heading_bias * ds + sh * n[2]
        b = self._believed
        cb, sb = math.cos(b[2]), math.sin(b[2])
        self._believed = np.array([b[0] + cb * ox - sb * oy, b[1] + sb * ox + cb * oy, _wrap(b[2] + oth)])
        self._odo_prev = p.copy()
        if t >= self._next_correction - TIME_EPS_S:
            e = self._rng_odo.standard_normal(3)
            self._believed = np.array(
                [
                    p[0] + o.correction_residual_m * e[0],
                    p[1] + o.correction_residual_m * e[1],
                    _wrap(p[2] + o.correction_residual_rad * e[2]),
                ]
            )
            self._log(t, "odometry_correction")
            while self._next_correction <= t + TIME_EPS_S:
                self._next_correction += o.correction_period_s
        return self._believed.copy()

    # -- latency ---------------------------------------------------------------------------------
    def delay_stamped(self, item: T, t: float, stream: str = "default") -> tuple[float, T] | None:
        """Push ``item`` taken at ``t``; return ``(stamp, item)`` of the newest item at least its latency
        old and not handed out before, or ``None`` (nothing new is old enough yet).

        Each ``stream`` (e.g. ``"camera"``, ``"scan"``) has its own buffer. With no latency configured
        the item just pushed comes straight back.
        """
        last = self._delay_t.get(stream, -math.inf)
        self._delay_t[stream] = t = self._advance(last, t, "delay")
        lat = self.spec.latency
        buf = self._buffers.setdefault(stream, DelayBuffer())
        latency = lat.latency_s + lat.jitter_s * float(self._rng_delay.random()) if lat.active else 0.0
        before = buf.skipped
        buf.push(item, t, t + latency)
        out = buf.pop(t)
        if buf.skipped > before:
            self._log(t, "latency_skipped", buf.skipped - before)
        return out

    def delay(self, item: T, t: float, stream: str = "default") -> T | None:
        """:meth:`delay_stamped` without the stamp."""
        out = self.delay_stamped(item, t, stream)
        return None if out is None else out[1]

    # -- actuation -------------------------------------------------------------------------------
    def command(self, v: float, w: float, t: float) -> tuple[float, float]:
        """The executed ``(v, w)`` (m/s, rad/s) for the commanded ones at time ``t`` (s).

        The caller clips the result to the robot's limits if it must.
        """
        last = self._cmd_t if self._cmd_t is not None else -math.inf
        t = self._advance(last, t, "command")
        dt = 0.0 if self._cmd_t is None else t - self._cmd_t
        self._cmd_t = t
        cm = self.spec.command
        v, w = float(v), float(w)
        if not cm.active:
            return v, w
        n = self._rng_cmd.standard_normal(2)
        u = self._rng_cmd.random(2)
        if t >= self._slip_until and cm.slip_rate_hz > 0 and u[0] < -math.expm1(-cm.slip_rate_hz * dt):
            self._slip_until = t + cm.slip_duration_s
            self._slip_fraction = cm.slip_fraction_min + (
                cm.slip_fraction_max - cm.slip_fraction_min
            ) * float(u[1])
            self._log(t, "wheel_slip")
        f = self._slip_fraction if t < self._slip_until else 1.0
        sv = math.hypot(cm.v_noise_std_mps, cm.v_noise_frac * v)
        sw = math.hypot(cm.w_noise_std_rps, cm.w_noise_frac * w)
        return f * (v + sv * float(n[0])), f * (w + sw * float(n[1]))
