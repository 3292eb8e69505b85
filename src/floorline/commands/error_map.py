"""``floorline error-map``: the paper's 1-pixel error (Eq. 10) as a map and a curve against distance."""

from __future__ import annotations

import math
from pathlib import Path

import click

from floorline.errors import InputError


@click.command("error-map")
@click.option(
    "--height", "height_m", type=float, default=None, help="Camera height (m); the rig's, else 0.4 (paper)."
)
@click.option("--tilt-deg", type=float, default=None, help="Downward tilt (deg); the rig's, else 40 (paper).")
@click.option(
    "--rig",
    "rig_path",
    type=click.Path(path_type=Path),
    default=None,
    help="rig.yaml: intrinsics, height, tilt, offset.",
)
@click.option("--bin-m", type=float, default=0.1, show_default=True, help="Distance bin of the curve (m).")
@click.option(
    "--max-distance",
    "max_m",
    type=float,
    default=8.0,
    show_default=True,
    help="Curve up to this distance (m).",
)
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True, help="Output folder.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def error_map(height_m, tilt_deg, rig_path, bin_m, max_m, out_dir, as_json) -> None:
    """Write error_map.png, error_curve.png and error_map.json to OUT.

    Without --rig the camera is the default rig's (640×480, 80° horizontal field) at the paper's pose;
    with --rig its camera and mounting are used, and --height/--tilt-deg override them.
    """
    from floorline.bench.error_map import compute_error_map, save_curve_png, save_map_png
    from floorline.rig import RigConfig

    if rig_path is not None:
        rig = RigConfig.load(rig_path)
        h = rig.camera.height_m if height_m is None else height_m
        tilt = rig.camera.tilt_rad if tilt_deg is None else math.radians(tilt_deg)
        forward = rig.camera.forward_m
    else:
        rig = RigConfig()
        h = 0.4 if height_m is None else height_m
        tilt = math.radians(40.0) if tilt_deg is None else math.radians(tilt_deg)
        forward = 0.0
    if not (h > 0 and math.isfinite(h)):
        raise InputError(f"must be a positive height in metres, got {h}", field="--height")
    if not -math.pi / 2 < tilt < math.pi / 2:
        raise InputError(f"must lie in (-90, 90), got {math.degrees(tilt)}", field="--tilt-deg")
    if not (bin_m > 0 and max_m > 0):
        raise InputError("--bin-m and --max-distance must be positive", field="--bin-m")

    if not (math.isfinite(bin_m) and math.isfinite(max_m)):
        raise InputError("--bin-m and --max-distance must be finite", field="--bin-m")
    from floorline.io.jsonsafe import dumps
    from floorline.io.outputs import atomic_write_text, check_out_folder, writing

    check_out_folder(out_dir)
    result = compute_error_map(rig.camera.model(), h, tilt, forward, bin_m, max_m)
    with writing(out_dir):
        out_dir.mkdir(parents=True, exist_ok=True)
        save_map_png(result, out_dir / "error_map.png")
        save_curve_png(result, out_dir / "error_curve.png")
    summary = {
        "height_m": h,
        "tilt_deg": math.degrees(tilt),
        "mean_error_m_within_4m": result.mean_error_within_4m,
        "paper_claim_m_within_4m": 0.05,
        "max_floor_distance_m": float(_nanmax(result.distance)),
        "horizon_row": result.horizon_row,
        "curve": [[round(d, 4), e] for d, e in result.curve],
        "files": {"map": str(out_dir / "error_map.png"), "curve": str(out_dir / "error_curve.png")},
    }
    atomic_write_text(out_dir / "error_map.json", dumps(summary, indent=2))
    if as_json:
        click.echo(dumps(summary))
    else:
        click.echo(
            f"1-pixel error within 4 m: {100 * result.mean_error_within_4m:.2f} cm (paper: < 5 cm); "
            f"floor seen to {summary['max_floor_distance_m']:.2f} m; wrote {out_dir}",
        )


def _nanmax(a) -> float:
    import numpy as np

    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")
