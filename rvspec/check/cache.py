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

An entry is code that ``rvspec check`` runs, so the cache trusts only what the user
could have written themselves (as ssh trusts ``~/.ssh``):
- the directory is created 0700 and used only if it is a directory owned by the user
  and not writable by group or others (a shared ``/tmp/cache`` is not used at all);
- an entry is read only if it is a regular file (not a symbolic link) owned by the user
  and not writable by group or others;
- each entry carries an HMAC-SHA256 of its key and contents under a per-user secret,
  ``key`` in the directory (32 random bytes, 0600, created with the directory). An entry
  whose digest does not match (copied from another key, written by anything but this
  cache, or damaged) is a miss, and is overwritten by the fresh compilation.
A directory or entry that fails these rules is ignored with a one-line warning on
stderr, and the spec is compiled afresh.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import importlib.util
import marshal
import os
import stat
import sys
import tempfile
import types
from pathlib import Path

from rvspec import __version__

MAX_ENTRIES = 64
_SUFFIX = ".rvmon"
_FORMAT = b"rvspec-monitor-cache-2\0"  # in every key and at the head of every entry
_SECRET = "key"
_SECRET_BYTES = 32
_DIGEST_BYTES = 32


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
    h = hashlib.sha256(_FORMAT)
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
    secret = None if directory is None or spec_bytes is None else _open_cache(directory)
    if secret is None:
        return _compile_and_load(path, select, robustness=robustness)[0]
    key = cache_key(spec_bytes, path, select, robustness)
    entry = directory / (key + _SUFFIX)
    code = _read_entry(entry, key, secret)
    if code is not None:
        return _load_code(code, key)
    module, code = _compile_and_load(path, select, key, robustness)
    _write_entry(directory, entry, code, key, secret)
    return module


def _uid() -> int:
    return os.geteuid()


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def _unsafe(st: os.stat_result) -> str | None:
    """Why a file or directory of this status is not the user's alone, or None."""
    if st.st_uid != _uid():
        return f"it is owned by uid {st.st_uid}, not by you (uid {_uid()})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"it is writable by {'others' if st.st_mode & stat.S_IWOTH else 'its group'} " \
               f"(mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def _open_cache(directory: Path) -> bytes | None:
    """The per-user secret of a cache directory fit to be trusted (created 0700 if need
    be), or None (no cache) with a warning saying why not."""
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = directory.stat()
    except OSError:
        return None  # no cache where none can be made (a read-only home, a file in the way)
    why = "it is not a directory" if not stat.S_ISDIR(st.st_mode) else _unsafe(st)
    if why is not None:
        _warn(f"not using the monitor cache {directory}: {why}; compiling afresh")
        return None
    secret_path = directory / _SECRET
    try:
        return _read_secret(secret_path)
    except FileNotFoundError:
        pass
    except OSError:
        return None
    except ValueError as e:
        _warn(f"not using the monitor cache {directory}: its {_SECRET} file {e}; "
              "compiling afresh")
        return None
    # a new secret, made whole before it is linked into place (two runs racing: one wins)
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-key-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(os.urandom(_SECRET_BYTES))
            try:
                os.link(tmp, secret_path)
            except FileExistsError:
                pass
        finally:
            os.unlink(tmp)
        return _read_secret(secret_path)
    except (OSError, ValueError):
        return None


def _read_secret(path: Path) -> bytes:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        why = _unsafe(st)
        if why is None and st.st_mode & (stat.S_IRGRP | stat.S_IROTH):
            why = f"is readable by others (mode {stat.S_IMODE(st.st_mode):04o})"
        elif why is not None:
            why = why.replace("it is", "is", 1)
        if not stat.S_ISREG(st.st_mode):
            why = "is not a regular file"
        if why is not None:
            raise ValueError(why)
        secret = f.read(_SECRET_BYTES + 1)
    if len(secret) != _SECRET_BYTES:
        raise ValueError(f"holds {len(secret)} bytes, not {_SECRET_BYTES}")
    return secret


def _digest(secret: bytes, key: str, payload: bytes) -> bytes:
    return hmac.new(secret, _FORMAT + key.encode() + b"\0" + payload, hashlib.sha256).digest()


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


def _read_entry(entry: Path, key: str, secret: bytes):
    """The code object of an entry that is the user's own and bound to ``key``, or None."""
    try:
        fd = os.open(entry, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None  # absent (a miss), or a symbolic link (O_NOFOLLOW): rewritten below
    with os.fdopen(fd, "rb") as f:
        try:
            st = os.fstat(f.fileno())
            why = "it is not a regular file" if not stat.S_ISREG(st.st_mode) else _unsafe(st)
            if why is not None:
                _warn(f"ignoring monitor cache entry {entry}: {why}; compiling afresh")
                return None
            data = f.read()
        except OSError:
            return None
    head = len(_FORMAT) + _DIGEST_BYTES
    if len(data) < head or not data.startswith(_FORMAT):
        return None
    payload = data[head:]
    if not hmac.compare_digest(data[len(_FORMAT):head], _digest(secret, key, payload)):
        return None  # another key's entry, damaged, or not written by this cache
    try:
        code = marshal.loads(payload)
    except (EOFError, ValueError, TypeError):
        return None
    return code if isinstance(code, types.CodeType) else None


def _write_entry(directory: Path, entry: Path, code, key: str, secret: bytes) -> None:
    """Write atomically (a reader sees the whole entry or none); errors mean no cache."""
    try:
        payload = marshal.dumps(code)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=_SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(_FORMAT + _digest(secret, key, payload) + payload)
            os.replace(tmp, entry)  # replaces a symbolic link itself, never its target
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
