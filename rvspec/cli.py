"""The ``rvspec`` command line: compile, check, lint, simulate, map, sweep.

Exit status: 0 all properties hold, 1 a violation (for lint: a finding), 2 bad
input (spec, trace, route or scenario), 3 an internal error. Bad input is reported as
``file:line:col: error: ...`` and never as a traceback.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import traceback
from pathlib import Path

import click

from rvspec import __version__
from rvspec.errors import RvspecError

EXIT_VIOLATION, EXIT_BAD_INPUT, EXIT_INTERNAL = 1, 2, 3
EXIT_BROKEN_PIPE = 128 + 13  # as a command killed by SIGPIPE


def _exit_on_broken_pipe() -> None:
    """The reader of the output went away (``| head -1``, ``| true``): stop quietly, as
    other command-line tools do. Python flushes stdout and stderr again at exit; pointing
    them at /dev/null keeps that flush from printing "Exception ignored ... BrokenPipe"."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError, AttributeError):  # not a real file (a test's capture)
            pass
    sys.exit(EXIT_BROKEN_PIPE)


def _fail(e: Exception) -> None:
    click.echo(e.format() if isinstance(e, RvspecError) else str(e), err=True)
    sys.exit(EXIT_BAD_INPUT)


def _input_errors() -> tuple[type[Exception], ...]:
    # A ScenarioError exists only once rvspec.nav.model.scenario has been imported: importing it
    # here otherwise would load the navigation stack (scipy, shapely, ...) for nothing.
    scenario = sys.modules.get("rvspec.nav.model.scenario")
    if scenario is None:
        return (RvspecError,)
    return (RvspecError, scenario.ScenarioError)


class _Group(click.Group):
    """Turns every error into a message and an exit status."""

    def invoke(self, ctx):
        try:
            return self._invoke_reporting(ctx)
        except BrokenPipeError:  # also while reporting an error on a closed stderr
            _exit_on_broken_pipe()

    def _invoke_reporting(self, ctx):
        try:
            return super().invoke(ctx)
        except BrokenPipeError:
            raise
        except _input_errors() as e:
            _fail(e)
        except click.exceptions.Exit:
            raise
        except (click.ClickException, click.Abort, SystemExit):
            raise
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
        except Exception as e:  # noqa: BLE001 - the last line of defence
            if ctx.obj and ctx.obj.get("debug"):
                traceback.print_exc()
            click.echo(f"rvspec: internal error: {type(e).__name__}: {e} "
                       "(run with --debug for the traceback, and please report it)", err=True)
            sys.exit(EXIT_INTERNAL)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="rvspec")
@click.option("--debug", is_flag=True, hidden=True, help="Show tracebacks of internal errors.")
@click.pass_context
def main(ctx, debug):
    """Formal specifications compiled into runtime monitors for robot navigation."""
    ctx.obj = {"debug": debug}


def _tls_options(command):
    """--tls-ca-file, --tls-cert, --tls-key: TLS to a Dask --scheduler."""
    for name, what in (("--tls-key", "this client's private key"),
                       ("--tls-cert", "this client's certificate"),
                       ("--tls-ca-file", "the CA that signed the cluster's certificates")):
        command = click.option(name, metavar="FILE", type=click.Path(exists=True,
                               dir_okay=False), help=f"With --scheduler: TLS, {what} (PEM); "
                               "give all three.")(command)
    return command


def _tls(scheduler, executor, ca_file, cert, key):
    """The TLS files for a Dask scheduler, all three or none."""
    given = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    if not any(given.values()):
        return None
    missing = [k for k, v in given.items() if not v]
    if missing:
        raise click.BadParameter(f"TLS needs all three files: give {' and '.join(missing)} "
                                 "too", param_hint=missing[0])
    if not scheduler or executor != "dask":
        raise click.BadParameter("TLS files are for connecting to a --scheduler with "
                                 "--executor dask", param_hint="--tls-ca-file")
    from rvspec.sweep.parallel import TlsFiles

    return TlsFiles(ca_file, cert, key)


def module_name(spec_path: str) -> str:
    stem = re.sub(r"\W", "_", Path(spec_path).stem)
    if not stem or stem[0].isdigit():
        stem = "spec_" + stem
    return stem + "_monitor"


@main.command()
@click.argument("specs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_dir", default=".", show_default=True,
              type=click.Path(file_okay=False), help="Directory for the generated modules.")
@click.option("--explain", is_flag=True, help="Give the Monitor an explain(name) method: a "
              "proof of a property's verdict at the last step.")
@click.option("--robustness", is_flag=True, help="Also compute the properties' robustness "
              "(Monitor.robustness, batch_robustness; docs/robustness.md).")
def compile(specs, out_dir, explain, robustness):
    """Compile each SPEC file into a standalone monitor module SPEC_monitor.py."""
    from rvspec.codegen.compile import compile_file

    out = Path(out_dir)
    sources = [(spec, compile_file(spec, explain=explain, robustness=robustness))
               for spec in specs]  # errors first
    _refuse_shared_targets(specs, out)
    for spec, source in sources:
        target = out / (module_name(spec) + ".py")
        try:
            out.mkdir(parents=True, exist_ok=True)
            target.write_text(source, encoding="utf-8")
        except OSError as e:
            raise RvspecError(f"cannot write the module: {e.strerror}", str(target)) from None
        click.echo(f"{spec} -> {target}")


def _refuse_shared_targets(specs, out: Path) -> None:
    """Two specs whose modules would have one name (a-b.rv and a_b.rv): an
    error before anything is written, rather than one module overwriting the other."""
    seen: dict[str, str] = {}
    for spec in specs:
        name = module_name(spec)
        first = seen.setdefault(name, spec)
        if Path(first).resolve() != Path(spec).resolve():
            raise RvspecError(f"{first} and {spec} would both be compiled to "
                              f"{out / (name + '.py')}: rename one, or compile them into "
                              "different directories with -o", spec)


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--trace", "trace_path", metavar="FILE",
              help="Trace to check: JSON Lines, CSV, MonPoly or DejaVu log; '-' for stdin.")
@click.option("--route", metavar="N1,N2,...", help="Check a route: one step {visit: {Ni}} per node.")
@click.option("--input-format", "input_format", type=click.Choice(
    ["jsonl", "csv", "monpoly", "dejavu"]), help="Trace format (default: from the extension).")
@click.option("--property", "-p", "properties", multiple=True,
              help="Check only this property or mission (repeatable).")
@click.option("--goals", is_flag=True, help="Print each mission's sequence of goals.")
@click.option("--format", "out_format", type=click.Choice(["text", "json"]), default="text",
              show_default=True)
@click.option("--exact", is_flag=True,
              help="Read CSV and JSON Lines line by line, not by the columnar fast path.")
@click.option("--stats", is_flag=True,
              help="Print on stderr how the trace was read: blocks and lines by reader, and "
              "why each block the fast path left to the exact reader went there.")
@click.option("--map", "map_path", metavar="FILE",
              help="ROS bag / MCAP traces: which topic and field gives each signal (YAML).")
@click.option("--scenario", "scenario_path", metavar="FILE",
              help="ROS bag / MCAP traces: label the mapped pose with this scenario's map.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Check the trace in this many slices in parallel, by the value of the "
              "properties' top-level forall variable (same report).")
@click.option("--executor", type=click.Choice(["process", "dask"]), default="process",
              show_default=True, help="With --jobs: a local process pool, or a Dask cluster.")
@click.option("--scheduler", metavar="ADDRESS", help="With --executor dask: the scheduler "
              "to connect to (default: a local cluster). It runs the code rvspec sends: "
              "see docs/security.md.")
@_tls_options
@click.option("--all", "every", is_flag=True,
              help="List every interval of steps on which each property is violated.")
@click.option("--explain", is_flag=True, help="A proof of each reported violation: the "
              "formula's parts, the steps and the trace values that make it false.")
@click.option("--strict", is_flag=True, help="With declared inputs: refuse every trace key "
              "the spec does not declare (by default only likely typos are refused).")
@click.option("--robustness", is_flag=True, help="Report each property's robustness: its "
              "minimum over the trace, where, and its final value (docs/robustness.md).")
@click.option("--robustness-csv", "robustness_csv", metavar="FILE",
              type=click.Path(dir_okay=False), help="Write every step's robustness of each "
              "property to FILE (CSV; implies --robustness).")
def check(spec, trace_path, route, input_format, properties, goals, out_format, exact,
          stats, map_path, scenario_path, jobs, executor, scheduler, tls_ca_file, tls_cert,
          tls_key, every, explain, strict, robustness, robustness_csv):
    """Check a trace or a route against the properties and missions of SPEC."""
    from rvspec.check.cache import load_spec_cached as load_spec
    from rvspec.check.run import run_check
    from rvspec.check.traces import Schema, read_trace, route_trace
    from rvspec.errors import TraceError

    if (trace_path is None) == (route is None):
        raise TraceError("give exactly one of --trace FILE and --route N1,N2,...")
    robustness = robustness or robustness_csv is not None
    if robustness and (jobs > 1 or every or explain):
        raise TraceError("--robustness checks the trace in one piece, on its own: not with "
                         "--jobs, --all or --explain")
    if jobs > 1 and (route is not None or goals or map_path or scenario_path or every
                     or explain):
        raise TraceError("--jobs slices a trace file: not with --route, --goals, --map, "
                         "--scenario, --all or --explain")
    tls = _tls(scheduler, executor, tls_ca_file, tls_cert, tls_key)
    if jobs > 1:
        from rvspec.check.slicing import check_sliced
        from rvspec.sweep.parallel import ExecutorError

        def fallback(reason):
            click.echo(f"note: checking without slices: {reason}", err=True)

        try:
            report = check_sliced(spec, trace_path, input_format, properties, jobs, executor,
                                  scheduler, fallback, tls)
        except ExecutorError as e:
            _fail(e)
        _print_report(report, goals, out_format)
        sys.exit(0 if report.ok else EXIT_VIOLATION)
    # Only what is checked is compiled, so a step need carry only what it reads.
    module = load_spec(spec, properties, robustness=robustness)
    # A spec that declares its inputs refuses undeclared keys that look like typos of
    # declared ones (with --strict: every undeclared key) and ignores the others, named
    # in one note; the typo warnings are for specs without declarations.
    declared = getattr(module, "DECLARED_INPUTS", None) is not None
    warn = None if declared else lambda message: click.echo(f"warning: {message}", err=True)
    ignored: set = set()
    schema = Schema.of_module(module, strict)
    if route is not None:
        steps, name = route_trace(route), "route"
    else:
        steps = read_trace(trace_path, schema, input_format, warn=warn, ignored=ignored)
        name = "<stdin>" if trace_path == "-" else trace_path
    bag = _bag_steps(trace_path, map_path, scenario_path,
                     "clearance" in getattr(module, "NUMERIC_SIGNALS", ()))
    if bag is not None:
        steps, exact = bag, True
    spool = None
    if explain and trace_path == "-":
        # stdin is read once: its lines are kept in a temporary file (on disk, not in
        # memory) so that a violation's history can be read again to explain it
        from rvspec.check.explain import spool_stdin

        spool = spool_stdin()
        steps = read_trace(spool.name, schema, input_format or "jsonl", warn=warn,
                           display_name=name, ignored=ignored)
    read = None
    if not (exact or robustness or route is not None):
        from rvspec.check.columnar import Stats

        read = Stats()
    report = None if read is None else _fast_check(
        module, trace_path, input_format, name, properties, goals, warn, read, every, strict,
        ignored)
    if robustness:
        from rvspec.check.robustness import run_robustness

        report = run_robustness(module, steps, name, properties, goals, robustness_csv)
    if report is None:
        report = run_check(module, steps, name, properties, goals, every, strict, ignored)
        read = None
    if stats:
        click.echo("read: " + (read.format().replace("\n", "\n      ") if read is not None
                               else f"the exact reader, line by line ({report.steps} steps)"),
                   err=True)
    if ignored:
        click.echo("note: ignored trace keys the spec does not declare: "
                   f"{', '.join(sorted(map(str, ignored)))} (--strict refuses them)", err=True)
    if explain:
        from rvspec.check.explain import explain_report

        explain_report(module, report, _explain_steps(
            module, trace_path if spool is None else spool.name, route, input_format,
            map_path, scenario_path, strict, name))
    _print_report(report, goals, out_format)
    sys.exit(0 if report.ok else EXIT_VIOLATION)


def _print_report(report, goals: bool, out_format: str) -> None:
    from rvspec.check.run import format_report

    if out_format == "json":
        click.echo(json.dumps({
            "trace": report.trace, "steps": report.steps, "ok": report.ok,
            "properties": [p.as_json() for p in report.properties],
            "missions": [m.as_json(goals) for m in report.missions],
        }, indent=2))
    else:
        click.echo(format_report(report, goals))


def _bag_steps(trace_path, map_path, scenario_path, clearance=False):
    """The steps of a ROS bag or MCAP trace (rvspec/check/bags.py), or None for other traces;
    `clearance`: label the numeric `clearance` signal too (the spec reads it)."""
    from rvspec.check.bags import bag_steps, is_bag, load_map
    from rvspec.errors import TraceError

    if trace_path is None or trace_path == "-" or not is_bag(trace_path):
        if map_path or scenario_path:
            raise TraceError("--map and --scenario are for ROS bags and MCAP files "
                             "(.mcap, .db3, .bag, a bag directory)", trace_path or "--map")
        return None
    if not map_path:
        raise TraceError("a ROS bag or MCAP trace needs --map FILE: which topic and field "
                         "gives each signal", trace_path)
    return bag_steps(trace_path, load_map(map_path), scenario_path, clearance)


def _fast_check(module, trace_path, input_format, name, properties, goals, warn, stats=None,
                every=False, strict=False, ignored=None):
    """The columnar fast path (rvspec/check/columnar.py), or None where it does not apply."""
    from rvspec.check.columnar import check_file
    from rvspec.check.traces import guess_format

    fmt = input_format or ("jsonl" if trace_path == "-" else guess_format(trace_path))
    return check_file(module, trace_path, fmt, name, properties, goals, warn=warn, stats=stats,
                      every=every, strict=strict, ignored=ignored)


def _explain_steps(module, trace_path, route, input_format, map_path, scenario_path, strict,
                   name):
    """A function giving a fresh stream of the trace's (line, state) steps, to read
    its history again when explaining violations."""
    from rvspec.check.run import validated
    from rvspec.check.traces import Schema, read_trace, route_trace

    def steps():
        if route is not None:
            return route_trace(route)
        bag = _bag_steps(trace_path, map_path, scenario_path,
                         "clearance" in getattr(module, "NUMERIC_SIGNALS", ()))
        if bag is not None:
            return bag
        fmt = input_format or ("jsonl" if name == "<stdin>" else None)
        return validated(module, read_trace(trace_path, Schema.of_module(module, strict), fmt,
                                            warn=None, display_name=name), name, strict)
    return steps


@main.command()
@click.argument("specs", nargs=-1, required=True, type=click.Path(dir_okay=False))
def lint(specs):
    """Warn about SPEC files that compile but are probably wrong: names near other names,
    properties that can never hold, hold on every trace, or fail whenever their antecedent
    holds. Exit status 0 when clean, 1 with findings, 2 when a spec does not compile."""
    from rvspec.codegen.compile import read_spec_text
    from rvspec.lang.lint import lint_text

    results = [lint_text(read_spec_text(spec), spec) for spec in specs]  # errors first: exit 2
    count = 0
    for findings, notes in results:
        for f in findings:
            click.echo(f.format())
        for note in notes:
            click.echo(note, err=True)
        count += len(findings)
    sys.exit(EXIT_VIOLATION if count else 0)


@main.command()
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--duration", type=float, help="Simulated seconds (default: the scenario's).")
@click.option("--out", "out_dir", default="out", show_default=True,
              type=click.Path(file_okay=False), help="Directory for the results.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--mcap", "mcap_path", metavar="FILE", type=click.Path(dir_okay=False),
              help="Also write the run as MCAP (ROS 2 messages: poses, velocities, goals, "
              "verdicts; needs rvspec[ros]).")
@click.option("--animate", "animate_path", metavar="FILE.gif", type=click.Path(dir_okay=False),
              help="Also write an animation of the run: the robots moving, and who waits where "
              "for which door or passage.")
def simulate(scenario, duration, out_dir, quiet, mcap_path, animate_path):
    """Run a multi-robot SCENARIO (YAML); write trajectories, events, metrics, picture."""
    from rvspec.nav.sim.simulate import run_scenario

    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise click.BadParameter(f"must be a positive finite number of seconds, got {duration}",
                                 param_hint="--duration")
    try:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RvspecError(f"cannot create the output directory: {e.strerror}", out_dir) from None
    if animate_path is not None and Path(animate_path).suffix.lower() != ".gif":
        raise click.BadParameter(f"write the animation as .gif, got {animate_path}", param_hint="--animate")
    recorders = []
    if mcap_path is not None:
        from rvspec.nav.sim.mcap_log import McapRecorder

        try:
            recorders.append(McapRecorder(mcap_path))
        except RuntimeError as e:
            raise RvspecError(str(e), mcap_path) from None
        except OSError as e:
            raise RvspecError(f"cannot write the MCAP file: {e.strerror}", mcap_path) from None
    try:
        metrics = run_scenario(scenario, duration=duration, out_dir=out_dir,
                               progress=not quiet, recorders=recorders, animate=animate_path)
    except BrokenPipeError:  # stderr (the progress) closed: not a problem with the results
        raise
    except OSError as e:  # the scenario's own files are reported as ScenarioErrors
        raise RvspecError(f"cannot write the results: {e.strerror}",
                          e.filename or out_dir) from None
    click.echo(json.dumps(metrics, indent=2))


@main.command("map")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--out", "out_path", metavar="FILE.png", type=click.Path(dir_okay=False),
              help="Draw the map, graph, doors, narrow passages, lanes, locations and starts.")
@click.option("--graph-out", "graph_path", metavar="FILE.geojson", type=click.Path(dir_okay=False),
              help="Write the scenario's route graph (given or made from the map) as Nav2 "
              "Route Server GeoJSON.")
def map_command(scenario, out_path, graph_path):
    """Check a SCENARIO's map and graph (docs/scenario.md, docs/graphs.md); draw them, write
    the graph. Prints a summary; a problem is a located error, exit status 2."""
    from rvspec.nav.model.route_graph import graph_to_geojson_text
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.model.world import World
    from rvspec.nav.monitors import RouteMonitor, load_spec_module
    from rvspec.nav.navigator import NavMap
    from rvspec.nav.sim.map_plot import plot_map

    sc = load_scenario(scenario)
    world = World.from_scenario(sc)
    # the map the simulator's robots share: its doors and narrow passages, found as they
    # are in a run, and the traffic schedule's assumptions checked as a run checks them
    route = load_spec_module(sc.route_spec, "specs.route", "properties", str(scenario))
    navmap = NavMap(sc, world, RouteMonitor(route, sc.route_spec.names))
    doors = set(navmap.doors)
    passages = set(navmap.narrow) | set(navmap.narrow_edges)
    if graph_path is not None:
        try:
            Path(graph_path).write_text(graph_to_geojson_text(sc.graph, sc.name), encoding="utf-8")
        except OSError as e:
            raise RvspecError(f"cannot write the graph: {e.strerror}", graph_path) from None
    if out_path is not None:
        try:
            plot_map(sc, world, out_path, doors, passages)
        except OSError as e:
            raise RvspecError(f"cannot write the picture: {e.strerror}", out_path) from None
        except ValueError as e:  # matplotlib: an unknown image format
            raise RvspecError(f"cannot write the picture: {e}", out_path) from None
    g = sc.graph
    one_way = sum(1 for a, b in g.edges if (b, a) not in set(g.edges))
    click.echo(json.dumps({
        "scenario": sc.name, "graph": g.origin, "nodes": len(g.nodes), "edges": len(g.edges),
        "one_way_edges": one_way, "doors": sorted(doors),
        "narrow_passages": sorted("-".join(sorted(p)) for p in passages),
        "locations": sorted(sc.map.locations), "robots": len(sc.robots),
    }, indent=2))


@main.command()
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--seeds", metavar="0-99", help="Seeds: ranges and lists, e.g. 0-99 or 1,4,7-9 "
              "(default: the scenario's seed).")
@click.option("--set", "sets", metavar="KEY=V1,V2", multiple=True,
              help="Values of a dotted scenario key (robots.0.start, planner.safety_margin; "
              "robots=N keeps the first N robots); repeatable, the runs are the product.")
@click.option("--duration", type=float, help="Simulated seconds per run (default: the scenario's).")
@click.option("--workers", type=int, help="Parallel runs (default: the number of cores).")
@click.option("--executor", type=click.Choice(["process", "dask"]), default="process",
              show_default=True, help="A local process pool, or a Dask cluster.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Dask scheduler to connect to (default with --executor dask: a local "
              "cluster). It runs the code rvspec sends: see docs/security.md.")
@_tls_options
@click.option("--timeout", type=float, help="Seconds a run may take before it is stopped "
              "and recorded as timed out.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Directory for the runs, runs.csv and summary.png.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def sweep(scenario, seeds, sets, duration, workers, executor, scheduler, timeout, out_dir,
          quiet, tls_ca_file, tls_cert, tls_key):
    """Run SCENARIO over seeds and parameter values; one directory per run, runs.csv, summary.png.

    Runs already complete in --out (same scenario, overrides and duration) are skipped. Exit
    status 1 when some run failed or timed out.
    """
    from rvspec.sweep import runner as sw

    for name, value in (("--duration", duration), ("--timeout", timeout)):
        if value is not None and not value > 0:
            raise click.BadParameter("must be positive", param_hint=name)
    if workers is not None and workers < 1:
        raise click.BadParameter("must be at least 1", param_hint="--workers")
    if scheduler and executor != "dask":
        raise click.BadParameter("needs --executor dask", param_hint="--scheduler")
    tls = _tls(scheduler, executor, tls_ca_file, tls_cert, tls_key)
    try:
        runs = sw.plan_runs(scenario, sw.parse_seeds(seeds) if seeds else None,
                            [sw.parse_set(s) for s in sets], duration, out_dir, timeout)
    except sw.SweepError as e:
        _fail(e)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RvspecError(f"cannot create the output directory: {e.strerror}", out_dir) from None
    done = {r.run_id: res for r in runs if (res := sw.completed(r)) is not None}
    todo = [r for r in runs if r.run_id not in done]
    if done:
        click.echo(f"{len(done)} of {len(runs)} runs already complete in {out_dir}", err=True)
    with click.progressbar(length=len(todo), label=f"{len(todo)} runs", file=sys.stderr,
                           hidden=quiet or not todo, show_pos=True) as bar:
        def advance(result):
            bar.update(1)
            if result.status != "ok":
                click.echo(f"\n{result.run.run_id}: {result.status}: {result.error}", err=True)
        try:
            fresh = sw.run_all(todo, executor, workers, scheduler, advance, tls)
        except sw.SweepError as e:
            _fail(e)
    by_id = {**done, **{r.run.run_id: r for r in fresh}}
    results = [by_id[r.run_id] for r in runs]
    sw.write_csv(out / "runs.csv", results)
    sw.plot_summary(out / "summary.png", results)
    failed = [r for r in results if r.status not in ("ok", "skipped")]
    click.echo(f"{len(runs)} runs: {len(fresh) - len(failed)} run, {len(done)} already complete, "
               f"{len(failed)} failed; {out / 'runs.csv'}, {out / 'summary.png'}")
    sys.exit(EXIT_VIOLATION if failed else 0)


if __name__ == "__main__":  # pragma: no cover
    main()
