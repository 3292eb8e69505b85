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
    from floorline.io.jsonsafe import dumps
    from floorline.io.outputs import atomic_write_text

    atomic_write_text(out / "summary.json", dumps(summary, indent=2))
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


# ----------------------------------------------------------------------------------------------
# planning figures (``floorline plan``), after the paper's Figs. 5, 7 and 9
# ----------------------------------------------------------------------------------------------
def plot_global_reference(path: str | Path, world: Any, astar_xy: NDArray[np.float64], smoothed_xy: NDArray[np.float64],
                          reference_xy: NDArray[np.float64], grid: Any) -> Path:  # fmt: skip
    """Fig. 5: the 1 m planning grid, A* points, mean-filtered points and the cubic-spline reference."""
    from floorline.worlds.topview import draw_world

    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 7))
    try:
        draw_world(world, ax)
        blocked = np.asarray(grid.blocked, dtype=float)
        ny, nx = blocked.shape
        ox, oy = grid.origin
        r = grid.resolution
        ax.imshow(np.ma.masked_where(blocked < 0.5, blocked), origin="lower", cmap="Greys", alpha=0.35, vmin=0, vmax=1,
                  extent=(ox, ox + nx * r, oy, oy + ny * r), zorder=1)  # fmt: skip
        ax.plot(
            astar_xy[:, 0], astar_xy[:, 1], "s--", ms=6, color="#d62728", lw=1, zorder=6, label="A* points"
        )
        ax.plot(
            smoothed_xy[:, 0], smoothed_xy[:, 1], "o", ms=5, color="#9467bd", zorder=6, label="mean-filtered"
        )
        ax.plot(
            reference_xy[:, 0], reference_xy[:, 1], "-", color="#ff7f0e", lw=2, zorder=6, label="cubic spline"
        )
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(
            f"{world.name}: global reference on the {r:g} m prior grid (blocked cells grey)", fontsize=9
        )
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


def plot_obstacles_and_map(
    path: str | Path, world: Any, points_xy: NDArray[np.float64], occupancy: Any
) -> Path:
    """Fig. 7: (a) key obstacle points in the world frame, (b) the probabilistic occupancy map."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    try:
        x0, y0, x1, y1 = world.bounds()
        ax = axes[0]
        if len(points_xy):
            ax.plot(points_xy[:, 0], points_xy[:, 1], ".", ms=1.5, color="black")
        ax.set_title(f"(a) key obstacle points, world frame ({len(points_xy)} points)", fontsize=9)
        prob = occupancy.probability()
        ox, oy = occupancy.origin
        res = occupancy.resolution
        h, w = prob.shape
        im = axes[1].imshow(prob, origin="lower", cmap="magma_r", vmin=0, vmax=1,
                            extent=(ox, ox + w * res, oy, oy + h * res))  # fmt: skip
        fig.colorbar(im, ax=axes[1], label="P(occupied)")
        axes[1].set_title(
            f"(b) occupancy map, {res:g} m cells; credible above p = {occupancy.config.threshold_prob:g}",
            fontsize=9,
        )
        for a in axes:
            a.set_xlim(x0 - 0.5, x1 + 0.5)
            a.set_ylim(y0 - 0.5, y1 + 0.5)
            a.set_aspect("equal")
            a.set_xlabel("x [m]")
            a.set_ylabel("y [m]")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


def plot_local_plan(path: str | Path, reference: Any, pose: NDArray[np.float64], plan: Any,
                    obstacles_xy: NDArray[np.float64], radius_m: float) -> Path:  # fmt: skip
    """Fig. 9: (a) rough path and lateral bounds in the Frenet frame, (b) the optimised path in the map."""
    from floorline.planning.frenet import cartesian_to_frenet, frenet_to_cartesian

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(14, 5.5))
    try:
        s_r, l_r = plan.rough
        lo, hi = plan.bounds
        ax = axes[0]
        if len(obstacles_xy):
            so, lo_ = cartesian_to_frenet(reference, obstacles_xy)
            near = (so >= s_r[0] - 1) & (so <= s_r[-1] + 1) & (np.abs(lo_) < 3)
            ax.plot(so[near], lo_[near], ".", ms=3, color="black", label="obstacle points")
        ax.plot(s_r, l_r, "o", ms=3, color="#d62728", label="rough path (DP)")
        ax.plot(s_r, hi, "-", color="#8c564b", label="upper bound")
        ax.plot(s_r, lo, "-", color="#2ca02c", label="lower bound")
        ax.plot(plan.s, plan.l, "-", color="#e6b800", lw=2.5, label="optimised (QP)")
        ax.set_xlabel("s [m]")
        ax.set_ylabel("l [m] (left +)")
        ax.set_title(
            f"(a) Frenet frame: status {plan.status}, {plan.qp_iterations} QP iterations", fontsize=9
        )
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[1]
        ax.plot(reference.xy[:, 0], reference.xy[:, 1], "-", color="#ff7f0e", lw=1, label="reference")
        if len(obstacles_xy):
            ax.plot(obstacles_xy[:, 0], obstacles_xy[:, 1], ".", ms=2, color="black", label="obstacle points")
        up = frenet_to_cartesian(reference, s_r, hi)
        dn = frenet_to_cartesian(reference, s_r, lo)
        ax.plot(up[:, 0], up[:, 1], "-", color="#8c564b")
        ax.plot(dn[:, 0], dn[:, 1], "-", color="#2ca02c")
        ax.plot(plan.xy[:, 0], plan.xy[:, 1], "-", color="#e6b800", lw=2.5, label="optimised path")
        ax.add_patch(plt.Circle((pose[0], pose[1]), radius_m, fc="#1f77b4", alpha=0.5))
        span = max(
            np.ptp(plan.xy[:, 0]) if len(plan.xy) else 1.0,
            np.ptp(plan.xy[:, 1]) if len(plan.xy) else 1.0,
            4.0,
        )
        cx, cy = plan.xy.mean(axis=0) if len(plan.xy) else pose[:2]
        ax.set_xlim(cx - span / 1.6, cx + span / 1.6)
        ax.set_ylim(cy - span / 1.6, cy + span / 1.6)
        ax.set_aspect("equal")
        ax.set_title("(b) map frame", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)
