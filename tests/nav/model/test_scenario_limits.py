"""Scenario files that must be refused in bounded time and memory, with the key path or the
line and column (issue 13): duplicate keys, bad bytes, deep nesting, alias bombs, long names,
non-finite and huge numbers, planner sizes that would allocate gigabytes. Golden files
tests/golden/scenario_*.txt (regenerate with RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import resource
import time
from pathlib import Path

import pytest
import yaml

from rvspec.nav.model import safe_yaml
from rvspec.nav.model.scenario import ScenarioError, load_scenario

OFFICE = Path(__file__).resolve().parents[3] / "scenarios" / "office.yaml"
OFFICE_TEXT = OFFICE.read_text()


def _replace(old: str, new: str, count: int = 1) -> str:
    assert old in OFFICE_TEXT, old
    return OFFICE_TEXT.replace(old, new, count)


def _bomb(levels: int) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\nname: *a{levels - 1}\n"


def _robot_start(value: str) -> str:
    return _replace("{name: G1, start: [20, 50, 90],", "{name: G1, start: " + value + ",")


def _setting(key: str, value: str) -> str:
    """The office with the (block-style) setting ``key:`` given ``value``."""
    line = next(ln for ln in OFFICE_TEXT.splitlines() if ln.strip().startswith(key + ":"))
    return OFFICE_TEXT.replace(line, line.split(":")[0] + f": {value}", 1)


CASES = {
    "duplicate_key": lambda: _replace("\nname:", "\nname: first\nname:"),
    "duplicate_nested_key": lambda: _replace("  seed:", "  seed: 1\n  seed:"),
    "not_utf8": lambda: OFFICE_TEXT.encode().replace(b"\nrobots:", b"\n# caf\xe9\nrobots:", 1),
    "deep_flow": lambda: OFFICE_TEXT + "extra: " + "[" * 20_000 + "]" * 20_000 + "\n",
    "deep_block": lambda: OFFICE_TEXT + "extra:\n" + "".join(
        " " * i + "- \n" for i in range(0, 400, 2)) + " " * 400 + "- 1\n",
    "alias_bomb": lambda: _bomb(9),
    "recursive_alias": lambda: "name: &a [*a]\n",
    "long_robot_name": lambda: _replace("name: G1", "name: " + "G" * 2_000_000),
    "long_scenario_name": lambda: _replace("\nname: ", "\nname: " + "N" * 2_000_000 + "_"),
    "huge_integer": lambda: _robot_start("[1" + "0" * 400 + ", 50, 90]"),
    "int_of_5000_digits": lambda: _robot_start("[1" + "0" * 5000 + ", 50, 90]"),
    "infinite_start": lambda: _robot_start("[.inf, 50, 90]"),
    "nan_radius": lambda: _setting("radius", ".nan"),
    "negative_duration": lambda: _setting("duration", "-600"),
    "horizon": lambda: _setting("horizon", "1.0e+6"),
    "horizon_a_string": lambda: _setting("horizon", "1e6"),
    "grid_resolution": lambda: _setting("grid_resolution", "1.0e-6"),
    "velocity_grid": lambda: _setting("velocity_grid", "[100000, 100000]"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_refused_with_a_place(name, golden, tmp_path, monkeypatch):
    content = CASES[name]()
    monkeypatch.chdir(tmp_path)
    path = Path("x.yaml")
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as e:
        load_scenario(path, check_files=False)
    assert time.perf_counter() - start < 20
    message = str(e.value)
    assert message.startswith("x.yaml: ")
    golden(f"scenario_{name}", message if len(message) < 400 else message[:400] + "...")


def test_pure_python_loader_gives_the_same_limits(monkeypatch):
    """Without libyaml the pure-Python composer checks the depth itself."""
    monkeypatch.setattr(safe_yaml, "_CBase", None)
    with pytest.raises(safe_yaml.YamlInputError, match="nested more than 64 levels") as e:
        # 2000 levels: past Python's recursion limit for an unguarded composer
        safe_yaml.load_yaml("a: " + "[" * 2_000 + "]" * 2_000 + "\n")
    assert (e.value.line, e.value.column) == (1, 67)
    with pytest.raises(safe_yaml.YamlInputError, match="more than 1000000 values"):
        safe_yaml.load_yaml(_bomb(9))
    with pytest.raises(safe_yaml.YamlInputError, match="key given twice") as e:
        safe_yaml.load_yaml("a:\n  b: 1\n  c: [1, {d: 2, d: 3}]\n")
    assert e.value.path == "a.c[1].d"
    assert safe_yaml.load_yaml(OFFICE_TEXT) == yaml.safe_load(OFFICE_TEXT)


def test_loader_matches_safe_load_on_ordinary_files():
    """Anchors, aliases and merge keys within the limits mean what they mean to PyYAML."""
    text = ("defaults: &d {radius: 1.25, max_speed: 3}\n"
            "robots:\n  - {<<: *d, name: G1}\n  - {<<: *d, name: G2, radius: 2}\n"
            "lists: &l [1, 2, 3]\nagain: *l\nbig: 12345678901234567890\n")
    assert safe_yaml.load_yaml(text) == yaml.safe_load(text)
    assert safe_yaml.load_yaml(OFFICE_TEXT) == yaml.safe_load(OFFICE_TEXT)
    assert safe_yaml.load_yaml("") is None


def test_alias_bomb_in_bounded_memory():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    with pytest.raises(safe_yaml.YamlInputError):
        safe_yaml.load_yaml(_bomb(12))  # 9**12 values, 2.8e11
    assert time.perf_counter() - start < 5
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50 * 1024  # KiB


def test_office_is_within_every_limit():
    sc = load_scenario(OFFICE)
    assert sc.name == "office"
