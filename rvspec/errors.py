"""Errors that reach users: ``file:line:col: error: message``, the line, a caret.

Every stage raises one of these for bad input; the CLI prints ``format()`` and
exits with status 2. Nothing else should escape to a user.
"""

from __future__ import annotations

import itertools
import reprlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only a type here; importing the IR costs `rvspec check` start-up time
    from rvspec.lang.ir import Span

_SHOWN = 160  # characters of a long line shown around the error's column


class RvspecError(Exception):
    """Bad input, located in a file. ``line``/``column`` are 1-based or None."""

    def __init__(
        self,
        message: str,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        source: str | None = None,
        notes: tuple[str, ...] = (),
        line_text: str | None = None,
    ):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.source = source
        self.notes = notes
        # The text of line ``line`` itself, for inputs read line by line (a
        # trace on stdin, a huge file) where ``source`` is not at hand.
        self.line_text = line_text

    @classmethod
    def at(cls, span: Span | None, message: str, source: str | None = None, notes=()):
        if span is None:
            return cls(message, source=source, notes=notes)
        return cls(message, span.file, span.line, span.column, source, notes)

    def location(self) -> str:
        parts = [self.file or "<input>"]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)

    def format(self) -> str:
        out = [f"{self.location()}: error: {self.message}"]
        text = self._line_text()
        if text is not None:
            column = self.column
            if len(text) > _SHOWN:  # a window around the column, not a megabyte of line
                start = max(0, min((column or 1) - 1 - _SHOWN // 2, len(text) - _SHOWN))
                text = (("..." if start else "") + text[start:start + _SHOWN]
                        + ("..." if start + _SHOWN < len(text) else ""))
                if column is not None:
                    column = column - start + (3 if start else 0)
            out.append("    " + text)
            if column is not None:
                prefix = text[: column - 1]
                # Keep tabs so the caret lines up under the offending character.
                pad = "".join(c if c == "\t" else " " for c in prefix)
                out.append("    " + pad + "^")
        for note in self.notes:
            out.append(f"note: {note}")
        return "\n".join(out)

    def _line_text(self) -> str | None:
        if self.line is None:
            return None
        if self.line_text is not None:
            return self.line_text.rstrip("\r\n")
        source = self.source
        if source is None and self.file:
            # line by line: the file may be a trace of gigabytes
            try:
                with open(self.file, encoding="utf-8", errors="replace") as f:
                    line = next(itertools.islice(f, self.line - 1, None), None)
            except (OSError, ValueError):
                return None
            return None if line is None else line.rstrip("\r\n")
        if source is None:
            return None
        lines = source.splitlines()
        if 1 <= self.line <= len(lines):
            return lines[self.line - 1].rstrip("\n")
        return None

    def __str__(self) -> str:
        return self.format()


def did_you_mean(name: str, candidates) -> str:
    """" (did you mean 'x'?)" for the candidate nearest ``name``, or ""."""
    import difflib

    others = sorted(set(candidates) - {name})
    close = [c for c in others if c.casefold() == name.casefold()]
    close = close or difflib.get_close_matches(name, others, n=1, cutoff=0.75)
    return f" (did you mean '{close[0]}'?)" if close else ""


class SpecError(RvspecError):
    """A spec file is malformed or ill-typed."""


class TraceError(RvspecError):
    """A trace, route or event log is malformed or lacks what the spec reads."""


def _bounded_repr() -> reprlib.Repr:
    r = reprlib.Repr()
    r.maxstring = r.maxother = r.maxlong = 60
    r.maxlist = r.maxtuple = r.maxset = r.maxfrozenset = r.maxdict = 6
    r.maxlevel = 3
    return r


_REPR = _bounded_repr()


def short_repr(value) -> str:
    """A repr for messages, bounded in length and work whatever the value (a megabyte
    string, a long list, a deep or shared structure)."""
    return _REPR.repr(value)
