"""Sharing: identical subformulas across all properties become one DAG node.

Nodes compare equal regardless of spans, so a dictionary keyed by node is all
hash-consing needs. The DAG lists nodes children first, which is the order
code generation evaluates them in. A quantifier (over every value, or over a
domain too large to expand) is a leaf: its body is evaluated per binding in a
scope of its own, and ``on_quantifier``
returns the nodes of the body that do not depend on the quantified variable,
which this DAG evaluates first and hands to the quantifier.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from rvspec.lang import ir


@dataclass
class Dag:
    on_quantifier: Callable[[ir.Quantifier], list[ir.Node]] | None = None
    nodes: list[ir.Node] = field(default_factory=list)
    ids: dict[ir.Node, int] = field(default_factory=dict)

    def add(self, node: ir.Node) -> int:
        """The id of ``node``, adding it and its sub-nodes if new."""
        known = self.ids.get(node)
        if known is not None:
            return known
        if isinstance(node, ir.Quantifier) and self.on_quantifier:
            for prerequisite in self.on_quantifier(node):
                self.add(prerequisite)
        else:
            for child in ir.children(node):
                self.add(child)
        self.ids[node] = len(self.nodes)
        self.nodes.append(node)
        return self.ids[node]
