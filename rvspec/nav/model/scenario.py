"""Scenario files: the YAML schema (docs/scenario.md), its validation and the typed result.

Every problem in a scenario file is reported as a `ScenarioError` whose message names the
file, the key path inside it and what was wrong, e.g.
``scenarios/x.yaml: robots[2].start: expected [x, y, heading_deg], got 'abc'``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import shapely
import yaml

from rvspec.errors import short_repr
from rvspec.nav.model.occupancy import OccupancyError, OccupancyMap, load_occupancy
from rvspec.nav.model.route_graph import GraphFileError, GraphSpec
from rvspec.nav.model.safe_yaml import YamlInputError, decode, load_yaml

Point = tuple[float, float]


class ScenarioError(Exception):
    """A scenario file is missing, unreadable or does not follow the schema."""


@dataclass(frozen=True)
class Location:
    """A named disc (a goal location of the missions)."""

    name: str
    center: Point
    radius: float


@dataclass(frozen=True)
class OneWay:
    """A one-way region: the union of `polygons`, to be crossed with compass `heading_deg`."""

    name: str
    heading_deg: float
    polygons: tuple[tuple[Point, ...], ...]


@dataclass(frozen=True)
class MapSpec:
    """The map: walls as polylines, or (`occupancy`) an occupancy grid whose extent is the
    bounds and whose occupied cells are the obstacles (then `walls` is empty)."""

    bounds: tuple[float, float, float, float]
    walls: tuple[tuple[Point, ...], ...]
    rooms: dict[str, tuple[Point, ...]]
    locations: dict[str, Location]
    oneway: dict[str, OneWay]
    occupancy: OccupancyMap | None = None


@dataclass(frozen=True)
class RobotSpec:
    name: str
    start: tuple[float, float, float]  # x, y, compass heading in degrees
    radius: float
    max_speed: float
    max_accel: float
    max_turn_rate: float  # deg/s
    max_turn_accel: float  # deg/s^2
    mission: str
    start_speed: float = 0.0  # dm/s along the start heading


@dataclass(frozen=True)
class SpecRef:
    """A spec file and the names a layer uses from it."""

    file: Path
    names: tuple[str, ...]
    titles: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationSpec:
    time_step: float
    duration: float
    seed: int
    # each robot's start drawn (by the seed) within this distance and these degrees of the
    # one given; (0, 0): the starts as given (see rvspec.nav.sim.simulate.jittered_starts)
    start_jitter: tuple[float, float] = (0.0, 0.0)


# the mission layer's goal choice when a scenario names none ("nearest" or "plan"); the one
# line to change to make the planner the default (README, docs/scenario.md say which it is)
GOAL_CHOICE_DEFAULT = "plan"
# what the plan chooser's leg costs are: "time" (travel times measured as the robot goes,
# rvspec.nav.mission.planner.LegTimes) or "length" (the route layer's lengths)
LEG_COST_DEFAULT = "time"


@dataclass(frozen=True)
class PlannerSpec:
    velocity_grid: tuple[int, int]  # (changes of angular velocity, changes of forward velocity)
    angular_grid_exponent: float  # 1: evenly spaced changes; 2: denser near "keep turning as now"
    horizon: float
    safety_margin: float
    weight_speed: float
    weight_goal_distance: float
    weight_clearance: float
    weight_heading: float
    clearance_cap: float
    waypoint_radius: float
    stuck_time: float
    grid_resolution: float
    goal_choice: str = GOAL_CHOICE_DEFAULT  # mission layer: "nearest" or "plan" (rvspec.nav.mission.planner)
    leg_cost: str = LEG_COST_DEFAULT  # the plan's leg costs: "time" (measured) or "length"
    # what the DWA's clearance term scores: "clearance" (the labelled distance to obstacles) or
    # "robustness" (the trajectory spec's robustness over the rollout; docs/robustness.md)
    score: str = "clearance"


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    map: MapSpec
    graph: GraphSpec
    robots: tuple[RobotSpec, ...]
    trajectory_spec: SpecRef
    route_spec: SpecRef
    mission_spec: SpecRef
    simulation: SimulationSpec
    planner: PlannerSpec


_MISSING = object()

# Limits on sizes that turn into allocations or loops: checked before any is made.
MAX_NAME_LENGTH = 100
MAX_HORIZON_STEPS = 1000  # planner.horizon / simulation.time_step
MAX_ROLLOUT_POINTS = 1_000_000  # velocity_grid cells x horizon steps, per robot and step
MAX_GRID_CELLS = 500_000  # map extent / planner.grid_resolution, per distance field


class _Reader:
    """Walks the parsed YAML, keeping the key path for error messages."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, where: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: {where}: {message}" if where else f"{self.file}: {message}")

    def mapping(self, value: Any, where: str, required: set[str], optional: set[str] = frozenset()):
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {_show(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.fail(where, f"keys must be strings, got {_show(key)}")
        unknown = sorted(set(value) - required - set(optional))
        if unknown:
            allowed = ", ".join(sorted(required | set(optional)))
            raise self.fail(_join(where, unknown[0]), f"unknown key (allowed: {allowed})")
        missing = sorted(required - set(value))
        if missing:
            raise self.fail(_join(where, missing[0]), "missing")
        return value

    def number(self, value: Any, where: str, *, positive=False, non_negative=False) -> float:
        if not _is_number(value):
            finite = " finite" if _is_number_type(value) else ""
            raise self.fail(where, f"expected a{finite} number, got {_show(value)}{_yaml_hint(value)}")
        if positive and value <= 0:
            raise self.fail(where, f"must be > 0, got {value}")
        if non_negative and value < 0:
            raise self.fail(where, f"must be >= 0, got {value}")
        return float(value)

    def integer(self, value: Any, where: str, *, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, f"expected an integer, got {_show(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(where, f"must be >= {minimum}, got {value}")
        return value

    def name(self, value: Any, where: str) -> str:
        if isinstance(value, str) and len(value) > MAX_NAME_LENGTH:
            raise self.fail(where, f"a name of {len(value)} characters (at most {MAX_NAME_LENGTH})")
        if not isinstance(value, str) or not value.isidentifier():
            raise self.fail(where, f"expected a name (letters, digits, _), got {_show(value)}")
        return value

    def names(self, value: Any, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(where, f"expected a non-empty list of names, got {_show(value)}")
        out = tuple(self.name(v, f"{where}[{i}]") for i, v in enumerate(value))
        dup = _first_duplicate(out)
        if dup is not None:
            raise self.fail(where, f"{dup!r} listed twice")
        return out

    def point(self, value: Any, where: str) -> Point:
        if (
            not isinstance(value, list)
            or len(value) != 2
            or not all(_is_number(v) for v in value)
        ):
            raise self.fail(where, f"expected [x, y], got {_show(value)}")
        return float(value[0]), float(value[1])

    def points(self, value: Any, where: str, minimum: int) -> tuple[Point, ...]:
        if not isinstance(value, list) or len(value) < minimum:
            raise self.fail(where, f"expected a list of at least {minimum} [x, y] points, got {_show(value)}")
        return tuple(self.point(p, f"{where}[{i}]") for i, p in enumerate(value))

    def polygon(self, value: Any, where: str) -> tuple[Point, ...]:
        pts = self.points(value, where, 3)
        poly = shapely.Polygon(pts)
        if not poly.is_valid or poly.area <= 0:
            reason = shapely.is_valid_reason(poly)
            raise self.fail(where, f"not a simple polygon with area ({reason})")
        return pts


def _yaml_hint(value: Any) -> str:
    """YAML 1.1 reads 1e6 and 1.0e6 as strings: say so when a string looks like a number."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (a string: YAML 1.1 needs a dot and a signed exponent, as in 1.0e+6)"
    return ""


def _is_number_type(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float)


def _is_number(v: Any) -> bool:
    """A finite number that is also finite as a float (10**400 is not)."""
    if not _is_number_type(v):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _show(value: Any) -> str:
    text = short_repr(value)  # bounded work whatever the value (long, deep or shared)
    return text if len(text) <= 60 else text[:57] + "..."


def _first_duplicate(items):
    seen = set()
    for item in items:
        if item in seen:
            return item
        seen.add(item)
    return None


_ROBOT_PARAMS = ("radius", "max_speed", "max_accel", "max_turn_rate", "max_turn_accel")

_PLANNER_DEFAULTS: dict[str, Any] = {
    "velocity_grid": [5, 9],
    "angular_grid_exponent": 2.0,
    "horizon": 2.0,
    "safety_margin": 0.25,
    "weights": {"speed": 1.0, "goal_distance": 1.0, "clearance": 1.0},
    "clearance_cap": 3.0,
    "waypoint_radius": 2.5,
    "stuck_time": 4.0,
    "grid_resolution": 0.5,
    "goal_choice": GOAL_CHOICE_DEFAULT,
    "leg_cost": LEG_COST_DEFAULT,
    "score": "clearance",
}


def load_scenario(path: str | Path, *, check_files: bool = True) -> Scenario:
    """Read and validate a scenario file. Raises `ScenarioError` for any problem.

    Spec file paths are relative to the scenario file's directory; with `check_files`
    they must exist.
    """
    path = Path(path)
    file = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{file}: cannot read: {exc.strerror or exc}") from None
    try:
        data = load_yaml(decode(raw))
    except YamlInputError as exc:
        at = f" at line {exc.line}, column {exc.column}" if exc.line is not None else ""
        if exc.path:  # the message says where
            raise ScenarioError(f"{file}: {exc.path}: {exc.message}") from None
        raise ScenarioError(f"{file}: invalid YAML{at}: {exc.message}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"{file}: invalid YAML{at}: {problem}") from None
    return parse_scenario(data, file=file, base_dir=path.parent, check_files=check_files)


def parse_scenario(
    data: Any, *, file: str = "<scenario>", base_dir: Path = Path("."), check_files: bool = True
) -> Scenario:
    """Validate already-parsed YAML data (see `load_scenario`)."""
    r = _Reader(file)
    top = r.mapping(
        data,
        "",
        {"name", "map", "robots", "specs", "simulation"},
        {"graph", "robot_defaults", "planner"},
    )
    name = top["name"]
    if not isinstance(name, str) or not name:
        raise r.fail("name", f"expected a non-empty string, got {_show(name)}")
    if len(name) > 200:
        raise r.fail("name", f"a name of {len(name)} characters (at most 200)")
    map_spec = _parse_map(r, top["map"], base_dir)
    planner = _parse_planner(r, top.get("planner", {}))
    robots = _parse_robots(r, top["robots"], top.get("robot_defaults", {}), map_spec, planner)
    graph = _parse_graph(r, top.get("graph"), map_spec, robots, planner, base_dir)
    traj, route, mission = _parse_specs(r, top["specs"], base_dir, check_files)
    for i, robot in enumerate(robots):
        if robot.mission not in mission.names:
            raise r.fail(
                f"robots[{i}].mission",
                f"{robot.mission!r} is not one of specs.mission.missions {list(mission.names)}",
            )
    sim = r.mapping(top["simulation"], "simulation", {"time_step", "duration", "seed"}, {"start_jitter"})
    jitter = (0.0, 0.0)
    if sim.get("start_jitter") is not None:
        j = r.mapping(sim["start_jitter"], "simulation.start_jitter", set(), {"position", "heading"})
        jitter = (r.number(j.get("position", 0.0), "simulation.start_jitter.position", non_negative=True),
                  r.number(j.get("heading", 0.0), "simulation.start_jitter.heading", non_negative=True))
        if jitter[1] > 180:
            raise r.fail("simulation.start_jitter.heading", f"{jitter[1]:g} degrees: at most 180")
    simulation = SimulationSpec(
        time_step=r.number(sim["time_step"], "simulation.time_step", positive=True),
        duration=r.number(sim["duration"], "simulation.duration", positive=True),
        seed=r.integer(sim["seed"], "simulation.seed", minimum=0),
        start_jitter=jitter,
    )
    if planner.horizon < simulation.time_step:
        raise r.fail("planner.horizon", f"must be at least simulation.time_step ({simulation.time_step})")
    _check_budgets(r, map_spec, planner, simulation)
    from rvspec.nav.model.dynamics import (
        stopping_steps,  # the shield's guarantee needs a brake to end at rest
    )

    steps = max(1, round(planner.horizon / simulation.time_step))
    for i, robot in enumerate(robots):
        need = stopping_steps(robot.max_speed, math.radians(robot.max_turn_rate), robot.max_accel,
                              math.radians(robot.max_turn_accel), simulation.time_step)
        if need > steps:
            raise r.fail(
                "planner.horizon",
                f"{planner.horizon:g} s is too short for robots[{i}] ({robot.name}) to brake to rest "
                f"({need} steps of {simulation.time_step:g} s); the safety shield needs at least that",
            )
    _check_places(r, map_spec, graph, robots, planner)
    return Scenario(
        name=name,
        path=Path(file),
        map=map_spec,
        graph=graph,
        robots=robots,
        trajectory_spec=traj,
        route_spec=route,
        mission_spec=mission,
        simulation=simulation,
        planner=planner,
    )


def _parse_map(r: _Reader, value: Any, base_dir: Path = Path(".")) -> MapSpec:
    regions = {"rooms", "locations", "oneway"}
    if isinstance(value, dict) and "occupancy" in value:
        for key in ("walls", "bounds"):
            if key in value:
                raise r.fail(f"map.{key}", "not allowed with map.occupancy (the grid is the map; its "
                             "extent is the bounds)")
        m = r.mapping(value, "map", {"occupancy"}, regions | {"unknown"})
        grid = _parse_occupancy(r, m, base_dir)
        bounds, walls = grid.bounds, ()
    else:
        m = r.mapping(value, "map", {"bounds", "walls"}, regions)
        grid = None
        bounds, walls = _parse_walls(r, m)
    rooms_raw = m.get("rooms", {}) or {}
    r.mapping(rooms_raw, "map.rooms", set(), set(rooms_raw) if isinstance(rooms_raw, dict) else set())
    rooms = {r.name(k, "map.rooms"): r.polygon(v, f"map.rooms.{k}") for k, v in rooms_raw.items()}
    locs_raw = m.get("locations", {}) or {}
    r.mapping(locs_raw, "map.locations", set(), set(locs_raw) if isinstance(locs_raw, dict) else set())
    locations = {}
    for k, v in locs_raw.items():
        where = f"map.locations.{r.name(k, 'map.locations')}"
        lv = r.mapping(v, where, {"center", "radius"})
        locations[k] = Location(
            k, r.point(lv["center"], f"{where}.center"), r.number(lv["radius"], f"{where}.radius", positive=True)
        )
    ow_raw = m.get("oneway", {}) or {}
    r.mapping(ow_raw, "map.oneway", set(), set(ow_raw) if isinstance(ow_raw, dict) else set())
    oneway = {}
    for k, v in ow_raw.items():
        where = f"map.oneway.{r.name(k, 'map.oneway')}"
        ov = r.mapping(v, where, {"heading_deg", "polygons"})
        heading = r.number(ov["heading_deg"], f"{where}.heading_deg")
        if not 0 <= heading < 360:
            raise r.fail(f"{where}.heading_deg", f"must be in [0, 360), got {heading}")
        polys = ov["polygons"]
        if not isinstance(polys, list) or not polys:
            raise r.fail(f"{where}.polygons", f"expected a non-empty list of polygons, got {_show(polys)}")
        oneway[k] = OneWay(
            k, heading, tuple(r.polygon(p, f"{where}.polygons[{i}]") for i, p in enumerate(polys))
        )
    clash = (set(rooms) & set(locations)) | (set(rooms) & set(oneway)) | (set(locations) & set(oneway))
    if clash:
        raise r.fail("map", f"region name {sorted(clash)[0]!r} used twice (rooms, locations and oneway share one namespace)")
    return MapSpec(bounds, walls, rooms, locations, oneway, grid)


def _parse_occupancy(r: _Reader, m: dict, base_dir: Path) -> OccupancyMap:
    """map.occupancy: a Nav2 map YAML (relative to the scenario's directory), read by
    `load_occupancy`; map.unknown: what its unknown cells are (default occupied)."""
    f = m["occupancy"]
    if not isinstance(f, str) or not f:
        raise r.fail("map.occupancy", f"expected the path of a Nav2 map YAML file, got {_show(f)}")
    unknown = m.get("unknown", "occupied")
    if unknown not in ("occupied", "free"):
        raise r.fail("map.unknown", f"expected 'occupied' or 'free', got {_show(unknown)}")
    path = Path(f) if Path(f).is_absolute() else base_dir / f
    try:
        return load_occupancy(path, unknown=unknown)
    except OccupancyError as exc:
        raise r.fail("map.occupancy", str(exc)) from None


def _parse_walls(r: _Reader, m: dict):
    b = m["bounds"]
    if not isinstance(b, list) or len(b) != 4 or not all(_is_number(v) for v in b):
        raise r.fail("map.bounds", f"expected [xmin, ymin, xmax, ymax], got {_show(b)}")
    bounds = tuple(float(v) for v in b)
    if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
        raise r.fail("map.bounds", f"expected xmin < xmax and ymin < ymax, got {b}")
    walls_raw = m["walls"]
    if not isinstance(walls_raw, list) or not walls_raw:
        raise r.fail("map.walls", f"expected a non-empty list of polylines, got {_show(walls_raw)}")
    walls = tuple(r.points(w, f"map.walls[{i}]", 2) for i, w in enumerate(walls_raw))
    box = shapely.box(*bounds)
    for i, wall in enumerate(walls):
        for j, (x, y) in enumerate(wall):
            if not box.buffer(1e-9).contains(shapely.Point(x, y)):
                raise r.fail(f"map.walls[{i}][{j}]", f"point ({x}, {y}) is outside map.bounds")
    return bounds, walls


def _parse_graph(r: _Reader, value: Any, map_spec: MapSpec, robots=(), planner=None,
                 base_dir: Path = Path(".")) -> GraphSpec:
    """`graph`: nodes and edges typed in, `{geojson: path}` (a Route Server graph, with the
    map's locations joined to it), or absent: made from the map (docs/graphs.md)."""
    if value is None or isinstance(value, dict) and "geojson" in value:
        from rvspec.nav.model import roadmap

        radius = max((rb.radius for rb in robots), default=1.0)
        margin = planner.safety_margin if planner is not None else 0.0
        if value is None:
            anchors = [(rb.start[0], rb.start[1], rb.radius + margin + planner.grid_resolution) for rb in robots]
            anchors += [(*loc.center, loc.radius) for loc in map_spec.locations.values()]
            graph = roadmap.generate_graph(map_spec, radius, margin, anchors=anchors)
            if not graph.edges:
                raise r.fail("map", "no graph: given none, and the free space has no room for a route "
                             f"graph (nowhere farther than radius + planner.safety_margin = {radius + margin:g} "
                             "from the obstacles)")
        else:
            from rvspec.nav.model.route_graph import read_geojson

            g = r.mapping(value, "graph", {"geojson"})
            f = g["geojson"]
            if not isinstance(f, str) or not f:
                raise r.fail("graph.geojson", f"expected a path, got {_show(f)}")
            file = (base_dir / f) if not Path(f).is_absolute() else Path(f)
            try:
                graph = read_geojson(file)
            except GraphFileError as exc:
                raise ScenarioError(f"{r.file}: graph.geojson: {exc}") from None
            graph = dataclasses.replace(graph, origin="geojson")
        return roadmap.join_locations(graph, map_spec, roadmap.way_checker(map_spec, radius + margin))
    g = r.mapping(value, "graph", {"nodes"}, {"directed", "twoway"})
    nodes_raw = g["nodes"]
    if not isinstance(nodes_raw, dict) or not nodes_raw:
        raise r.fail("graph.nodes", f"expected a mapping of node name to [x, y] or 'location', got {_show(nodes_raw)}")
    nodes: dict[str, Point] = {}
    for k, v in nodes_raw.items():
        where = f"graph.nodes.{r.name(k, 'graph.nodes')}"
        if v == "location":
            if k not in map_spec.locations:
                raise r.fail(where, f"'location' but there is no map.locations.{k}")
            nodes[k] = map_spec.locations[k].center
        else:
            nodes[k] = r.point(v, where)
    edges: list[tuple[str, str]] = []
    for key, both in (("directed", False), ("twoway", True)):
        raw = g.get(key, []) or []
        if not isinstance(raw, list):
            raise r.fail(f"graph.{key}", f"expected a list of [from, to] pairs, got {_show(raw)}")
        for i, e in enumerate(raw):
            where = f"graph.{key}[{i}]"
            if not isinstance(e, list) or len(e) != 2 or not all(isinstance(n, str) for n in e):
                raise r.fail(where, f"expected [from, to], got {_show(e)}")
            for n in e:
                if n not in nodes:
                    raise r.fail(where, f"unknown node {n!r}")
            if e[0] == e[1]:
                raise r.fail(where, f"edge from {e[0]!r} to itself")
            pairs = [(e[0], e[1]), (e[1], e[0])] if both else [(e[0], e[1])]
            for p in pairs:
                if p in edges:
                    raise r.fail(where, f"edge {p[0]} -> {p[1]} given twice")
                edges.append(p)
    if not edges:
        raise r.fail("graph", "no edges (give graph.directed and/or graph.twoway)")
    return GraphSpec(nodes, tuple(edges))


def _parse_planner(r: _Reader, value: Any) -> PlannerSpec:
    p = dict(_PLANNER_DEFAULTS)
    given = r.mapping(value, "planner", set(), set(_PLANNER_DEFAULTS))
    p.update(given)
    grid = p["velocity_grid"]
    if not isinstance(grid, list) or len(grid) != 2:
        raise r.fail("planner.velocity_grid", f"expected [angular_steps, forward_steps], got {_show(grid)}")
    n_w = r.integer(grid[0], "planner.velocity_grid[0]", minimum=1)
    n_v = r.integer(grid[1], "planner.velocity_grid[1]", minimum=1)
    w = r.mapping(p["weights"], "planner.weights", {"speed", "goal_distance", "clearance"}, {"heading"})
    if p["goal_choice"] not in ("nearest", "plan"):
        raise r.fail("planner.goal_choice", f"expected 'nearest' or 'plan', got {_show(p['goal_choice'])}")
    if p["leg_cost"] not in ("time", "length"):
        raise r.fail("planner.leg_cost", f"expected 'time' or 'length', got {_show(p['leg_cost'])}")
    if p["score"] not in ("clearance", "robustness"):
        raise r.fail("planner.score", f"expected 'clearance' or 'robustness', got {_show(p['score'])}")
    return PlannerSpec(
        velocity_grid=(n_w, n_v),
        angular_grid_exponent=r.number(p["angular_grid_exponent"], "planner.angular_grid_exponent", positive=True),
        horizon=r.number(p["horizon"], "planner.horizon", positive=True),
        safety_margin=r.number(p["safety_margin"], "planner.safety_margin", non_negative=True),
        weight_speed=r.number(w["speed"], "planner.weights.speed", non_negative=True),
        weight_goal_distance=r.number(w["goal_distance"], "planner.weights.goal_distance", non_negative=True),
        weight_clearance=r.number(w["clearance"], "planner.weights.clearance", non_negative=True),
        weight_heading=r.number(w.get("heading", 0.0), "planner.weights.heading", non_negative=True),
        clearance_cap=r.number(p["clearance_cap"], "planner.clearance_cap", positive=True),
        waypoint_radius=r.number(p["waypoint_radius"], "planner.waypoint_radius", positive=True),
        stuck_time=r.number(p["stuck_time"], "planner.stuck_time", positive=True),
        grid_resolution=r.number(p["grid_resolution"], "planner.grid_resolution", positive=True),
        goal_choice=p["goal_choice"],
        leg_cost=p["leg_cost"],
        score=p["score"],
    )


def _parse_robots(r: _Reader, value: Any, defaults: Any, map_spec: MapSpec, planner: PlannerSpec):
    defaults = r.mapping(defaults, "robot_defaults", set(), set(_ROBOT_PARAMS))
    if not isinstance(value, list) or not value:
        raise r.fail("robots", f"expected a non-empty list of robots, got {_show(value)}")
    obstacles = MapObstacles(map_spec)
    box = shapely.box(*map_spec.bounds)
    robots: list[RobotSpec] = []
    for i, raw in enumerate(value):
        where = f"robots[{i}]"
        given = r.mapping(raw, where, {"name", "start", "mission"}, set(_ROBOT_PARAMS) | {"start_speed"})
        name = r.name(given["name"], f"{where}.name")
        if any(rb.name == name for rb in robots):
            raise r.fail(f"{where}.name", f"robot name {name!r} used twice")
        s = given["start"]
        if not isinstance(s, list) or len(s) != 3 or not all(_is_number(v) for v in s):
            raise r.fail(f"{where}.start", f"expected [x, y, heading_deg], got {_show(s)}")
        start = (float(s[0]), float(s[1]), float(s[2]) % 360.0)
        params = {}
        for key in _ROBOT_PARAMS:
            if key in given:
                params[key] = r.number(given[key], f"{where}.{key}", positive=True)
            elif key in defaults:
                params[key] = r.number(defaults[key], f"robot_defaults.{key}", positive=True)
            else:
                raise r.fail(f"{where}.{key}", f"missing (and no robot_defaults.{key})")
        mission = r.name(given["mission"], f"{where}.mission")
        start_speed = r.number(given.get("start_speed", 0.0), f"{where}.start_speed", non_negative=True)
        if start_speed > params["max_speed"]:
            raise r.fail(f"{where}.start_speed", f"exceeds max_speed {params['max_speed']}")
        robot = RobotSpec(name=name, start=start, mission=mission, start_speed=start_speed, **params)
        centre = shapely.Point(start[0], start[1])
        if not box.contains(centre):
            raise r.fail(f"{where}.start", f"({start[0]}, {start[1]}) is outside map.bounds")
        clearance = obstacles.distance_to(start[0], start[1])
        if map_spec.occupancy is not None and clearance <= 0:
            raise r.fail(f"{where}.start", f"({start[0]}, {start[1]}) is in an obstacle: an occupied (or "
                         f"unknown) cell of map.occupancy {map_spec.occupancy.path}")
        if clearance <= robot.radius + planner.safety_margin:
            raise r.fail(
                f"{where}.start",
                f"({start[0]}, {start[1]}) is {clearance:.2f} from {obstacles.what}; the robot needs more than "
                f"radius + planner.safety_margin = {robot.radius + planner.safety_margin:.2f}",
            )
        for j, other in enumerate(robots):
            gap = math.dist(start[:2], other.start[:2])
            if gap <= robot.radius + other.radius + planner.safety_margin:
                raise r.fail(f"{where}.start", f"overlaps robots[{j}] ({other.name}) at distance {gap:.2f}")
        robots.append(robot)
    return tuple(robots)


def _parse_specs(r: _Reader, value: Any, base_dir: Path, check_files: bool):
    s = r.mapping(value, "specs", {"trajectory", "route", "mission"})

    def ref(key: str, names_key: str, with_titles: bool = False) -> SpecRef:
        where = f"specs.{key}"
        d = r.mapping(s[key], where, {"file", names_key}, {"titles"} if with_titles else set())
        f = d["file"]
        if not isinstance(f, str) or not f:
            raise r.fail(f"{where}.file", f"expected a path, got {_show(f)}")
        file = (base_dir / f) if not Path(f).is_absolute() else Path(f)
        if check_files and not file.is_file():
            raise r.fail(f"{where}.file", f"no such file {str(file)!r}")
        names = r.names(d[names_key], f"{where}.{names_key}")
        titles = {}
        if with_titles and "titles" in d:
            t = r.mapping(d["titles"], f"{where}.titles", set(), set(names))
            for k, v in t.items():
                if not isinstance(v, str):
                    raise r.fail(f"{where}.titles.{k}", f"expected a string, got {_show(v)}")
                titles[k] = v
        return SpecRef(file, names, titles)

    return ref("trajectory", "properties"), ref("route", "properties"), ref("mission", "missions", True)


def _check_budgets(r: _Reader, map_spec: MapSpec, planner: PlannerSpec, simulation: SimulationSpec):
    """Sizes the numbers imply (arrays the planner allocates), bounded before any is allocated."""
    steps = planner.horizon / simulation.time_step
    if steps > MAX_HORIZON_STEPS:
        raise r.fail("planner.horizon", f"{planner.horizon:g} s is {steps:.3g} steps of simulation.time_step "
                     f"{simulation.time_step:g}; at most {MAX_HORIZON_STEPS} steps")
    n_w, n_v = planner.velocity_grid
    points = n_w * n_v * max(1, round(steps))
    if points > MAX_ROLLOUT_POINTS:
        raise r.fail("planner.velocity_grid", f"{n_w} x {n_v} commands over {round(steps)} horizon steps are "
                     f"{points:.3g} rollout points; at most {MAX_ROLLOUT_POINTS}")
    xmin, ymin, xmax, ymax = map_spec.bounds
    res = planner.grid_resolution
    cells = ((xmax - xmin) / res + 1) * ((ymax - ymin) / res + 1)
    if not cells <= MAX_GRID_CELLS:
        raise r.fail("planner.grid_resolution", f"{res:g} over map.bounds {xmax - xmin:g} x {ymax - ymin:g} "
                     f"is {cells:.3g} grid cells per distance field; at most {MAX_GRID_CELLS}")


def _check_places(r: _Reader, map_spec: MapSpec, graph: GraphSpec, robots, planner: PlannerSpec) -> None:
    """What the schema alone does not catch: graph nodes and locations off the map, locations
    no robot fits in, robot starts walled in (inside a solid obstacle or a closed room with
    no graph node), and locations a robot cannot get to over the graph.

    Free space is the grid of `planner.grid_resolution` cells whose centres are farther than
    the largest robot radius plus `planner.safety_margin` from every wall, 8-connected."""
    import networkx as nx
    import numpy as np
    from scipy import ndimage

    x0, y0, x1, y1 = map_spec.bounds
    box = shapely.box(*map_spec.bounds)
    for n, loc in map_spec.locations.items():
        if not box.contains(shapely.Point(*loc.center)):
            raise r.fail(f"map.locations.{n}.center", f"{list(loc.center)} is outside map.bounds")
    for n, (x, y) in graph.nodes.items():
        if not box.contains(shapely.Point(x, y)):
            raise r.fail(f"graph.nodes.{n}", f"({x}, {y}) is outside map.bounds")
    clearance = max(rb.radius for rb in robots) + planner.safety_margin
    res = planner.grid_resolution
    xs = x0 + (np.arange(int(math.ceil((x1 - x0) / res))) + 0.5) * res
    ys = y0 + (np.arange(int(math.ceil((y1 - y0) / res))) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    obstacles = MapObstacles(map_spec)
    free = np.zeros(gx.shape, dtype=bool)
    for k in range(0, gx.shape[0], 64):  # in bands: (cells, segments) temporaries stay small
        free[k:k + 64] = obstacles.distance(gx[k:k + 64], gy[k:k + 64]) > clearance
    parts, _ = ndimage.label(free, structure=np.ones((3, 3)))

    def part_near(x: float, y: float, reach: float) -> set[int]:
        # only the window of cells within reach (the same cells as over the whole grid: a
        # graph of thousands of nodes costs thousands of windows, not of grids)
        i0, i1 = np.searchsorted(ys, y - reach), np.searchsorted(ys, y + reach, side="right")
        j0, j1 = np.searchsorted(xs, x - reach), np.searchsorted(xs, x + reach, side="right")
        wx, wy = gx[i0:i1, j0:j1], gy[i0:i1, j0:j1]
        near = (wx - x) ** 2 + (wy - y) ** 2 <= reach * reach
        return set(np.unique(parts[i0:i1, j0:j1][near & free[i0:i1, j0:j1]]).tolist())

    radius = max(rb.radius for rb in robots)
    for n, loc in map_spec.locations.items():
        # a location is a place a robot goes to: one centred on a wall (or in an obstacle)
        # would be entered from both sides of it, or only brushed past
        gap = float(obstacles.distance(np.array([loc.center[0]]), np.array([loc.center[1]]))[0])
        if gap <= radius:
            raise r.fail(f"map.locations.{n}.center", f"{list(loc.center)} is {gap:.3g} from "
                         f"{obstacles.plural}: a robot (radius {radius:g}) cannot stand at it; "
                         "move the location off the obstacle")
    loc_parts = {}
    for n, loc in map_spec.locations.items():
        loc_parts[n] = part_near(*loc.center, loc.radius)
        if not loc_parts[n]:
            raise r.fail(f"map.locations.{n}", f"no point of it is farther than the robot radius + "
                         f"planner.safety_margin ({clearance:g}) from {obstacles.plural}: no robot can get into it")
    node_parts = {n: part_near(x, y, max(2 * res, clearance)) for n, (x, y) in graph.nodes.items()}
    g = nx.DiGraph(list(graph.edges))
    for i, rb in enumerate(robots):
        here = part_near(rb.start[0], rb.start[1], clearance)
        same_part = [n for n, p in node_parts.items() if p & here]
        # where it joins the graph: the nodes of its free space it sees (or the nearest one)
        starts = [n for n in same_part if not obstacles.blocks(rb.start[:2], graph.nodes[n])]
        if same_part and not starts:
            starts = [min(same_part, key=lambda n: math.dist(rb.start[:2], graph.nodes[n]))]
        if not starts:
            raise r.fail(f"robots[{i}].start", f"({rb.start[0]}, {rb.start[1]}) is walled in: no graph "
                         "node can be reached from it (inside a solid obstacle or a closed room)")
        # everything reachable from any of the starts: one search from them all (the union
        # of their descendants, without a search per start)
        reachable = set(starts)
        stack = [n for n in starts if n in g]
        while stack:
            for v in g.successors(stack.pop()):
                if v not in reachable:
                    reachable.add(v)
                    stack.append(v)
        for n in map_spec.locations:
            if n in graph.nodes and n not in reachable:
                raise r.fail(f"map.locations.{n}", f"unreachable for robots[{i}] ({rb.name}): no path "
                             f"over the graph from where it starts ({', '.join(sorted(starts)[:3])})")


class MapObstacles:
    """What the scenario checks ask of a map's obstacles, for walls and grids alike: distances
    (to the walls, or the grid's conservative bound, `GridObstacles`) and whether a straight
    line is blocked."""

    def __init__(self, map_spec: MapSpec):
        import numpy as np

        from rvspec.nav.model.geometry import SegmentSet
        from rvspec.nav.model.occupancy import obstacles

        self.grid = map_spec.occupancy
        if self.grid is not None:
            self.what = "an occupied cell"
            self.plural = "the occupied cells"
            self.cells = obstacles(self.grid)
            self.distance = self.cells.distance
            self.distance_to = self.cells.distance_to
        else:
            self.what = "a wall"
            self.plural = "the walls"
            segs = [(a[0], a[1], b[0], b[1]) for w in map_spec.walls for a, b in zip(w[:-1], w[1:], strict=True)
                    if a != b]
            walls = SegmentSet(np.array(segs))
            self.distance = walls.distance
            self.distance_to = walls.distance_to
            self.lines = shapely.MultiLineString([list(w) for w in map_spec.walls])

    def blocks(self, a: Point, b: Point) -> bool:
        """Whether the straight line a-b meets a wall (or may meet an occupied cell)."""
        if self.grid is not None:
            import numpy as np

            return bool(self.cells.crosses(np.array([a[0]]), np.array([a[1]]), b)[0])
        return shapely.LineString([a, b]).intersects(self.lines)


# the planner keys that are lengths (the rest are counts, weights, times or exponents)
_PLANNER_LENGTHS = ("safety_margin", "clearance_cap", "waypoint_radius", "grid_resolution")


def scale_lengths(data: dict, factor: float) -> dict:
    """A copy of raw scenario data (the YAML mapping) with every length multiplied by
    `factor`: map coordinates and radii, graph nodes, robot starts, radii, speeds and
    accelerations, the start jitter's distance and the planner's length keys. Times and
    angles stay. E.g. 0.1 turns the office from decimetres into metres."""
    import copy

    d = copy.deepcopy(data)
    if "occupancy" in (d.get("map") or {}):
        raise ValueError("a grid map's lengths are its own (map.occupancy's resolution): not scaled")

    def pts(ps):
        return [[x * factor, y * factor] for x, y in ps]

    m = d["map"]
    m["bounds"] = [v * factor for v in m["bounds"]]
    m["walls"] = [pts(w) for w in m["walls"]]
    m["rooms"] = {k: pts(p) for k, p in (m.get("rooms") or {}).items()}
    m["locations"] = {k: {"center": pts([v["center"]])[0], "radius": v["radius"] * factor}
                      for k, v in (m.get("locations") or {}).items()}
    for ow in (m.get("oneway") or {}).values():
        ow["polygons"] = [pts(p) for p in ow["polygons"]]
    graph = d.get("graph")
    if isinstance(graph, dict) and "nodes" in graph:  # a GeoJSON or generated graph: the map's unit
        graph["nodes"] = {k: v if v == "location" else pts([v])[0] for k, v in graph["nodes"].items()}
    length_keys = ("radius", "max_speed", "max_accel", "start_speed")
    for r in [*d["robots"], d.get("robot_defaults") or {}]:
        if "start" in r:
            r["start"] = [r["start"][0] * factor, r["start"][1] * factor, r["start"][2]]
        for k in length_keys:
            if k in r:
                r[k] *= factor
    jitter = (d.get("simulation") or {}).get("start_jitter")
    if isinstance(jitter, dict) and "position" in jitter:
        jitter["position"] *= factor
    planner = d.setdefault("planner", {})
    for k in _PLANNER_LENGTHS:
        planner[k] = planner.get(k, _PLANNER_DEFAULTS[k]) * factor
    return d
