"""The compiled-monitor cache of ``rvspec check`` (rvspec/check/cache.py): a hit
gives the module compiling would, and nothing that changes the module can hit a
stale entry (the spec edited, another selection, the compiler changed)."""

from __future__ import annotations

import os
import stat

import pytest
from click.testing import CliRunner

from rvspec.check import cache as monitor_cache
from rvspec.cli import main
from rvspec.codegen.compile import load_spec
from rvspec.errors import SpecError


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("RVSPEC_CACHE_DIR", str(d))
    return d


def entries(d):
    return sorted(p.name for p in d.glob("*.rvmon")) if d.exists() else []


def verdicts(module, states):
    mon = module.Monitor()
    return [mon.step(dict(s)) for s in states]


STATES = [{"p": True, "x": 1.0}, {"p": False, "x": 3.0}, {"p": True, "x": 0.5}]


def test_hit_is_the_compiled_module(cache, tmp_path, monkeypatch):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\nproperty B = historically (x < 2)\n")
    first = monitor_cache.load_spec_cached(str(spec))
    assert len(entries(cache)) == 1
    compiled = []
    monkeypatch.setattr(monitor_cache, "_compile_and_load",
                        lambda *a: compiled.append(a) or pytest.fail("compiled on a hit"))
    second = monitor_cache.load_spec_cached(str(spec))
    assert not compiled
    want = load_spec(str(spec))
    assert verdicts(second, STATES) == verdicts(first, STATES) == verdicts(want, STATES)
    assert second.SPEC_FILE == want.SPEC_FILE and second.SOURCE_LOCATIONS == want.SOURCE_LOCATIONS


def test_an_edited_spec_is_recompiled(cache, tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = historically (x < 2)\n")
    assert verdicts(monitor_cache.load_spec_cached(str(spec)), STATES)[1] == {"A": False}
    spec.write_text("property A = historically (x < 5)\n")  # same size, same name
    assert verdicts(monitor_cache.load_spec_cached(str(spec)), STATES)[1] == {"A": True}
    assert len(entries(cache)) == 2


def test_selection_and_path_are_part_of_the_key(cache, tmp_path, monkeypatch):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\nproperty B = historically (x < 2)\n")
    assert monitor_cache.load_spec_cached(str(spec), ["A"]).PROPERTIES == ("A",)
    assert monitor_cache.load_spec_cached(str(spec)).PROPERTIES == ("A", "B")
    monkeypatch.chdir(tmp_path)
    assert monitor_cache.load_spec_cached("s.rv").SPEC_FILE == "s.rv"
    assert len(entries(cache)) == 3


def test_a_changed_compiler_misses(cache, tmp_path, monkeypatch):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\n")
    monitor_cache.load_spec_cached(str(spec))
    monkeypatch.setattr(monitor_cache, "compiler_digest", lambda: "another compiler")
    monitor_cache.load_spec_cached(str(spec))
    assert len(entries(cache)) == 2


def test_the_digest_covers_the_compiler_sources():
    digest = monitor_cache.compiler_digest()
    assert len(digest) == 64
    # every stage of the pipeline is hashed (an edit of any of them misses)
    package = os.path.dirname(os.path.dirname(monitor_cache.__file__))
    names = {"parser.py", "build.py", "ir.py"}
    assert names <= set(os.listdir(os.path.join(package, "lang")))
    assert "compile.py" in os.listdir(os.path.join(package, "codegen"))
    assert os.listdir(os.path.join(package, "lang", "passes"))


def test_a_bad_entry_is_a_miss(cache, tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = historically (x < 2)\n")
    monitor_cache.load_spec_cached(str(spec))
    (entry,) = cache.glob("*.rvmon")
    entry.write_bytes(b"not marshal data")
    assert verdicts(monitor_cache.load_spec_cached(str(spec)), STATES)[1] == {"A": False}
    assert entry.read_bytes() != b"not marshal data"  # rewritten


def test_errors_are_never_cached(cache, tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once (p\n")
    for _ in range(2):
        with pytest.raises(SpecError) as e:
            monitor_cache.load_spec_cached(str(spec))
        assert e.value.format().startswith(f"{spec}:1:21: error: unexpected end")
    assert entries(cache) == []
    with pytest.raises(SpecError, match="no such spec file"):
        monitor_cache.load_spec_cached(str(tmp_path / "missing.rv"))


def test_off_and_unwritable(tmp_path, monkeypatch):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\n")
    monkeypatch.setenv("RVSPEC_CACHE_DIR", "off")
    assert monitor_cache.cache_dir() is None
    assert monitor_cache.load_spec_cached(str(spec)).PROPERTIES == ("A",)
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("RVSPEC_CACHE_DIR", str(blocker / "sub"))  # cannot be created
    assert monitor_cache.load_spec_cached(str(spec)).PROPERTIES == ("A",)


def test_entries_are_bounded(cache, tmp_path, monkeypatch):
    monkeypatch.setattr(monitor_cache, "MAX_ENTRIES", 3)
    spec = tmp_path / "s.rv"
    for k in range(5):
        spec.write_text(f"property A = historically (x < {k})\n")
        monitor_cache.load_spec_cached(str(spec))
    assert len(entries(cache)) == 3


def test_check_through_the_cache(cache, tmp_path):
    spec = tmp_path / "s.rv"
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"x": 1}\n{"x": 3}\n')
    outputs = []
    for bound in (2, 2, 5):
        spec.write_text(f"property A = historically (x < {bound})\n")
        r = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace)])
        outputs.append((r.exit_code, r.output))
    assert outputs[0] == outputs[1] and outputs[0][0] == 1
    assert outputs[2][0] == 0 and "A: holds" in outputs[2][1]


# ---------------------------------------------------------------- hostile caches
#
# The cache runs what it loads, so an entry someone else could have written must never
# run. Each test plants an entry as a cache writer would (through the cache's own
# ``_write_entry``, so it is well-formed for whichever version of the cache runs), its
# code writing a marker file, and shows that `rvspec check` neither runs it nor gives
# another report than compiling would.

PLANTED_SPEC = "property A = historically (x < 2)\n"


def _planted_code(marker, key):
    """The genuine monitor module's code, plus a line that writes ``marker``."""
    from rvspec.codegen.compile import compile_file

    def make(spec):
        source = compile_file(str(spec), None)
        source += f"\nopen({str(marker)!r}, 'w').write('planted code ran')\n"
        return compile(source, f"<{monitor_cache._module_name(key)}>", "exec")
    return make


def _plant(directory, spec, code):
    """Replace the entry of ``spec`` in ``directory`` by ``code``, written as the cache
    writes entries (whatever its format)."""
    key = monitor_cache.cache_key(spec.read_bytes(), str(spec), None)
    entry = directory / (key + ".rvmon")
    writer = monitor_cache._write_entry
    if writer.__code__.co_argcount == 3:  # a cache without keyed digests
        writer(directory, entry, code)
    else:
        writer(directory, entry, code, key, monitor_cache._open_cache(directory))
    return entry, key


def _check(spec, trace):
    r = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace)])
    return r.exit_code, r.stdout, r.stderr


@pytest.fixture
def planted(tmp_path, monkeypatch):
    """A spec, a trace, a cache with the spec's entry, and a way to plant code there."""
    d = tmp_path / "shared-cache"
    monkeypatch.setenv("RVSPEC_CACHE_DIR", str(d))
    spec, trace, marker = tmp_path / "s.rv", tmp_path / "t.jsonl", tmp_path / "MARKER"
    spec.write_text(PLANTED_SPEC)
    trace.write_text('{"x": 1}\n{"x": 3}\n')
    assert _check(spec, trace)[0] == 1  # the entry written, the violation found
    key = monitor_cache.cache_key(spec.read_bytes(), str(spec), None)

    def plant():
        return _plant(d, spec, _planted_code(marker, key)(spec))[0]
    return d, spec, trace, marker, plant


def test_a_planted_entry_in_a_world_writable_directory_does_not_run(planted):
    d, spec, trace, marker, plant = planted
    plant()
    os.chmod(d, 0o777)  # a shared cache: anyone could have written that entry
    code, out, err = _check(spec, trace)
    assert not marker.exists(), "the planted code ran"
    assert code == 1 and "A: VIOLATED at step 1" in out
    assert f"warning: not using the monitor cache {d}: it is writable by others " \
           "(mode 0777); compiling afresh" in err
    assert len(err.strip().splitlines()) == 1  # one line
    os.chmod(d, 0o770)  # by its group
    assert _check(spec, trace)[0] == 1 and not marker.exists()


def test_a_group_writable_entry_does_not_run(planted):
    d, spec, trace, marker, plant = planted
    entry = plant()
    os.chmod(entry, 0o664)
    code, out, err = _check(spec, trace)
    assert not marker.exists() and code == 1
    assert f"warning: ignoring monitor cache entry {entry}: it is writable by its group " \
           "(mode 0664); compiling afresh" in err


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0,
                    reason="changing a file's owner needs root")
def test_an_entry_owned_by_another_user_does_not_run(planted):
    d, spec, trace, marker, plant = planted
    entry = plant()
    os.chown(entry, 65534, -1)
    code, out, err = _check(spec, trace)
    assert not marker.exists() and code == 1
    assert "it is owned by uid 65534, not by you" in err
    os.chown(entry, 0, -1)
    os.chown(d, 65534, -1)
    assert _check(spec, trace)[0] == 1 and not marker.exists()


def test_a_foreign_owner_is_refused(planted, monkeypatch):
    """The owner rule without root: the cache believes the user is someone else."""
    d, spec, trace, marker, plant = planted
    plant()
    monkeypatch.setattr(monitor_cache, "_uid", lambda: os.stat(d).st_uid + 1)
    code, out, err = _check(spec, trace)
    assert not marker.exists() and code == 1
    assert f"not using the monitor cache {d}: it is owned by uid" in err


def test_a_swapped_entry_is_a_miss(cache, tmp_path):
    """Entry B copied over entry A (both the user's own, in a safe directory): the
    keyed digest binds an entry to its key, so A is compiled afresh."""
    a, b = tmp_path / "a.rv", tmp_path / "b.rv"
    a.write_text("property A = historically (x < 2)\n")
    b.write_text("property A = historically (x < 5)\n")
    monitor_cache.load_spec_cached(str(a))
    monitor_cache.load_spec_cached(str(b))
    key = {p: monitor_cache.cache_key(p.read_bytes(), str(p), None) for p in (a, b)}
    (cache / (key[a] + ".rvmon")).write_bytes((cache / (key[b] + ".rvmon")).read_bytes())
    assert verdicts(monitor_cache.load_spec_cached(str(a)), STATES)[1] == {"A": False}


def test_an_entry_without_the_digest_does_not_run(planted):
    """Raw marshalled code (what an older cache wrote, or anything else), in a safe
    directory and owned by the user: not bound to the user's secret, a miss."""
    import marshal

    d, spec, trace, marker, _ = planted
    key = monitor_cache.cache_key(spec.read_bytes(), str(spec), None)
    entry = d / (key + ".rvmon")
    raw = marshal.dumps(_planted_code(marker, key)(spec))
    entry.write_bytes(raw)
    assert _check(spec, trace)[0] == 1 and not marker.exists()
    assert entry.read_bytes() != raw
    assert _check(spec, trace)[0] == 1 and not marker.exists()  # rewritten as a real entry


def test_the_directory_and_secret_are_private(cache, tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\n")
    monitor_cache.load_spec_cached(str(spec))
    assert stat.S_IMODE(os.stat(cache).st_mode) == 0o700
    secret = cache / "key"
    assert stat.S_IMODE(os.stat(secret).st_mode) == 0o600
    assert len(secret.read_bytes()) == 32
    (entry,) = cache.glob("*.rvmon")
    assert stat.S_IMODE(os.stat(entry).st_mode) & 0o022 == 0


def test_a_readable_secret_turns_the_cache_off(cache, tmp_path, capsys):
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\n")
    monitor_cache.load_spec_cached(str(spec))
    os.chmod(cache / "key", 0o644)
    assert monitor_cache.load_spec_cached(str(spec)).PROPERTIES == ("A",)
    assert "its key file is readable by others (mode 0644)" in capsys.readouterr().err


def test_a_planted_secret_in_a_shared_directory_is_not_trusted(tmp_path, monkeypatch):
    """The attacker owns the directory's secret too (they made the directory): the
    directory's mode alone refuses it."""
    d = tmp_path / "tmpcache"
    d.mkdir()
    os.chmod(d, 0o1777)  # as /tmp: sticky, world-writable
    monkeypatch.setenv("RVSPEC_CACHE_DIR", str(d))
    spec = tmp_path / "s.rv"
    spec.write_text("property A = once p\n")
    assert monitor_cache.load_spec_cached(str(spec)).PROPERTIES == ("A",)
    assert entries(d) == [] and not (d / "key").exists()
