"""An animation of a finished run: the robots moving over the map, and who waits where.

`animate(sim, "out.gif")` draws the map once (`plot.draw_map`), then per frame every robot as
its footprint in its colour, with its heading; a robot waiting for its turn (from the
`schedule` events: its waiting place while it waits) is drawn with a black rim, a line to its
waiting place and, beside it, the resource it waits for and the robot it yields to (from the
`negotiation` events). GIFs are written with matplotlib's Pillow writer (Pillow comes with
matplotlib); other suffixes with the writer matplotlib has for them, if any.
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from rvspec.nav.sim.plot import draw_map, track_colours  # noqa: E402

WAIT_COLOUR = "black"


def waits(events: list[dict]) -> dict[str, list[tuple[float, float, tuple[float, float], str | None, str | None]]]:
    """Per robot, its waits as (start, end, waiting place, resource waited for, robot yielded
    to), read off the `schedule` events (a wait lasts from the first event with a waiting
    place to the next without one) and the `negotiation` events in it."""
    out: dict[str, list] = {}
    open_: dict[str, list] = {}
    yielded: dict[str, str] = {}
    end = max((e["time"] for e in events), default=0.0)
    for e in events:
        robot = e["robot"]
        if e["event"] == "negotiation" and e.get("outcome") == "wait":
            yielded[robot] = e.get("yields_to")
            if robot in open_:
                open_[robot][4] = yielded[robot]
            continue
        if e["event"] != "schedule":
            continue
        at = e.get("waiting")
        cur = open_.get(robot)
        if cur is not None and (not at or tuple(at) != cur[2]):
            cur[1] = e["time"]
            out.setdefault(robot, []).append(tuple(cur))
            del open_[robot]
            cur = None
        if at and cur is None:
            slots = e.get("itinerary") or []
            waited = next((s[0] for s in slots if s[1] in ("door", "edge")), None)
            open_[robot] = [e["time"], math.inf, tuple(at), waited, yielded.pop(robot, None)]
    for robot, cur in open_.items():
        cur[1] = max(end, cur[0])
        out.setdefault(robot, []).append(tuple(cur))
    return out


def animate(sim, path: str | Path, fps: int = 10, max_frames: int = 400, dpi: int = 80) -> int:
    """Write the animation of the finished `Simulation` `sim` to `path`; the frames written.
    At most `max_frames` frames, evenly spaced over the run."""
    path = Path(path)
    writers = {".gif": "pillow"}
    name = writers.get(path.suffix.lower())
    if name is None:
        name = next((w for w in ("ffmpeg", "imagemagick") if animation.writers.is_available(w)), None)
        if name is None or path.suffix.lower() not in (".mp4", ".webm", ".mkv", ".avi"):
            raise ValueError(f"{path}: write the animation as .gif (no writer here for {path.suffix or 'no suffix'})")
    robots = sim.robots
    names = [r.name for r in robots]
    tracks: dict[str, list[tuple]] = {n: [] for n in names}
    for row in sim.rows:
        tracks[row[1]].append(row)
    times = [row[0] for row in tracks[names[0]]] if names else [0.0]
    stride = max(1, math.ceil(len(times) / max_frames))
    frames = list(range(0, len(times), stride))
    wait_list = waits(sim.events)
    starts = {n: [w[0] for w in wait_list.get(n, ())] for n in names}

    x0, y0, x1, y1 = sim.world.bounds
    width = 9.0
    fig, ax = plt.subplots(figsize=(width, width * (y1 - y0) / (x1 - x0) + 0.6))
    draw_map(ax, sim.world)
    colours = track_colours(len(robots))
    bodies, noses, lines, labels = [], [], [], []
    for r, c in zip(robots, colours, strict=True):
        body = Circle((0, 0), r.spec.radius, facecolor=c, edgecolor=c, linewidth=2.0, zorder=6)
        ax.add_patch(body)
        bodies.append(body)
        noses.append(ax.plot([], [], color="white", linewidth=1.5, zorder=7)[0])
        lines.append(ax.plot([], [], color=WAIT_COLOUR, linewidth=1.0, linestyle=":", zorder=5)[0])
        labels.append(ax.text(0, 0, "", fontsize=7, color=WAIT_COLOUR, zorder=8, family="monospace"))
    title = ax.set_title("", fontsize=10)

    def waiting(n: str, t: float):
        k = bisect.bisect_right(starts[n], t) - 1
        if k >= 0:
            w = wait_list[n][k]
            if w[0] <= t < w[1]:
                return w
        return None

    def draw(i: int):
        t = times[i]
        count = 0
        for k, n in enumerate(names):
            _, _, x, y, heading_deg, *_ = tracks[n][i]
            r = robots[k].spec.radius
            bodies[k].center = (x, y)
            h = math.radians(heading_deg)
            noses[k].set_data([x, x + r * math.sin(h)], [y, y + r * math.cos(h)])
            w = waiting(n, t)
            if w is None:
                bodies[k].set_edgecolor(colours[k])
                bodies[k].set_linewidth(2.0)
                lines[k].set_data([], [])
                labels[k].set_text("")
                continue
            count += 1
            bodies[k].set_edgecolor(WAIT_COLOUR)
            bodies[k].set_linewidth(3.0)
            px, py = w[2]
            lines[k].set_data([x, px], [y, py])
            what = f"{n} waits {t - w[0]:.0f}s" + (f" for {w[3]}" if w[3] else "") + (f" (after {w[4]})" if w[4] else "")
            labels[k].set_position((x + 1.2 * r, y + 1.2 * r))
            labels[k].set_text(what)
        title.set_text(f"{sim.scenario.name}  t = {t:6.1f} s   waiting: {count}/{len(names)}")
        return [*bodies, *noses, *lines, *labels, title]

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    writer = animation.PillowWriter(fps=fps) if name == "pillow" else animation.writers[name](fps=fps)
    anim.save(path, writer=writer, dpi=dpi)
    plt.close(fig)
    return len(frames)
