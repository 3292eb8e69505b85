"""Top view of a world (matplotlib, headless): walls, obstacle footprints, start, goal, scale bar.

Drawn from the same :class:`~floorline.worlds.schema.Primitive` parts the simulator builds, so the
picture shows what the robot will meet. Obstacles with ``appear_s`` are hatched and labelled with
their appearance time; floor decals are pale dashed patches; a prior map, when the world has one, is
the grey background.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from floorline.worlds.schema import World, obstacle_primitives, prior_map_of, wall_primitives


def draw_world(world: World, ax, show_prior_map: bool = True) -> None:
    """Draw ``world`` into ``ax`` (metres, world frame, x right, y up)."""
    from matplotlib.patches import Circle, Polygon

    if show_prior_map and world.prior_map is not None:
        m = prior_map_of(world)
        grey = np.where(m.data < 0, 0.75, 1.0 - np.clip(m.data, 0, 100) / 100.0 * 0.8)
        mx0, my0, mx1, my1 = m.extent()
        ax.imshow(grey, origin="lower", extent=(mx0, mx1, my0, my1), cmap="gray", vmin=0, vmax=1, zorder=1)
    x0, y0, x1, y1 = world.bounds()
    ax.add_patch(
        Polygon([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], closed=True, fc="#f4f1ea", ec="none", zorder=0)
    )
    for dc in world.decals:  # flat floor patches: dashed outlines under everything else
        c, s_ = math.cos(dc.pose[2]), math.sin(dc.pose[2])
        hx, hy = dc.size[0] / 2, dc.size[1] / 2
        corners = [(dc.pose[0] + c * u - s_ * v, dc.pose[1] + s_ * u + c * v)
                   for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]  # fmt: skip
        fc = tuple(float(v) for v in dc.color) if dc.color is not None else "#d8cfc0"
        ax.add_patch(Polygon(corners, closed=True, fc=fc, ec="#999999", ls="--", lw=0.6, alpha=0.5, zorder=1))
    for prim in wall_primitives(world):
        fp = prim.footprint()
        ax.add_patch(Polygon(np.asarray(fp), closed=True, fc="#333333", ec="none", zorder=2))
    for idx, ob in enumerate(world.obstacles):
        later = ob.appear_s is not None
        for prim in world_primitives_of(world, idx):
            fc = tuple(float(c) for c in prim.color)
            style = {"fc": fc, "ec": "#aa0000" if later else "#222222", "lw": 0.8, "alpha": 0.85, "zorder": 3}
            if later:
                style["hatch"] = "///"
            fp = prim.footprint()
            if isinstance(fp, tuple):
                ax.add_patch(Circle((fp[0], fp[1]), fp[2], **style))
            else:
                ax.add_patch(Polygon(np.asarray(fp), closed=True, **style))
        if later:
            ax.annotate(
                f"{ob.appear_s:g}s",
                (ob.pose[0], ob.pose[1]),
                color="#aa0000",
                fontsize=7,
                ha="center",
                va="center",
                zorder=6,
            )
    sx, sy, syaw = world.start
    ax.plot([sx], [sy], "o", ms=9, mfc="#1f77b4", mec="white", zorder=7, label="start")
    ax.arrow(sx, sy, 0.5 * math.cos(syaw), 0.5 * math.sin(syaw), width=0.04, color="#1f77b4", zorder=7)
    ax.plot([world.goal[0]], [world.goal[1]], "*", ms=15, mfc="#2ca02c", mec="white", zorder=7, label="goal")
    ax.plot([sx, world.goal[0]], [sy, world.goal[1]], ":", color="#888888", lw=1, zorder=4)
    # scale bar: a round length about a fifth of the width
    span = x1 - x0
    bar = max(
        0.5,
        float(
            10 ** math.floor(math.log10(span / 5)) * round(span / 5 / 10 ** math.floor(math.log10(span / 5)))
        ),
    )
    bx, by = x0 + 0.03 * span, y0 - 0.06 * (y1 - y0) - 0.2
    ax.plot([bx, bx + bar], [by, by], "-", color="black", lw=3, solid_capstyle="butt")
    ax.text(bx + bar / 2, by - 0.05 * (y1 - y0) - 0.1, f"{bar:g} m", ha="center", va="top", fontsize=8)
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(by - 0.12 * (y1 - y0) - 0.4, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)


def world_primitives_of(world: World, index: int):
    """Primitives of obstacle ``index`` with paths resolved against the world file."""
    return obstacle_primitives(world.obstacles[index], world.base_dir)


def render_topview(world: World, out: str | Path, dpi: int = 120) -> Path:
    """Write a PNG top view of ``world`` to ``out``; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, y0, x1, y1 = world.bounds()
    aspect = (y1 - y0 + 2) / max(x1 - x0 + 1, 1e-6)
    fig, ax = plt.subplots(figsize=(10, max(3.0, min(12.0, 10 * aspect + 1))))
    try:
        draw_world(world, ax)
        n_later = sum(o.appear_s is not None for o in world.obstacles)
        d = math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
        ax.set_title(
            f"{world.name}: floor {world.floor.texture}, walls {world.walls.texture if world.walls else '-'}, "
            f"{len(world.obstacles)} obstacles ({n_later} appear later), start–goal {d:.1f} m",
            fontsize=9,
        )
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.stem + ".tmp.png")
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        tmp.replace(out)
    finally:
        plt.close(fig)
    return out
