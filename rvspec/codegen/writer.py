"""A small Python source writer that remembers which spec line each generated
line came from (the line map, as jinja2 keeps for its templates)."""

from __future__ import annotations

from contextlib import contextmanager

from rvspec.lang.ir import Span


def comment_text(text: str) -> str:
    """Spec text made safe for a one-line comment: no line breaks, nothing
    unprintable (an identifier or path must never end the comment)."""
    out = []
    for ch in text:
        if ch.isprintable() and ch not in "\r\n\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029":
            out.append(ch)
        else:
            out.append(ascii(ch)[1:-1])
    return "".join(out)


def float_literal(x: float) -> str:
    """Python source for a float, infinities and NaN included."""
    x = float(x)
    if x != x:
        return "_math.nan"
    if x in (float("inf"), float("-inf")):
        return "_math.inf" if x > 0 else "-_math.inf"
    return repr(x)



class CodeWriter:
    def __init__(self):
        self.lines: list[str] = []
        self.line_map: list[tuple[int, int]] = []  # (generated line, spec line)
        self.level = 0

    def line(self, text: str = "", span: Span | None = None) -> None:
        if span is not None:
            self.line_map.append((len(self.lines) + 1, span.line))
        self.lines.append(("    " * self.level + text) if text else "")

    def comment(self, text: str) -> None:
        self.line("# " + comment_text(text))

    def raw(self, text: str) -> None:
        """Paste a block verbatim (the runtime)."""
        self.lines.extend(text.rstrip("\n").split("\n"))

    @contextmanager
    def indent(self):
        self.level += 1
        try:
            yield
        finally:
            self.level -= 1

    def source(self) -> str:
        return "\n".join(self.lines) + "\n"
