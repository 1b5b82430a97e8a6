"""The compiler driver: spec text -> generated module source -> loaded module."""

from __future__ import annotations

import dataclasses
import itertools
import sys
import types
from pathlib import Path

from rvspec.codegen.python import ModuleGenerator
from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.build import build
from rvspec.lang.passes.desugar import optimize
from rvspec.lang.passes.resolve import resolve

_counter = itertools.count()


def read_spec_text(path: str | Path) -> str:
    """A spec file's text; a byte that is not UTF-8 is reported at its line and column."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise SpecError(f"no such spec file: {path}") from None
    except OSError as e:
        raise SpecError(f"cannot read spec file: {e.strerror or e}", str(path)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line_start = data.rfind(b"\n", 0, e.start) + 1
        line = data.count(b"\n", 0, e.start) + 1
        before = data[line_start:e.start].decode("utf-8", errors="replace")
        line_end = data.find(b"\n", e.start)
        text = data[line_start: len(data) if line_end < 0 else line_end]
        raise SpecError(f"the spec is not UTF-8 text: byte 0x{data[e.start]:02x} cannot be "
                        "decoded", str(path), line, len(before) + 1,
                        line_text=text.decode("utf-8", errors="replace")) from None


def analyse(text: str, path: str = "<spec>") -> ir.Spec:
    """Parse, resolve, type-check and optimise a spec."""
    return optimize(resolve(build(text, path), text))


def compile_source(text: str, path: str = "<spec>", select=None, explain: bool = False,
                   robustness: bool = False) -> str:
    """Spec text -> the source of its standalone monitor module; ``select``
    names the properties and missions to keep (default: all); ``explain`` gives
    its Monitor an ``explain`` method (and the runtime's proof rules); ``robustness``
    adds the properties' robustness (``Monitor.robustness``, ``batch_robustness``)."""
    spec = analyse(text, path)
    if select:
        spec = _select(spec, tuple(select))
    return ModuleGenerator(spec, text, components=_components(spec, text),
                           explain=explain, robustness=robustness).generate()


def _select(spec: ir.Spec, names: tuple[str, ...]) -> ir.Spec:
    known = [p.name for p in spec.properties] + [m.name for m in spec.missions]
    for name in names:
        if name not in known:
            raise SpecError(f"no property or mission named {name!r} (the spec has: "
                            f"{', '.join(known) or 'none'})", spec.path)
    return dataclasses.replace(
        spec, properties=tuple(p for p in spec.properties if p.name in names),
        missions=tuple(m for m in spec.missions if m.name in names))


# The most follow pairs (edges of the position automaton) a mission may have:
# its generated code has one term per pair. 200k pairs is a module of a few MB.
MAX_FOLLOW_PAIRS = 200_000


def _components(spec: ir.Spec, text: str):
    if not spec.missions:
        return ()
    from rvspec.codegen.missions import mission_components
    from rvspec.semantics.glushkov import follow_pair_bound

    for m in spec.missions:
        pairs = follow_pair_bound(m.regex)
        if pairs > MAX_FOLLOW_PAIRS:
            raise SpecError.at(m.span, f"mission '{m.name}' is too large to compile: its "
                               f"automaton has up to {pairs} transitions (the limit is "
                               f"{MAX_FOLLOW_PAIRS}); a choice of n atoms under '*' alone has "
                               "n*n", text)

    return mission_components(spec, text)


def compile_file(path: str | Path, select=None, explain: bool = False,
                 robustness: bool = False) -> str:
    return compile_source(read_spec_text(path), str(path), select, explain, robustness)


def load_source(module_source: str, name: str | None = None) -> types.ModuleType:
    """Import generated module source as a fresh module object."""
    name = name or f"rvspec_generated_{next(_counter)}"
    module = types.ModuleType(name)
    module.__file__ = f"<{name}>"
    sys.modules[name] = module  # so that tracebacks and pickling can find it
    exec(compile(module_source, module.__file__, "exec"), module.__dict__)
    return module


def load_spec_text(text: str, path: str = "<spec>", robustness: bool = False) -> types.ModuleType:
    return load_source(compile_source(text, path, robustness=robustness))


def load_spec(path: str | Path, select=None, explain: bool = False,
              robustness: bool = False) -> types.ModuleType:
    """Compile a spec file (or the ``select``ed properties and missions of it)
    and import its generated monitor module (with ``Monitor.explain``: ``explain``;
    with robustness, if asked)."""
    return load_source(compile_file(path, select, explain, robustness))
