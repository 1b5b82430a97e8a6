"""The route layer: simple paths over the connectivity graph, shortest first, checked by the
route monitor; the first route the monitor accepts gives the robot its sub-goals."""

from __future__ import annotations

import itertools
import math

import networkx as nx

from .scenario import GraphSpec


def build_graph(graph: GraphSpec) -> nx.DiGraph:
    """The directed graph with Euclidean edge lengths as `length`."""
    g = nx.DiGraph()
    for name, pos in graph.nodes.items():
        g.add_node(name, pos=pos)
    for a, b in graph.edges:
        g.add_edge(a, b, length=math.dist(graph.nodes[a], graph.nodes[b]))
    return g


def route_length(g: nx.DiGraph, route: list[str]) -> float:
    return sum(g.edges[a, b]["length"] for a, b in itertools.pairwise(route))


class RoutePlanner:
    """Yen's k-shortest simple paths (networkx) filtered by a route monitor.

    `checker` has `accepts(nodes, monitor=None) -> bool` (see monitors.RouteMonitor); routes are
    fed to it one node per step, from a fresh monitor or after `monitor`'s past.
    """

    def __init__(self, graph: GraphSpec, checker, max_routes: int = 200):
        self.graph = build_graph(graph)
        self.checker = checker
        self.max_routes = max_routes
        self.rejected: dict[tuple[str, str], int] = {}
        self._cache: dict[tuple[str, str], list[str] | None] = {}

    def plan(self, source: str, target: str, monitor=None) -> list[str] | None:
        """The shortest simple route source -> target the monitor accepts, or None."""
        key = (source, target)
        if monitor is None and key in self._cache:
            return self._cache[key]
        route = None
        rejected = 0
        if source == target:
            route = [source] if self.checker.accepts([source], monitor) else None
        else:
            try:
                paths = nx.shortest_simple_paths(self.graph, source, target, weight="length")
                for path in itertools.islice(paths, self.max_routes):
                    if self.checker.accepts(path, monitor):
                        route = path
                        break
                    rejected += 1
            except nx.NetworkXNoPath:
                route = None
        if monitor is None:
            self._cache[key] = route
            self.rejected[key] = rejected
        return route

    def length(self, route: list[str]) -> float:
        return route_length(self.graph, route)
