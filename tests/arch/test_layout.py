"""The package's layout: stages import only downwards, with no import circle, counting the
imports inside functions (a lazy import hides a circle; it does not open it)."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[2] / "rvspec"

# each stage and the stages it may import (the rest of the package is above them all)
STAGE_ORDER = ["errors", "lang", "semantics", "codegen", "nav", "sweep", "check", "cli"]


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The rvspec modules `path` imports, anywhere in it (TYPE_CHECKING blocks excepted)."""
    tree = ast.parse(path.read_text("utf-8"))
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found: set[str] = set()

    def visit(node, typing_only=False):
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING"):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "rvspec")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "rvspec":
                for alias in node.names:
                    sub = f"{mod}.{alias.name}"
                    found.add(sub if sub in modules else mod)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(here)
    return {m for m in found if m in modules}


def import_graph() -> nx.DiGraph:
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(p) for p in paths}
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for p in paths:
        for m in imports_of(p, modules):
            # importing a package runs its __init__: count that edge, not the parent packages'
            g.add_edge(module_name(p), m)
    return g


def stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "rvspec"


def test_no_import_circle_between_modules():
    g = import_graph()
    cycles = list(nx.simple_cycles(g))
    assert not cycles, cycles[:5]


def test_no_import_circle_between_packages():
    g = import_graph()
    packages = nx.DiGraph()
    for a, b in g.edges:
        pa, pb = a.rpartition(".")[0] if not _is_package(a) else a, b.rpartition(".")[0] if not _is_package(b) else b
        if pa != pb and not pa.startswith(pb + ".") and not pb.startswith(pa + "."):
            packages.add_edge(pa, pb)
    cycles = list(nx.simple_cycles(packages))
    assert not cycles, cycles[:5]


def _is_package(module: str) -> bool:
    return (PACKAGE.parent / module.replace(".", "/") / "__init__.py").exists()


def test_stages_import_downwards():
    g = import_graph()
    rank = {s: i for i, s in enumerate(STAGE_ORDER)}
    wrong = []
    for a, b in g.edges:
        sa, sb = stage(a), stage(b)
        if sa in rank and sb in rank and sa != sb and rank[sb] > rank[sa]:
            wrong.append((a, b))
    assert not wrong, wrong


# the navigation stack's parts, lowest first: a part imports only the parts before it
NAV_ORDER = ["model", "monitors", "route", "mission", "trajectory", "navigator", "sim"]


def test_navigation_layers_import_downwards():
    g = import_graph()
    rank = {s: i for i, s in enumerate(NAV_ORDER)}

    def part(module):
        parts = module.split(".")
        return parts[2] if len(parts) > 2 and parts[1] == "nav" else None

    wrong = [(a, b) for a, b in g.edges if part(a) in rank and part(b) in rank
             and rank[part(b)] > rank[part(a)]]
    assert not wrong, wrong
    assert g.has_edge("rvspec.nav.sim.simulate", "rvspec.nav.navigator")  # the graph is real


def test_the_checker_sees_lazy_imports():
    """An import inside a function counts: the scenario check's geometry is one."""
    g = import_graph()
    assert g.has_edge("rvspec.nav.model.scenario", "rvspec.nav.model.geometry")
    assert g.has_edge("rvspec.cli", "rvspec.nav.sim.simulate")


def test_top_level_is_small_and_by_stage():
    entries = sorted(p.name for p in PACKAGE.iterdir()
                     if p.name != "__pycache__" and (p.suffix == ".py" or (p / "__init__.py").exists()))
    assert entries == ["__init__.py", "check", "cli.py", "codegen", "errors.py", "lang", "nav",
                       "semantics", "sweep"]
