"""Shared test setup: the hypothesis profiles and the golden-file helper.

Hypothesis profiles: "ci" (the default) is derandomised with a modest number of
examples so that the suite is fast and reproducible; "deep" searches longer
with fresh randomness. Choose with ``HYPOTHESIS_PROFILE=deep``.

Golden files: ``golden(name, text)`` compares ``text`` with
``tests/golden/<name>.txt``. To (re)write the golden files from the current
output instead of comparing, run the tests with ``RVSPEC_REGEN_GOLDEN=1``, e.g.
``RVSPEC_REGEN_GOLDEN=1 python -m pytest tests -k golden``, and review the diff.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

settings.register_profile(
    "ci", max_examples=60, deadline=None, derandomize=True, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])
settings.register_profile(
    "deep", max_examples=2000, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
REGEN = os.environ.get("RVSPEC_REGEN_GOLDEN") == "1"


def check_golden(name: str, text: str) -> None:
    path = GOLDEN_DIR / f"{name}.txt"
    if REGEN:
        GOLDEN_DIR.mkdir(exist_ok=True)
        path.write_text(text + "\n", encoding="utf-8")
        return
    assert path.exists(), f"no golden file {path}; run with RVSPEC_REGEN_GOLDEN=1 to create it"
    expected = path.read_text(encoding="utf-8")
    assert text + "\n" == expected, f"output differs from {path}"


@pytest.fixture
def golden():
    """``golden(name, text)``: compare with (or regenerate) tests/golden/name.txt."""
    return check_golden


@pytest.fixture(scope="session", autouse=True)
def _monitor_cache_dir(tmp_path_factory):
    """``rvspec check`` caches compiled monitors (rvspec/check/cache.py): in the tests, in a
    directory of their own rather than the user's ~/.cache (subprocesses inherit it)."""
    before = os.environ.get("RVSPEC_CACHE_DIR")
    os.environ["RVSPEC_CACHE_DIR"] = str(tmp_path_factory.mktemp("monitor-cache"))
    yield
    if before is None:
        os.environ.pop("RVSPEC_CACHE_DIR", None)
    else:
        os.environ["RVSPEC_CACHE_DIR"] = before
