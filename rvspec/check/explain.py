"""``rvspec check --explain``: proofs of the reported violations, worked out after the check.

The check itself is not changed by --explain: once it has reported its violations, the
trace is read again (a file from its start, stdin from the copy kept on disk while it was
read, a bag through its reader) up to the last violation to explain, keeping only the
steps the proofs can need: the ``lookback`` of each property (``once[0:3] q`` needs 4
steps, ``previously`` one more), or, for a property whose value depends on all of its
history (unbounded operators, seconds, quantifiers over every value), the steps from the
start, at most HISTORY_STEPS of them. The proof trees come from rvspec/codegen/explain.py.
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
from collections import deque

from rvspec.codegen import explain as producer
from rvspec.codegen.compile import read_spec_text
from rvspec.codegen.explain import prove_mission_death
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve

# The most steps kept to explain a property whose value depends on its whole history.
HISTORY_STEPS = 100_000
# With --all: the most intervals of one property explained (each costs a proof).
MAX_EXPLAINED = 50


def spool_stdin():
    """Copy standard input into a temporary file (kept until the process ends), so that
    it can be read twice: once to check, once more to explain."""
    spool = tempfile.NamedTemporaryFile(prefix="rvspec-stdin-", suffix=".trace")
    shutil.copyfileobj(sys.stdin.buffer, spool, 1 << 20)
    spool.flush()
    return spool


def spec_formulas(module) -> tuple[dict, str]:
    """A generated module's properties as the user wrote them (resolved from its spec
    file, not optimised: every subformula keeps its spec text and location), and the
    spec's text."""
    text = read_spec_text(module.SPEC_FILE)
    spec = resolve(build(text, module.SPEC_FILE), text)
    return {p.name: p.formula for p in spec.properties}, text


def spec_missions(module) -> dict:
    """A generated module's missions as written: {name: regex}."""
    text = read_spec_text(module.SPEC_FILE)
    return {m.name: m.regex for m in resolve(build(text, module.SPEC_FILE), text).missions}


def explain_report(module, report, steps) -> None:
    """Attach to each violated property of ``report`` the proofs of its first violating
    step (with --all: of each interval's first step, at most MAX_EXPLAINED), and to each
    dead mission the proof of its death; ``steps()`` gives a fresh stream of the trace's
    (line, state) pairs."""
    wanted = {}
    for p in report.properties:
        if p.holds:
            continue
        starts = [p.step] if p.intervals is None else [iv[0] for iv in p.intervals]
        wanted[p.name] = (p, sorted(set(starts[:MAX_EXPLAINED])))
    dead = {m.name: m for m in report.missions if m.died_step is not None}
    if not wanted and not dead:
        return
    formulas, text = spec_formulas(module)
    regexes = spec_missions(module) if dead else {}
    need = {name: producer.lookback(formulas[name]) for name in wanted}
    if dead:
        need["<missions>"] = math.inf  # a mission's runs depend on the whole history
    keep = min(HISTORY_STEPS, max(n + 1 for n in need.values()))
    buffer: deque = deque(maxlen=int(keep))
    due = sorted([(s, name) for name, (_, starts) in wanted.items() for s in starts]
                 + [(m.died_step, "mission " + name) for name, m in dead.items()])
    last = due[-1][0]
    k = 0
    for step, (line, state) in enumerate(steps()):
        buffer.append((line, state))
        while k < len(due) and due[k][0] == step:
            name = due[k][1]
            if name.startswith("mission "):
                dead[name[8:]].explanation = _prove_death(regexes[name[8:]], name[8:],
                                                          buffer, step, text)
            else:
                p = wanted[name][0]
                p.explanations[step] = _prove(formulas[name], need[name], buffer, step, text)
            k += 1
        if step >= last:
            break


def _prove_death(regex, name, buffer, step, text) -> dict:
    if step + 1 > len(buffer):
        return {"unavailable": f"the mission's death at step {step} depends on the whole "
                f"history, longer than the {HISTORY_STEPS} steps kept to explain it"}
    kept = list(buffer)[-(step + 1):]
    return producer.public(prove_mission_death(regex, [s for _, s in kept],
                                               [ln for ln, _ in kept], step, text, name))


def _prove(formula, lookback: float, buffer: deque, step: int, text: str) -> dict:
    span = step + 1 if math.isinf(lookback) else min(step + 1, int(lookback) + 1)
    if span > len(buffer):
        return {"unavailable": f"the property's value at step {step} depends on the whole "
                f"history, longer than the {HISTORY_STEPS} steps kept to explain it"}
    kept = list(buffer)[-span:]
    ex = producer.Explainer(formula, [s for _, s in kept], [ln for ln, _ in kept],
                            base=step + 1 - span, spec_text=text)
    return producer.public(ex.prove(step))
