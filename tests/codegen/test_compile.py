"""The compiler driver: files, selection of properties, loading modules."""

from __future__ import annotations

from pathlib import Path

import pytest

from rvspec.codegen.compile import compile_file, load_spec, load_spec_text
from rvspec.errors import SpecError

SAFETY = Path(__file__).resolve().parents[2] / "specs" / "safety.rv"


def test_select_keeps_only_the_named_properties():
    module = load_spec(SAFETY, ["OWE"])
    assert module.PROPERTIES == ("OWE",)
    assert "dangerously_close" not in module.PREDICATES  # read by CA only
    assert module.Monitor().step({"orientation": 90.0, "inside": {"eastway"}}) == {"OWE": True}


def test_select_names_unknown_properties():
    with pytest.raises(SpecError, match="no property or mission named 'XX'.*CA, OWE, OWW, OW"):
        compile_file(SAFETY, ["XX"])


def test_missing_and_unreadable_spec_files(tmp_path):
    with pytest.raises(SpecError, match="no such spec file"):
        compile_file(tmp_path / "nope.rv")
    bad = tmp_path / "bad.rv"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(SpecError, match="not UTF-8 text: byte 0xff") as e:
        compile_file(bad)
    assert (e.value.line, e.value.column) == (1, 1)
    with pytest.raises(SpecError, match="cannot read spec file"):
        compile_file(tmp_path)  # a directory


def test_modules_are_independent():
    a = load_spec_text("property P = once p", "a.rv")
    b = load_spec_text("property P = once p", "a.rv")
    assert a is not b and a.Monitor is not b.Monitor
    ma, mb = a.Monitor(), b.Monitor()
    ma.step({"p": True})
    assert mb.step({"p": False}) == {"P": False}
