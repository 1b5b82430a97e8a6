"""The compiler driver: spec text -> generated module source -> loaded module."""

from __future__ import annotations

import dataclasses
import itertools
import sys
import types
from pathlib import Path

from . import ir
from .build import build
from .codegen.python import ModuleGenerator
from .errors import SpecError
from .passes.desugar import optimize
from .passes.resolve import resolve

_counter = itertools.count()


def read_spec_text(path: str | Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(f"no such spec file: {path}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"cannot read spec file: {e}", str(path)) from None


def analyse(text: str, path: str = "<spec>") -> ir.Spec:
    """Parse, resolve, type-check and optimise a spec."""
    return optimize(resolve(build(text, path), text))


def compile_source(text: str, path: str = "<spec>", select=None) -> str:
    """Spec text -> the source of its standalone monitor module; ``select``
    names the properties and missions to keep (default: all)."""
    spec = analyse(text, path)
    if select:
        spec = _select(spec, tuple(select))
    return ModuleGenerator(spec, text, components=_components(spec, text)).generate()


def _select(spec: ir.Spec, names: tuple[str, ...]) -> ir.Spec:
    known = [p.name for p in spec.properties] + [m.name for m in spec.missions]
    for name in names:
        if name not in known:
            raise SpecError(f"no property or mission named {name!r} (the spec has: "
                            f"{', '.join(known) or 'none'})", spec.path)
    return dataclasses.replace(
        spec, properties=tuple(p for p in spec.properties if p.name in names),
        missions=tuple(m for m in spec.missions if m.name in names))


def _components(spec: ir.Spec, text: str):
    if not spec.missions:
        return ()
    from .codegen.missions import mission_components

    return mission_components(spec, text)


def compile_file(path: str | Path, select=None) -> str:
    return compile_source(read_spec_text(path), str(path), select)


def load_source(module_source: str, name: str | None = None) -> types.ModuleType:
    """Import generated module source as a fresh module object."""
    name = name or f"rvspec_generated_{next(_counter)}"
    module = types.ModuleType(name)
    module.__file__ = f"<{name}>"
    sys.modules[name] = module  # so that tracebacks and pickling can find it
    exec(compile(module_source, module.__file__, "exec"), module.__dict__)
    return module


def load_spec_text(text: str, path: str = "<spec>") -> types.ModuleType:
    return load_source(compile_source(text, path))


def load_spec(path: str | Path, select=None) -> types.ModuleType:
    """Compile a spec file (or the ``select``ed properties and missions of it)
    and import its generated monitor module."""
    return load_source(compile_file(path, select))
