"""Sharing: identical subformulas across all properties become one DAG node.

Nodes compare equal regardless of spans, so a dictionary keyed by node is all
hash-consing needs. The DAG lists nodes children first, which is the order
code generation evaluates them in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import ir


@dataclass
class Dag:
    nodes: list[ir.Node] = field(default_factory=list)
    ids: dict[ir.Node, int] = field(default_factory=dict)

    def add(self, node: ir.Node) -> int:
        """The id of ``node``, adding it and its sub-nodes if new."""
        known = self.ids.get(node)
        if known is not None:
            return known
        for child in ir.children(node):
            if not isinstance(child, ir.Regex.__args__):
                self.add(child)
        self.ids[node] = len(self.nodes)
        self.nodes.append(node)
        return self.ids[node]

    def id(self, node: ir.Node) -> int:
        return self.ids[node]


def share(formulas) -> tuple[Dag, list[int]]:
    """One DAG for all ``formulas``; returns it and each formula's root id."""
    dag = Dag()
    return dag, [dag.add(f) for f in formulas]
