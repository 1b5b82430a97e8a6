"""Sweeps: one scenario run over many seeds and parameter values, for ``rvspec sweep``.

A sweep is the cartesian product of seeds and ``--set KEY=V1,V2`` values. Each run is the
scenario's raw YAML with the overrides applied (dotted keys, list indices as numbers:
``planner.safety_margin``, ``robots.0.start``; ``robots=N`` keeps the first N robots),
validated like the scenario file itself, written to ``DIR/<run-id>/scenario.yaml`` (spec paths
made absolute so they resolve as in the original file) and simulated there by
``rvspec.nav.sim.simulate.run_scenario``. Runs go to a process pool of the standard library or to a
Dask cluster; this module schedules nothing itself.

A run that completes writes ``done.json`` last: re-running the same sweep skips runs whose
``done.json`` has the same fingerprint (scenario text after overrides, and duration). A run that
fails or exceeds ``--timeout`` is recorded with its error and does not stop the others.

Stalls are derived from each run's ``events.jsonl``: ``stuck_events`` counts the planner's
``stuck`` events (no progress for ``planner.stuck_time``), ``longest_without_reaching`` is the
longest stretch of simulated time in which the robot reached no location (from the start, between
two ``reached`` events, or to the end of the run).
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import os
import re
import subprocess
import sys
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rvspec.nav.model.scenario import ScenarioError, parse_scenario

# per-robot fields of metrics.json, in this order first (any others the simulator adds follow)
METRIC_FIELDS = ("mission", "rounds", "locations_reached", "distance", "min_wall_clearance",
                 "min_robot_distance", "violations", "brakes", "brake_steps")
STALL_FIELDS = ("stuck_events", "longest_without_reaching")
RUN_FIELDS = ("wall_time", "realtime_factor", "status", "error")
MARKER = "done.json"
_CHILD_RESULT = "result.tmp.json"  # what a run in its own interpreter hands back


class SweepError(Exception):
    """Bad sweep arguments (seeds, --set, output directory): exit status 2."""


# ---------------------------------------------------------------- arguments


def parse_seeds(text: str) -> list[int]:
    """``0-99``, ``3``, ``0,5,10-12`` -> the seeds in order, without repeats."""
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise SweepError(f"--seeds: expected seeds such as 0-99 or 1,4,7-9, got {text!r}")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise SweepError(f"--seeds: empty range {part.strip()!r}")
        seeds.extend(s for s in range(lo, hi + 1) if s not in seeds)
    return seeds


def split_top_level(text: str) -> list[str]:
    """Split at commas outside brackets, braces and quotes: ``[1,2],[3,4]`` is two items."""
    items, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return items


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` -> (KEY, [values]); each value is read as YAML (``0.2``, ``[1, 2]``)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.(\d+|[A-Za-z_][A-Za-z0-9_]*))*", key):
        raise SweepError(f"--set: expected KEY=V1,V2,... with a dotted KEY, got {text!r}")
    out = []
    for item in split_top_level(values):
        if not item.strip():
            raise SweepError(f"--set {key}: empty value in {values!r}")
        try:
            out.append(yaml.safe_load(item))
        except yaml.YAMLError as e:
            raise SweepError(f"--set {key}: cannot read {item.strip()!r}: {e}") from None
    return key, out


def apply_override(data: dict, key: str, value: Any) -> None:
    """Set a dotted KEY in the raw scenario mapping. ``robots=N`` (an integer) keeps the first
    N robots. Missing mapping keys are created (validation then names unknown ones)."""
    if key == "robots" and isinstance(value, int) and not isinstance(value, bool):
        robots = data.get("robots")
        if not isinstance(robots, list) or not 1 <= value <= len(robots):
            n = len(robots) if isinstance(robots, list) else 0
            raise SweepError(f"--set robots={value}: the scenario has {n} robots")
        data["robots"] = robots[:value]
        return
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts):
        where = ".".join(parts[: depth + 1])
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise SweepError(f"--set {key}: {where}: no item {part} in a list of {len(node)}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise SweepError(f"--set {key}: {'.'.join(parts[:depth]) or 'the scenario'} "
                             f"is {type(node).__name__}, not a mapping or a list")


def format_value(value: Any) -> str:
    """A value as it appears in run ids and runs.csv: compact, YAML-like."""
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


def run_id(seed: int, settings: Iterable[tuple[str, Any]]) -> str:
    """``seed=3,planner.safety_margin=0.2``, made safe as a file name."""
    text = ",".join([f"seed={seed}"] + [f"{k}={format_value(v)}" for k, v in settings])
    return re.sub(r"[^A-Za-z0-9._=,+\[\]-]", "_", text)


# ---------------------------------------------------------------- the runs


@dataclass(frozen=True)
class Run:
    """One run of a sweep: what to simulate and where."""

    run_id: str
    seed: int
    settings: tuple[tuple[str, Any], ...]
    scenario_text: str  # the overridden scenario, spec paths absolute
    duration: float | None
    out_dir: str
    timeout: float | None = None

    @property
    def fingerprint(self) -> str:
        h = hashlib.sha256(self.scenario_text.encode())
        h.update(repr(None if self.duration is None else float(self.duration)).encode())
        return h.hexdigest()[:16]


@dataclass
class RunResult:
    run: Run
    status: str  # ok, error, timeout, skipped (complete from an earlier sweep)
    error: str = ""
    metrics: dict = field(default_factory=dict)
    stalls: dict = field(default_factory=dict)  # robot -> STALL_FIELDS


def _absolute_spec_paths(data: dict, base_dir: Path) -> None:
    """Spec paths in a scenario are relative to its file: make them absolute, so the copy in
    the run's directory reads the same specs."""
    specs = data.get("specs")
    if not isinstance(specs, dict):
        return
    for ref in specs.values():
        if isinstance(ref, dict) and isinstance(ref.get("file"), str) and ref["file"]:
            if not Path(ref["file"]).is_absolute():
                ref["file"] = str((base_dir / ref["file"]).resolve())


def plan_runs(scenario: str, seeds: list[int] | None, sets: list[tuple[str, list[Any]]],
              duration: float | None, out: str, timeout: float | None = None) -> list[Run]:
    """Every run of the sweep, each validated like a scenario file (errors name the run and the
    key path). ``seeds`` None keeps the scenario's own seed."""
    path = Path(scenario)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ScenarioError(f"{scenario}: cannot read: {e.strerror or e}") from None
    except yaml.YAMLError:  # the scenario reader words it with the line and column
        from rvspec.nav.model.scenario import load_scenario

        load_scenario(scenario)
        raise
    parse_scenario(raw, file=scenario, base_dir=path.parent)  # the file itself first
    keys = [k for k, _ in sets]
    for k in keys:
        if keys.count(k) > 1:
            raise SweepError(f"--set {k} given twice")
        if k == "simulation.seed" or k.startswith("simulation.seed."):
            raise SweepError("--set simulation.seed: give seeds with --seeds")
    if seeds is None:
        seed = raw.get("simulation", {}).get("seed") if isinstance(raw, dict) else None
        seeds = [seed if isinstance(seed, int) else 0]
    runs, ids = [], set()
    for seed, values in itertools.product(seeds, itertools.product(*(v for _, v in sets))):
        settings = tuple(zip(keys, values, strict=True))
        data = copy.deepcopy(raw)
        if isinstance(data.get("simulation"), dict):
            data["simulation"]["seed"] = seed
        for k, v in settings:
            apply_override(data, k, v)
        rid = run_id(seed, settings)
        if rid in ids:  # two values that read the same once made safe as a file name
            rid += "," + hashlib.sha256(repr(settings).encode()).hexdigest()[:6]
        ids.add(rid)
        parse_scenario(data, file=f"{scenario} [{rid}]", base_dir=path.parent)
        _absolute_spec_paths(data, path.parent.resolve())
        text = yaml.safe_dump(data, sort_keys=False)
        runs.append(Run(rid, seed, settings, text, duration, str(Path(out) / rid), timeout))
    return runs


def stalls_from_events(events_path: Path, robots: Iterable[str], end_time: float) -> dict:
    """Per robot: the count of ``stuck`` events and the longest simulated time without
    reaching a location (see the module docstring)."""
    stuck = dict.fromkeys(robots, 0)
    last_reach = dict.fromkeys(robots, 0.0)
    longest = dict.fromkeys(robots, 0.0)
    with open(events_path) as f:
        for line in f:
            e = json.loads(line)
            robot = e.get("robot")
            if robot not in stuck:
                continue
            if e.get("event") == "stuck":
                stuck[robot] += 1
            elif e.get("event") == "reached":
                t = float(e["time"])
                longest[robot] = max(longest[robot], t - last_reach[robot])
                last_reach[robot] = t
    return {r: {"stuck_events": stuck[r],
                "longest_without_reaching": round(max(longest[r], end_time - last_reach[r]), 6)}
            for r in stuck}


def simulate_run(out_dir: str | Path, duration: float | None) -> dict:
    """Simulate the scenario.yaml in a run's directory there; returns the marker's content."""
    from rvspec.nav.sim.simulate import run_scenario

    out = Path(out_dir)
    metrics = run_scenario(out / "scenario.yaml", duration=duration, out_dir=out, progress=False)
    stalls = stalls_from_events(out / "events.jsonl", metrics["robots"],
                                float(metrics.get("simulated_time", 0.0)))
    return {"metrics": metrics, "stalls": stalls}


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def execute_run(run: Run) -> RunResult:
    """Run one sweep run (in a pool worker or on a Dask worker): never raises; a failure or a
    timeout is the result's status and error."""
    out = Path(run.out_dir)
    marker = out / MARKER
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "error.txt").unlink(missing_ok=True)
        marker.unlink(missing_ok=True)
        (out / "scenario.yaml").write_text(run.scenario_text, encoding="utf-8")
        if run.timeout is None:
            done = simulate_run(out, run.duration)
        else:
            # a separate interpreter, so that a run past its time can be killed
            cmd = [sys.executable, "-m", "rvspec.sweep", str(out)]
            if run.duration is not None:
                cmd.append(repr(run.duration))
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=run.timeout)
            if proc.returncode != 0:
                tail = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])
                raise RuntimeError(tail[-1])
            done = json.loads((out / _CHILD_RESULT).read_text())
            (out / _CHILD_RESULT).unlink()
    except subprocess.TimeoutExpired:
        error = f"timed out after {run.timeout:g} s"
        (out / "error.txt").write_text(error + "\n")
        return RunResult(run, "timeout", error)
    except Exception as e:  # noqa: BLE001 - a failed run is a result, not the end of the sweep
        error = f"{type(e).__name__}: {e}" if not isinstance(e, RuntimeError) else str(e)
        try:
            (out / "error.txt").write_text(traceback.format_exc())
        except OSError:
            pass
        return RunResult(run, "error", error)
    done.update(run_id=run.run_id, fingerprint=run.fingerprint)
    _write_atomic(marker, json.dumps(done, indent=1) + "\n")  # last: the run is complete
    return RunResult(run, "ok", metrics=done["metrics"], stalls=done["stalls"])


def completed(run: Run) -> RunResult | None:
    """The result of an earlier sweep's identical run, if it completed."""
    try:
        done = json.loads((Path(run.out_dir) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if done.get("fingerprint") != run.fingerprint:
        return None
    return RunResult(run, "skipped", metrics=done["metrics"], stalls=done["stalls"])


# ---------------------------------------------------------------- executing


def run_all(runs: list[Run], executor: str = "process", workers: int | None = None,
            scheduler: str | None = None,
            on_result: Callable[[RunResult], None] = lambda r: None,
            tls=None) -> list[RunResult]:
    """Execute runs on a process pool or a Dask cluster (`rvspec.sweep.parallel`); results in the
    order of ``runs``, ``on_result`` called as each completes."""
    from rvspec.sweep.parallel import ExecutorError, run_tasks

    results: list[RunResult | None] = [None] * len(runs)
    try:
        for i, result in run_tasks(execute_run, runs, executor, workers, scheduler, tls):
            results[i] = result
            on_result(result)
    except ExecutorError as e:
        raise SweepError(str(e)) from None
    return results


# ---------------------------------------------------------------- outputs


def rows(results: list[RunResult]) -> tuple[list[str], list[dict]]:
    """runs.csv: one row per run and robot (one row for a run without metrics)."""
    set_keys: list[str] = []
    extra: list[str] = []
    for res in results:
        for k, _ in res.run.settings:
            if k not in set_keys:
                set_keys.append(k)
        for m in res.metrics.get("robots", {}).values():
            # the simulator's own metrics may name a stall field too (stuck_events): one column
            extra.extend(k for k in m if k not in METRIC_FIELDS and k not in STALL_FIELDS and k not in extra)
    header = (["run_id", "seed"] + set_keys + ["robot"] + list(METRIC_FIELDS) + extra
              + list(STALL_FIELDS) + list(RUN_FIELDS))
    out = []
    for res in results:
        base = {"run_id": res.run.run_id, "seed": res.run.seed,
                **{k: format_value(v) for k, v in res.run.settings},
                "wall_time": res.metrics.get("wall_time", ""),
                "realtime_factor": res.metrics.get("realtime_factor", ""),
                "status": "ok" if res.status == "skipped" else res.status, "error": res.error}
        robots = res.metrics.get("robots", {})
        if not robots:
            out.append(base)
        for name, m in robots.items():
            out.append({**base, "robot": name, **m, **res.stalls.get(name, {})})
    return header, out


def write_csv(path: Path, results: list[RunResult]) -> None:
    header, table = rows(results)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, header, restval="")
        w.writeheader()
        w.writerows(table)
    os.replace(tmp, path)


def sweep_groups(results: list[RunResult]) -> list[tuple[str, list[RunResult]]]:
    """The runs grouped by their swept values (every ``--set`` key but the seed), in the
    order the values were given: (label such as ``planner.goal_choice=plan``, runs)."""
    groups: dict[str, list[RunResult]] = {}
    for r in results:
        # the label is the key: a swept value may be a mapping or a list (not hashable)
        label = ", ".join(f"{k}={format_value(v)}" for k, v in r.run.settings) or "all runs"
        groups.setdefault(label, []).append(r)
    return list(groups.items())


def plot_summary(path: Path, results: list[RunResult]) -> None:
    """summary.png: per robot, side by side for each combination of swept values (one colour
    each), rounds as counts (a disc per rounds value, its area and number the runs that made
    it), and the spread over runs of the minimum clearances (to walls and to other robots),
    stalls (longest time without reaching a location, stuck events) and steps braking."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    ok = [r for r in results if r.metrics.get("robots")]
    robots = list(dict.fromkeys(n for r in ok for n in r.metrics["robots"]))
    groups = [(label, [r for r in runs if r.metrics.get("robots")]) for label, runs in sweep_groups(results)]
    groups = [(label, runs) for label, runs in groups if runs]
    colours = [plt.get_cmap("tab10")(k % 10) for k in range(len(groups))]
    width = 0.8 / max(1, len(groups))  # each group's share of a robot's slot
    panels = [("rounds", "rounds completed (runs per value)"), ("min_wall_clearance", "min. clearance to walls"),
              ("min_robot_distance", "min. distance to other robots"),
              ("longest_without_reaching", "stall: longest time without\nreaching a location (s)"),
              ("stuck_events", "stall: 'stuck' events"), ("brake_steps", "steps braking")]
    fig, grid = plt.subplots(2, 3, figsize=(max(12, 1.2 * len(robots) * max(1, len(groups)) + 4), 7.5))

    def values(runs, name, key):
        vals = []
        for r in runs:
            src = r.stalls if key in STALL_FIELDS else r.metrics["robots"]
            v = src.get(name, {}).get(key)
            if isinstance(v, (int, float)) and v == v and abs(v) != float("inf"):
                vals.append(float(v))
        return vals

    for ax, (key, title) in zip(grid.flat, panels, strict=True):
        for i, name in enumerate(robots, 1):
            for g, ((_, runs), colour) in enumerate(zip(groups, colours, strict=True)):
                x = i - 0.4 + width * (g + 0.5)
                vals = values(runs, name, key)
                if not vals:
                    continue
                if key == "rounds":
                    counts: dict[float, int] = {}
                    for v in vals:
                        counts[v] = counts.get(v, 0) + 1
                    for v, c in sorted(counts.items()):
                        ax.scatter([x], [v], s=30 + 200 * c / len(vals), color=colour, alpha=0.8, zorder=3)
                        ax.annotate(str(c), (x, v), xytext=(0, 0), textcoords="offset points", ha="center",
                                    va="center", fontsize=6, color="white", zorder=4)
                    continue
                # a deterministic spread of the points in the group's share, so equal values stay visible
                xs = [x + 0.6 * width * ((j * 0.618) % 1 - 0.5) for j in range(len(vals))]
                ax.scatter(xs, vals, s=10, color=colour, alpha=0.6, zorder=3)
                ax.hlines(sorted(vals)[len(vals) // 2], x - 0.4 * width, x + 0.4 * width, color=colour,
                          linewidth=2, zorder=4)
        ax.set_xticks(range(1, len(robots) + 1), robots)
        ax.set_xlim(0.5, max(1, len(robots)) + 0.5)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if key == "rounds":
            ax.yaxis.get_major_locator().set_params(integer=True)
    failed = len(results) - len(ok)
    fig.suptitle(f"{len(ok)} runs" + (f" ({failed} failed)" if failed else "")
                 + ("; bars: medians" if ok else ""), fontsize=11)
    if len(groups) > 1:
        handles = [Line2D([], [], marker="o", linestyle="", color=c, label=f"{label} ({len(runs)} runs)")
                   for (label, runs), c in zip(groups, colours, strict=True)]
        fig.legend(handles=handles, loc="lower center", ncol=min(4, len(groups)), fontsize=9, frameon=False)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
    else:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def child_main() -> None:
    """One run in its own interpreter: ``python -m rvspec.sweep DIR [DURATION]``."""
    run_dir = Path(sys.argv[1])
    done = simulate_run(run_dir, float(sys.argv[2]) if len(sys.argv) > 2 else None)
    (run_dir / _CHILD_RESULT).write_text(json.dumps(done))
