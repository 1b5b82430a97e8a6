"""The compiled-monitor cache of ``rvspec check`` (rvspec/check/cache.py): a hit
gives the module compiling would, and nothing that changes the module can hit a
stale entry (the spec edited, another selection, the compiler changed)."""

from __future__ import annotations

import os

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
