"""Compiled monitors kept between runs of ``rvspec check``.

Compiling a spec costs more than checking a trace of a hundred thousand steps
(Lark builds its LALR tables, the passes and the code generator run, Python
compiles the generated module), and it gives the same module every time for
the same input. So ``rvspec check`` keeps the generated module's code object
in a cache directory and, on the next run, loads it without importing the
compiler at all.

Nothing in the cache can be stale: an entry's key is a SHA-256 over everything
the generated module is a function of:
- the spec file's bytes and its path as given (the module names the file in
  its locations and reports),
- the properties and missions selected (``--property``),
- the compiler itself: the contents of every source file of the pipeline
  (``rvspec/*.py``, ``rvspec/lang``, ``rvspec/codegen``, the grammar),
  rvspec's version and Lark's, so that any edit of the compiler misses the cache,
- the Python implementation and version (the code object's format).
A different value of any of these is a different key: a miss, which compiles
and stores. A spec that does not compile is never stored, so its errors are
always the compiler's own. An entry that cannot be read (truncated, written by
something else) is a miss too, and an unwritable directory only means no
cache.

Where: ``$RVSPEC_CACHE_DIR``, else ``$XDG_CACHE_HOME/rvspec``, else
``~/.cache/rvspec``; ``RVSPEC_CACHE_DIR=off`` turns the cache off. At most
``MAX_ENTRIES`` entries are kept (the least recently written go first).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import marshal
import os
import sys
import tempfile
import types
from pathlib import Path

from rvspec import __version__

MAX_ENTRIES = 64
_SUFFIX = ".rvmon"


def cache_dir() -> Path | None:
    """The cache directory, or None when the cache is off."""
    env = os.environ.get("RVSPEC_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "rvspec"


@functools.cache
def compiler_digest() -> str:
    """A digest of the compiler's own sources (the pipeline and the grammar)."""
    package = Path(__file__).resolve().parent.parent
    files = sorted(package.glob("*.py")) + sorted((package / "lang").rglob("*.py")) \
        + sorted((package / "codegen").glob("*.py"))
    h = hashlib.sha256(__version__.encode())
    for f in files:
        h.update(f.relative_to(package).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(_grammar_bytes())
    # the parser generator's version (its __init__ names it), found without importing it
    lark = importlib.util.find_spec("lark")
    if lark is not None and lark.origin:
        h.update(Path(lark.origin).read_bytes())
    return h.hexdigest()


def _grammar_bytes() -> bytes:
    # found as a file (importlib.resources costs 0.1 s of start-up); rvspec.lang.parser reads
    # the same file, from the rvspec.lang.grammar package or else the checkout's grammar/
    spec = importlib.util.find_spec("rvspec.lang.grammar")
    for directory in (spec.submodule_search_locations or []) if spec else []:
        path = Path(directory) / "rvspec.lark"
        if path.exists():
            return path.read_bytes()
    return (Path(__file__).resolve().parents[2] / "grammar" / "rvspec.lark").read_bytes()


def cache_key(spec_bytes: bytes, path: str, select, robustness: bool = False) -> str:
    h = hashlib.sha256()
    for part in (compiler_digest(), sys.implementation.cache_tag or "", sys.version,
                 str(path), repr(tuple(select or ()))) + (("robustness",) if robustness else ()):
        h.update(part.encode("utf-8", "surrogatepass") + b"\0")
    h.update(spec_bytes)
    return h.hexdigest()


def load_spec_cached(path: str, select=None, robustness: bool = False) -> types.ModuleType:
    """``rvspec.codegen.compile.load_spec(path, select, robustness)``, through the cache."""
    directory = cache_dir()
    try:
        spec_bytes = Path(path).read_bytes()
    except OSError:
        spec_bytes = None  # the compiler reports it
    if directory is None or spec_bytes is None:
        return _compile_and_load(path, select, robustness=robustness)[0]
    key = cache_key(spec_bytes, path, select, robustness)
    entry = directory / (key + _SUFFIX)
    code = _read_entry(entry)
    if code is not None:
        return _load_code(code, key)
    module, code = _compile_and_load(path, select, key, robustness)
    _write_entry(directory, entry, code)
    return module


def _module_name(key: str) -> str:
    return f"rvspec_generated_{key[:16]}"


def _compile_and_load(path: str, select, key: str | None = None, robustness: bool = False):
    from rvspec.codegen.compile import compile_file, load_source

    source = compile_file(path, select, robustness=robustness)
    if key is None:
        return load_source(source), None
    name = _module_name(key)
    code = compile(source, f"<{name}>", "exec")
    return _load_code(code, key), code


def _load_code(code, key: str) -> types.ModuleType:
    """The module of ``code``, as ``rvspec.codegen.compile.load_source`` makes it."""
    name = _module_name(key)
    module = types.ModuleType(name)
    module.__file__ = f"<{name}>"
    sys.modules[name] = module  # so that tracebacks and pickling can find it
    exec(code, module.__dict__)
    return module


def _read_entry(entry: Path):
    try:
        data = entry.read_bytes()
    except OSError:
        return None
    try:
        code = marshal.loads(data)
    except (EOFError, ValueError, TypeError):
        return None
    return code if isinstance(code, types.CodeType) else None


def _write_entry(directory: Path, entry: Path, code) -> None:
    """Write atomically (a reader sees the whole entry or none); errors mean no cache."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=_SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(marshal.dumps(code))
            os.replace(tmp, entry)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _prune(directory)
    except OSError:
        pass


def _prune(directory: Path) -> None:
    entries = []
    for p in directory.glob("*" + _SUFFIX):
        try:
            entries.append((p.stat().st_mtime_ns, p))
        except OSError:
            continue
    entries.sort()
    for _, p in entries[:max(0, len(entries) - MAX_ENTRIES)]:
        p.unlink(missing_ok=True)
