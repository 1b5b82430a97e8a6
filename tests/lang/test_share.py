"""The sharing pass: identical subformulas, wherever they stand, are one node."""

from __future__ import annotations

from pathlib import Path

from rvspec.codegen.compile import analyse
from rvspec.lang import ir
from rvspec.lang.passes.share import Dag


def dag_of(text: str) -> Dag:
    dag = Dag()
    for p in analyse(text, "s.rv").properties:
        dag.add(p.formula)
    return dag


def test_children_come_first_and_each_node_once():
    dag = dag_of("property P = once (a and b) or previously (a and b)")
    for k, node in enumerate(dag.nodes):
        for child in ir.children(node):
            assert dag.ids[child] < k
    assert len(dag.nodes) == len(set(dag.nodes))
    ands = [n for n in dag.nodes if isinstance(n, ir.And)]
    assert len(ands) == 1  # `a and b` written twice is one node


def test_spans_do_not_prevent_sharing():
    one = dag_of("property P = x < 3\nproperty Q = x < 3 or p")
    assert sum(isinstance(n, ir.Compare) for n in one.nodes) == 1


def test_the_expanded_one_way_rule_adds_one_node():
    """OW over {eastway, westway} expands to OWE and OWW exactly: only its
    top conjunction is new."""
    text = (Path(__file__).resolve().parents[2] / "specs" / "safety.rv").read_text()
    with_ow = dag_of(text)
    without = dag_of(text.replace("property OW =", "def OW_unused ="))
    assert len(with_ow.nodes) == len(without.nodes) + 1


def test_quantifier_bodies_are_left_to_their_scope():
    hoisted = []

    def on_quantifier(node):
        hoisted.append(node)
        return []

    dag = Dag(on_quantifier=on_quantifier)
    f = analyse("property P = forall X. p(X) -> q", "s.rv").properties[0].formula
    dag.add(f)
    assert hoisted == [f]
    assert not any(isinstance(n, ir.Pred) for n in dag.nodes)
