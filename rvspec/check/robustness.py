"""``rvspec check --robustness``: the properties' robustness over a trace.

The spec is compiled with robustness (rvspec/codegen/robustness.py) and stepped through the
trace; the report is ``run_check``'s (first violations, missions) and, per property, the
least robustness with where it was (step, trace line, time; the first step reaching it) and
the value at the last step. ``csv_path`` writes every step's values: ``step,line,time``,
then one column per property (``inf``/``-inf`` for what no number decides).
"""

from __future__ import annotations

import csv
import math

from rvspec.check.run import (
    Report,
    _require_steps,
    _time_of,
    _trace_error,
    new_report,
    record_step,
    validated,
)
from rvspec.errors import TraceError


def run_robustness(module, steps, trace_name: str, properties=None, goals: bool = False,
                   csv_path: str | None = None) -> Report:
    """Check (line, state) pairs with a module compiled with robustness; each property's
    result gains ``robustness``: {min, min_step, min_line, min_time, final}."""
    report = new_report(module, trace_name, properties)
    props, missions = report.properties, report.missions
    steps = validated(module, steps, trace_name)
    mon = module.Monitor()
    for m in missions:
        m.goals.append((0, sorted(mon.goals(m.name), key=repr)))
    least = {p.name: (math.inf, None, None, None) for p in props}
    out = writer = None
    if csv_path is not None:
        try:
            out = open(csv_path, "w", newline="")
        except OSError as e:
            raise TraceError(f"cannot write the robustness CSV: {e.strerror or e}", csv_path) from None
        writer = csv.writer(out)
        writer.writerow(["step", "line", "time"] + [p.name for p in props])
    step = 0
    try:
        for lineno, state in steps:
            try:
                verdicts = mon.step(state)
            except module.MonitorInputError as e:
                raise _trace_error(e, trace_name, lineno) from None
            record_step(verdicts, props, missions, step, lineno, state, mon, goals)
            time = _time_of(state)
            values = []
            for p in props:
                r = mon.robustness(p.name)
                values.append(r)
                if r < least[p.name][0] or least[p.name][1] is None:
                    least[p.name] = (r, step, lineno, time)
            if writer is not None:
                writer.writerow([step, "" if lineno is None else lineno,
                                 "" if time is None else repr(time)] + [repr(v) for v in values])
            step += 1
    finally:
        if out is not None:
            out.close()
    _require_steps(step, trace_name)
    for p in props:
        r, at, line, time = least[p.name]
        p.robustness = {"min": r, "min_step": at, "min_line": line, "min_time": time,
                        "final": mon.robustness(p.name)}
    return Report(trace_name, step, props, missions)
