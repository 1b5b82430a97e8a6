"""`rvspec map`'s picture: the map (walls or grid), the route graph with its directed edges as
arrows, doors and narrow passages, one-way lanes, locations and robot starts."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from rvspec.nav.sim.plot import draw_map, track_colours  # noqa: E402

_DOOR_COLOUR = "#d62728"
_PASSAGE_COLOUR = "#ff7f0e"
_EDGE_COLOUR = "#1f77b4"


def draw_graph(ax, graph, doors=(), passages=()) -> None:
    """Nodes as dots (doors red, passage mouths orange), two-way edges as lines, one-way
    edges as arrows; narrow passages (pairs of nodes) drawn thick."""
    edges = set(graph.edges)
    for a, b in graph.edges:
        (ax_, ay), (bx, by) = graph.nodes[a], graph.nodes[b]
        if (b, a) in edges:
            if a < b:
                ax.plot([ax_, bx], [ay, by], color=_EDGE_COLOUR, linewidth=0.9, alpha=0.8, zorder=4)
            continue
        length = math.dist((ax_, ay), (bx, by))
        if length == 0:
            continue
        ax.annotate("", xy=(bx, by), xytext=(ax_, ay), zorder=4,
                    arrowprops={"arrowstyle": "-|>", "color": "#2ca02c", "lw": 1.0,
                                "shrinkA": 0, "shrinkB": 2, "mutation_scale": 8})
    for pair in passages:
        a, b = sorted(pair)
        (ax_, ay), (bx, by) = graph.nodes[a], graph.nodes[b]
        ax.plot([ax_, bx], [ay, by], color=_PASSAGE_COLOUR, linewidth=3.0, alpha=0.6, zorder=3)
    for n, (x, y) in graph.nodes.items():
        colour = _DOOR_COLOUR if n in doors else "#333333"
        ax.plot(x, y, "o", markersize=4 if n in doors else 2.2, color=colour, zorder=5)


def draw_grid(ax, occupancy) -> None:
    """An occupancy grid as an image in map coordinates (occupied dark)."""
    import numpy as np

    occ = np.asarray(occupancy.occupied)
    res = float(occupancy.resolution)
    ox, oy = float(occupancy.origin[0]), float(occupancy.origin[1])
    h, w = occ.shape
    ax.imshow(occ, origin="lower", cmap="Greys", vmin=0, vmax=1.6, interpolation="nearest",
              extent=(ox, ox + w * res, oy, oy + h * res), zorder=0)


def _view(scenario, world) -> tuple[float, float, float, float]:
    """What to show: a wall map's bounds; on a grid, the free cells' extent (a SLAM map is
    mostly unknown around the part that was mapped), with the graph and starts, padded."""
    import numpy as np

    occupancy = getattr(scenario.map, "occupancy", None)
    if occupancy is None:
        return world.bounds
    free = ~np.asarray(occupancy.occupied)
    if not free.any():
        return world.bounds
    res = float(occupancy.resolution)
    ox, oy = float(occupancy.origin[0]), float(occupancy.origin[1])
    ii, jj = np.nonzero(free)
    xs = [ox + jj.min() * res, ox + (jj.max() + 1) * res]
    ys = [oy + ii.min() * res, oy + (ii.max() + 1) * res]
    xs += [p[0] for p in scenario.graph.nodes.values()] + [r.start[0] for r in scenario.robots]
    ys += [p[1] for p in scenario.graph.nodes.values()] + [r.start[1] for r in scenario.robots]
    pad = 0.05 * max(max(xs) - min(xs), max(ys) - min(ys))
    bx0, by0, bx1, by1 = world.bounds
    return (max(min(xs) - pad, bx0), max(min(ys) - pad, by0), min(max(xs) + pad, bx1), min(max(ys) + pad, by1))


def plot_map(scenario, world, path: str | Path, doors=(), passages=()) -> None:
    """Write the picture of a scenario's map and graph to `path` (PNG, or as the suffix says)."""
    x0, y0, x1, y1 = _view(scenario, world)
    aspect = (y1 - y0) / (x1 - x0)
    width = min(11.0, 8.0 / aspect)
    fig, ax = plt.subplots(figsize=(width, width * aspect + 0.6))
    occupancy = getattr(scenario.map, "occupancy", None)
    if occupancy is not None:
        draw_grid(ax, occupancy)
    draw_map(ax, world)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    draw_graph(ax, scenario.graph, doors, passages)
    colours = track_colours(len(scenario.robots))
    for k, rb in enumerate(scenario.robots):
        x, y, heading = rb.start
        h = math.radians(heading)
        ax.plot(x, y, marker="*", markersize=13, markerfacecolor=colours[k], markeredgecolor="black",
                markeredgewidth=0.7, zorder=6)
        ax.annotate("", xy=(x + 2.5 * rb.radius * math.sin(h), y + 2.5 * rb.radius * math.cos(h)), xytext=(x, y),
                    arrowprops={"arrowstyle": "->", "color": "black", "lw": 0.8}, zorder=6)
        ax.text(x, y - 2.2 * rb.radius, rb.name, ha="center", va="top", fontsize=7, zorder=6)
    legend = [Line2D([], [], color=_EDGE_COLOUR, label="two-way edge"),
              Line2D([], [], color="#2ca02c", marker=">", label="one-way edge"),
              Line2D([], [], color=_DOOR_COLOUR, marker="o", linestyle="none", label="door"),
              Line2D([], [], color=_PASSAGE_COLOUR, linewidth=3, label="narrow passage"),
              Line2D([], [], color="black", marker="*", linestyle="none", label="start")]
    ax.legend(handles=legend, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    g = scenario.graph
    ax.set_title(f"{scenario.name}: {len(g.nodes)} nodes, {len(g.edges)} edges ({g.origin} graph), "
                 f"{len(doors)} doors, {len(passages)} narrow passages", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=140)
    plt.close(fig)
