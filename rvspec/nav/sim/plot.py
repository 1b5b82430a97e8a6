"""Figure 3 of the paper: one panel per robot, its trajectory over the map."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle, FancyArrow, Polygon  # noqa: E402
from shapely.ops import polylabel  # noqa: E402

from rvspec.nav.model.world import World  # noqa: E402

_ONEWAY_COLOUR = "#fff3a0"
_LOCATION_COLOUR = "#7bd67b"
_TRACK_COLOURS = ("tab:blue", "tab:red", "tab:purple", "tab:orange", "tab:brown", "tab:cyan")


def track_colours(n: int) -> list:
    """n distinct colours: the six above, then hues spaced by the golden angle (never two
    alike, for any number of robots)."""
    out = [matplotlib.colors.to_rgb(c) for c in _TRACK_COLOURS[:n]]
    for k in range(len(out), n):
        hue = (0.07 + 0.618034 * k) % 1.0
        value = 0.75 if k % 2 else 0.55
        out.append(tuple(matplotlib.colors.hsv_to_rgb((hue, 0.85, value))))
    return out


def draw_map(ax, world: World, *, labels: bool = True) -> None:
    """Walls, one-way regions (with their direction), locations and room names."""
    x0, y0, x1, y1 = world.bounds
    size = max(x1 - x0, y1 - y0)  # lengths of marks scale with the map, in any unit
    for ow in world.spec.oneway.values():
        for poly in ow.polygons:
            ax.add_patch(Polygon(poly, closed=True, facecolor=_ONEWAY_COLOUR, edgecolor="#d8c200",
                                 linewidth=0.6, zorder=0))
            # the arrow sits on the polygon's pole of inaccessibility, sized to fit inside
            shape = shapely.Polygon(poly)
            centre = polylabel(shape, tolerance=size * 1e-3)
            room = shape.exterior.distance(centre)
            h = math.radians(ow.heading_deg)
            length = min(1.8 * room, 0.12 * size)
            cx, cy = centre.x, centre.y
            ax.add_patch(FancyArrow(cx - 0.5 * length * math.sin(h), cy - 0.5 * length * math.cos(h),
                                    length * math.sin(h), length * math.cos(h), width=0.08 * length,
                                    head_width=0.3 * length, head_length=0.3 * length,
                                    length_includes_head=True, color="#b8a200", zorder=1))
    for loc in world.spec.locations.values():
        ax.add_patch(Circle(loc.center, loc.radius, facecolor=_LOCATION_COLOUR, edgecolor="none",
                            alpha=0.85, zorder=1))
        if labels:
            ax.text(*loc.center, loc.name, ha="center", va="center", fontsize=9, fontweight="bold",
                    family="monospace", zorder=5)
    if world.grid is not None:
        # the occupied cells, row 0 at the bottom as the grid keeps them
        occupied = np.ma.masked_where(~world.grid.occupied, world.grid.occupied)  # free cells see-through
        ax.imshow(occupied, origin="lower", extent=(x0, x1, y0, y1), cmap="Greys", vmin=0,
                  vmax=1.25, interpolation="nearest", zorder=3)
    else:
        segs = world.walls.segments.reshape(-1, 2, 2)
        ax.add_collection(LineCollection(segs, colors="black", linewidths=2.2, capstyle="round", zorder=3))
    if labels:
        for name, room in world.spec.rooms.items():
            xs, ys = zip(*room, strict=True)
            ax.text(min(xs) + 0.015 * size, max(ys) - 0.015 * size, name, ha="left", va="top", fontsize=7,
                    color="0.35", zorder=2)
    pad = 0.01 * size
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_trajectories(sim, path: str | Path) -> None:
    """Write the 2 x 2 (or n x 2) figure of a finished `Simulation` to `path`."""
    robots = sim.robots
    cols = 2 if len(robots) > 1 else 1
    rows = math.ceil(len(robots) / cols)
    # panels take the map's shape: 6.4 in wide (or 5 in tall, whichever binds) plus the title
    x0, y0, x1, y1 = sim.world.bounds
    aspect = (y1 - y0) / (x1 - x0)
    width = min(6.4, 5.0 / aspect)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, (width * aspect + 0.5) * rows), squeeze=False)
    colours = track_colours(len(robots))
    titles = sim.scenario.mission_spec.titles
    for k, robot in enumerate(robots):
        ax = axes[k // cols][k % cols]
        draw_map(ax, sim.world)
        tr = sim.trajectory(robot.name)
        colour = colours[k]
        if len(tr):
            pts = tr[:, 1:3]
            # fade from light to dark so the direction of travel and the loops read at a glance
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            shade = np.linspace(0.35, 1.0, len(segs))
            rgba = np.array(matplotlib.colors.to_rgba(colour))[None, :].repeat(len(segs), 0)
            rgba[:, 3] = shade
            ax.add_collection(LineCollection(segs, colors=rgba, linewidths=1.1, zorder=4))
            ax.plot(*pts[0], marker="*", markersize=15, markerfacecolor="gold",
                    markeredgecolor="black", markeredgewidth=0.8, zorder=6)
        # where the robot's safety properties were violated (the violation events)
        bad = [(e["x"], e["y"]) for e in sim.events
               if e["robot"] == robot.name and e["event"] == "violation" and "x" in e]
        if bad:
            xs, ys = zip(*bad, strict=True)
            ax.plot(xs, ys, linestyle="none", marker="X", markersize=7, markerfacecolor="red",
                    markeredgecolor="black", markeredgewidth=0.6, zorder=8,
                    label=f"violation ({len(bad)})")
            ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
        mission = robot.spec.mission
        title = titles.get(mission, mission)
        ax.set_title(f"{title}", family="monospace", fontsize=11)
        ax.text(0.995, 0.01, f"{robot.name} ({mission}): {robot.mission.rounds} rounds",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.25",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1.0}, zorder=7)
    for k in range(len(robots), rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.suptitle(f"{sim.scenario.name}: {sim.time:g} s simulated", fontsize=9, color="0.3")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
