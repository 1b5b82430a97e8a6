"""YAML for scenario files, read in bounded time and memory, with every problem located.

PyYAML's ``safe_load`` alone takes a 20k-deep document down with a RecursionError, turns a
5000-digit integer into a ValueError without a place, keeps the last of two equal keys, and
accepts an alias bomb (a billion laughs) whose few kilobytes stand for 10**9 values: cheap to
load, as the aliases share objects, but exponential for anything that walks or prints them.
``load_yaml`` refuses each of these with the line and column (and the key path where there
is one):

- nesting deeper than ``MAX_DEPTH`` (checked while composing, before recursion gets deep);
- more than ``MAX_NODES`` values once aliases are expanded, and recursive aliases;
- a key given twice in one mapping (merge keys ``<<`` keep their override meaning);
- integers of more than ``MAX_INT_DIGITS`` digits; bytes that are not UTF-8.
"""

from __future__ import annotations

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

MAX_DEPTH = 64
MAX_NODES = 1_000_000
MAX_INT_DIGITS = 4300  # Python's own limit for int(str) (sys.get_int_max_str_digits)

_MERGE = "tag:yaml.org,2002:merge"


class YamlInputError(Exception):
    """A located problem: ``line``/``column`` 1-based (or None), ``path`` a key path or ''."""

    def __init__(self, message: str, line: int | None = None, column: int | None = None,
                 path: str = ""):
        super().__init__(message)
        self.message, self.line, self.column, self.path = message, line, column, path

    def where(self) -> str:
        return "" if self.line is None else f"line {self.line}, column {self.column}"


class _IntLimit:
    """Integers of at most MAX_INT_DIGITS digits, refused with their place (a mixin)."""

    def construct_yaml_int(self, node):
        digits = sum(c.isdigit() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise YamlInputError(f"an integer of {digits} digits (at most {MAX_INT_DIGITS})",
                                 node.start_mark.line + 1, node.start_mark.column + 1)
        return super().construct_yaml_int(node)


class _Loader(_IntLimit, yaml.SafeLoader):
    """The pure-Python SafeLoader, bounding the depth while it composes."""

    def __init__(self, stream):
        super().__init__(stream)
        self.depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                raise _too_deep(self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)

# libyaml, when PyYAML has it, reads about 30 times faster (a 2 MB file in a fraction of a
# second instead of seconds). Its composer recurses in C without Python's guard, so the
# depth is checked first on its event stream, which it produces iteratively.
_CBase = getattr(yaml, "CSafeLoader", None)
if _CBase is not None:
    class _CLoader(_IntLimit, _CBase):
        pass

    _CLoader.add_constructor("tag:yaml.org,2002:int", _CLoader.construct_yaml_int)


def _too_deep(mark) -> YamlInputError:
    return YamlInputError(f"nested more than {MAX_DEPTH} levels deep", mark.line + 1,
                          mark.column + 1)


def _check_depth(events) -> None:
    depth = 0
    for event in events:
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                raise _too_deep(event.start_mark)
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def decode(data: bytes) -> str:
    """UTF-8 text (a byte-order mark dropped); a bad byte is located by line and column."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line_start = data.rfind(b"\n", 0, e.start) + 1
        column = len(data[line_start:e.start].decode("utf-8", "replace")) + 1
        raise YamlInputError(f"not UTF-8 text: byte 0x{data[e.start]:02x} cannot be decoded",
                             data.count(b"\n", 0, e.start) + 1, column) from None


def load_yaml(text: str):
    """The one document in ``text``, as ``yaml.safe_load`` builds it, within the limits
    above. Raises YamlInputError, or yaml.YAMLError for plain syntax errors."""
    if _CBase is not None:
        _check_depth(yaml.parse(text, Loader=_CBase))
        loader = _CLoader(text)
    else:
        loader = _Loader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:  # not expected below MAX_DEPTH; kept as a guard
            raise YamlInputError(f"nested more than {MAX_DEPTH} levels deep") from None
        if node is None:
            return None
        _check_size(node)
        _check_keys(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _check_size(root: Node) -> None:
    """At most MAX_NODES values and MAX_DEPTH levels with aliases expanded, and no alias
    inside its own anchor. Each distinct node is measured once (memo), so a bomb costs
    only its size in the file."""
    measured: dict[int, tuple[int, int]] = {}  # node id -> (expanded size, height)
    active: set[int] = set()
    shared: dict[int, Node] = {}  # nodes reached more than once: the anchors of aliases

    def too_deep(node: Node):
        mark = node.start_mark
        return YamlInputError(f"nested more than {MAX_DEPTH} levels deep once its aliases "
                              "are expanded", mark.line + 1, mark.column + 1)

    def measure(node: Node, level: int) -> tuple[int, int]:
        key = id(node)
        if key in measured:
            shared[key] = node
            if level + measured[key][1] > MAX_DEPTH:
                raise too_deep(node)
            return measured[key]
        if key in active:
            mark = node.start_mark
            raise YamlInputError("an alias refers to a node that contains it (a recursive "
                                 "structure)", mark.line + 1, mark.column + 1)
        if level > MAX_DEPTH:
            raise too_deep(node)
        active.add(key)
        children = (node.value if isinstance(node, SequenceNode) else
                    [x for pair in node.value for x in pair] if isinstance(node, MappingNode)
                    else [])
        total, height = 1, 1
        for child in children:
            size, h = measure(child, level + 1)
            total += size
            height = max(height, h + 1)
        active.discard(key)
        measured[key] = total, height
        return total, height

    if measure(root, 1)[0] > MAX_NODES:
        big = max(shared.values(), key=lambda n: measured[id(n)][0], default=root)
        mark = big.start_mark
        raise YamlInputError(f"the document stands for more than {MAX_NODES} values once its "
                             "aliases are expanded (an alias bomb?); the largest anchor, of "
                             f"{measured[id(big)][0]} values, is here", mark.line + 1,
                             mark.column + 1)


def _check_keys(root: Node) -> None:
    """No key twice in one mapping; each distinct node is visited once."""
    seen: set[int] = set()
    stack: list[tuple[Node, str]] = [(root, "")]
    while stack:
        node, path = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, SequenceNode):
            stack.extend((child, f"{path}[{i}]") for i, child in enumerate(node.value))
        elif isinstance(node, MappingNode):
            first: dict[tuple, Node] = {}
            for k, v in node.value:
                if k.tag == _MERGE:
                    continue
                name = str(k.value) if isinstance(k, ScalarNode) else "<complex key>"
                here = f"{path}.{name}" if path else name
                ident = (k.tag, k.value) if isinstance(k, ScalarNode) else (k.tag, id(k))
                if ident in first:
                    m, f = k.start_mark, first[ident].start_mark
                    raise YamlInputError(f"key given twice, at line {m.line + 1}, column "
                                         f"{m.column + 1} and first at line {f.line + 1}, "
                                         f"column {f.column + 1}", m.line + 1, m.column + 1,
                                         here)
                first[ident] = k
                stack.append((v, here))
