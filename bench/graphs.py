"""What a generated route graph costs: loading a scenario whose graph is made from the map,
next to loading the same scenario with its graph given, in the same run; and writing and
reading the generated graph as GeoJSON.

    PYTHONPATH=. python bench/graphs.py [--repeat 3]

Per pair: the load time with the graph given and with it generated (least of the repeats,
seconds), their ratio, the generated graph's size, and the GeoJSON write and read times.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rvspec.nav.model.route_graph import graph_from_geojson, graph_to_geojson_text, parse_json_text
from rvspec.nav.model.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PAIRS = [
    ("office", "office_generated"),
    ("office_grid", "office_grid_generated"),
    ("turtlebot3_world", "turtlebot3_world_generated"),
]


def least(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'scenario':28} {'given s':>8} {'generated s':>12} {'ratio':>6} {'nodes':>6} {'edges':>6} "
          f"{'write ms':>9} {'read ms':>8}")
    for given, generated in PAIRS:
        t_given, _ = least(lambda g=given: load_scenario(SCENARIOS / f"{g}.yaml"), args.repeat)
        t_gen, sc = least(lambda g=generated: load_scenario(SCENARIOS / f"{g}.yaml"), args.repeat)
        t_write, text = least(lambda sc=sc: graph_to_geojson_text(sc.graph, sc.name), args.repeat)
        t_read, _ = least(lambda text=text: graph_from_geojson(parse_json_text(text, "x"), "x"), args.repeat)
        print(f"{generated:28} {t_given:8.2f} {t_gen:12.2f} {t_gen / t_given:6.2f} {len(sc.graph.nodes):6d} "
              f"{len(sc.graph.edges):6d} {1e3 * t_write:9.2f} {1e3 * t_read:8.2f}")


if __name__ == "__main__":
    main()
