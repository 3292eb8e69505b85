"""Report figures and files for a navigation run (matplotlib, headless; ``imageio`` for the animation).

Everything here reads arrays and dataclasses; nothing runs the simulator. The run folder::

    summary.json     the ``navigate`` JSON (DESIGN §7) plus events
    topview.png      prior map, true obstacles, occupancy map, reference line, driven trajectory
    frames/NNNN.png  camera frames with the drivable mask, key obstacle points and the plan drawn in
    frames/index.json
    run.gif          the annotated frames as an animation
    run.npz          trajectory, commands, plans and the final map (``floorline export-bag`` reads it)
    rig.yaml         the rig of the run
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from floorline.geometry.camera import project_world
from floorline.geometry.transforms import pose2d_to_T
from floorline.rig import RigConfig


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def annotate_frame(
    rgb: NDArray[np.uint8],
    rig: RigConfig,
    pose: NDArray[np.float64],
    mask: NDArray[np.uint8] | None = None,
    obstacle_xy: NDArray[np.float64] | None = None,
    plan_xy: NDArray[np.float64] | None = None,
) -> NDArray[np.uint8]:
    """The camera image with the drivable mask (green tint), key obstacle points (red) and the plan (yellow)."""
    img = rgb.astype(np.float32).copy()
    if mask is not None:
        m = mask == 1
        img[m] = 0.65 * img[m] + 0.35 * np.array([40, 220, 60], np.float32)
    out = np.clip(img, 0, 255).astype(np.uint8)
    cam = rig.camera.model()
    T = pose2d_to_T(pose) @ rig.camera.T_base_optical()

    def to_px(xy: NDArray[np.float64]) -> NDArray[np.int32]:
        pts = np.column_stack([xy, np.zeros(len(xy))])
        uv, ok = project_world(cam, T, pts)
        ok &= cam.in_image(uv, margin=50)
        return np.round(uv[ok]).astype(np.int32)

    if plan_xy is not None and len(plan_xy) > 1:
        px = to_px(np.asarray(plan_xy, dtype=float))
        if len(px) > 1:
            cv2.polylines(out, [px.reshape(-1, 1, 2)], False, (255, 220, 0), 3, cv2.LINE_AA)
    if obstacle_xy is not None and len(obstacle_xy):
        for u, v in to_px(np.asarray(obstacle_xy, dtype=float)):
            cv2.circle(out, (int(u), int(v)), 2, (230, 30, 30), -1, cv2.LINE_AA)
    return out


def plot_topview(
    path: str | Path,
    world: Any,
    result: Any,
    title: str = "",
) -> Path:
    """Top view: the world (walls, true obstacles), the occupancy probability, A* points, the
    reference line and the driven trajectory."""
    from floorline.worlds.topview import draw_world

    plt = _plt()
    x0, y0, x1, y1 = world.bounds()
    aspect = (y1 - y0 + 2) / max(x1 - x0 + 1, 1e-6)
    fig, ax = plt.subplots(figsize=(10, max(3.5, min(12.0, 10 * aspect + 1))))
    try:
        draw_world(world, ax)
        occ = result.occupancy
        prob = occ.probability()
        ox, oy = occ.origin
        res = occ.resolution
        h, w = prob.shape
        seen = np.abs(occ.logodds) > 1e-9
        rgba = np.zeros((h, w, 4))
        rgba[..., 0] = 0.1
        rgba[..., 1] = 0.2
        rgba[..., 2] = 0.9
        rgba[..., 3] = np.where(seen, np.clip((prob - 0.5) * 1.6, 0, 0.8), 0)
        cred = occ.credible_mask()
        rgba[cred] = (0.55, 0.0, 0.75, 0.9)
        ax.imshow(
            rgba,
            origin="lower",
            extent=(ox, ox + w * res, oy, oy + h * res),
            zorder=4,
            interpolation="nearest",
        )
        ax.plot(
            result.astar_xy[:, 0],
            result.astar_xy[:, 1],
            "s",
            ms=4,
            color="#ff7f0e",
            zorder=5,
            label="A* (1 m grid)",
        )
        ax.plot(
            result.reference_xy[:, 0],
            result.reference_xy[:, 1],
            "-",
            color="#ff7f0e",
            lw=1.2,
            zorder=5,
            label="reference line",
        )
        tr = result.trajectory
        ax.plot(tr[:, 0], tr[:, 1], "-", color="#1f77b4", lw=2, zorder=6, label="driven")
        if result.collision:
            ax.plot([tr[-1, 0]], [tr[-1, 1]], "x", ms=14, mew=3, color="red", zorder=8, label="collision")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
        ax.set_title(title, fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


def write_run_npz(
    path: str | Path, result: Any, plans: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]
) -> None:
    """Arrays of the run for ``export-bag``: trajectory (t, pose, cmd), plans (concatenated) and the map."""
    offsets = np.zeros(len(plans) + 1, dtype=np.int64)
    for k, (_, xy, _) in enumerate(plans):
        offsets[k + 1] = offsets[k] + len(xy)
    plan_xy = np.vstack([p[1] for p in plans]) if plans else np.zeros((0, 2))
    plan_yaw = np.concatenate([p[2] for p in plans]) if plans else np.zeros(0)
    ros = result.occupancy.to_ros()
    np.savez_compressed(
        path,
        traj_t=np.asarray(result.traj_t, dtype=float),
        trajectory=np.asarray(result.trajectory, dtype=float),
        cmd=np.asarray(result.commands, dtype=float).reshape(-1, 2),
        plan_t=np.asarray([p[0] for p in plans], dtype=float),
        plan_offsets=offsets,
        plan_xy=plan_xy,
        plan_yaw=plan_yaw,
        map_data=np.asarray(ros.data, dtype=np.int8),
        map_resolution=np.float64(ros.resolution),
        map_origin=np.asarray(ros.origin, dtype=float),
    )


def write_navigation_report(
    out: str | Path, world: Any, rig: RigConfig, result: Any, mode: str
) -> dict[str, str]:
    """Write the run folder (see the module docstring); returns the paths written by name."""
    import imageio.v2 as imageio

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frames_dir = out / "frames"
    frames_dir.mkdir(exist_ok=True)
    summary = result.summary()
    summary.update({"mode": mode, "world": world.name})
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    rig.save(out / "rig.yaml")
    outcome = "success" if result.success else ("collision" if result.collision else "time limit")
    plot_topview(
        out / "topview.png",
        world,
        result,
        title=f"{world.name} — mode {mode}: {outcome} in {result.time_s:.1f} s, path {result.path_length_m:.2f} m, "
        f"SPL {result.spl:.2f}, min clearance {result.min_clearance_m:.2f} m, replans {result.replans}",
    )
    index = []
    gif_frames = []
    for k, fr in enumerate(result.recorded):
        if fr.rgb is None:
            continue
        ann = annotate_frame(fr.rgb, rig, fr.pose, fr.mask, fr.obstacle_xy, fr.plan_xy)
        name = f"{k:04d}.png"
        cv2.imwrite(str(frames_dir / name), cv2.cvtColor(ann, cv2.COLOR_RGB2BGR))
        index.append({"file": name, "t": round(fr.t, 3), "pose": [round(float(v), 4) for v in fr.pose]})
        gif_frames.append(
            cv2.resize(ann, (ann.shape[1] // 2, ann.shape[0] // 2), interpolation=cv2.INTER_AREA)
        )
    (frames_dir / "index.json").write_text(json.dumps(index, indent=1))
    paths = {
        "summary": str(out / "summary.json"),
        "topview": str(out / "topview.png"),
        "frames": str(frames_dir),
    }
    if gif_frames:
        imageio.mimsave(out / "run.gif", gif_frames, duration=0.2, loop=0)
        paths["animation"] = str(out / "run.gif")
    write_run_npz(out / "run.npz", result, result.plans)
    paths["arrays"] = str(out / "run.npz")
    return paths
