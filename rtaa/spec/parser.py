"""Text → AST: the lark LALR parser, its Transformer, and reading files.

`parse_text` never raises anything but `SpecError`: what lark cannot parse
becomes a named ``E-SYNTAX`` diagnostic (`rtaa.spec.syntax`), input nested
deeper than `MAX_NESTING` an ``E-LIMIT`` one, checked before any recursion;
`read_source` turns unreadable files into ``E-IO`` diagnostics.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

from lark import Lark, Token, Transformer, Tree, v_args
from lark.exceptions import UnexpectedInput

from rtaa.errors import SourceUnreadable, SpecError
from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.syntax import (
    KEYWORDS,
    MAX_FILE_BYTES,
    MAX_NESTING,
    line_col,
    nesting_error,
    point,
    syntax_diagnostic,
)

__all__ = ["KEYWORDS", "MAX_FILE_BYTES", "MAX_NESTING", "parse_text", "read_source"]

_GOAL = frozenset({"goal"})  # `at goal`, `in goal` name the (unnamed) goal region


@cache
def _parser() -> Lark:
    return Lark.open_from_package(
        "rtaa.spec",
        "mission.lark",
        parser="lalr",
        lexer="contextual",
        propagate_positions=True,
        maybe_placeholders=False,
    )


def _span(file: str, meta: object) -> ast.Span:
    line = getattr(meta, "line", None)
    if line is None:
        return ast.Span(file, 1, 1, 1, 2)
    return ast.Span(
        file,
        line,
        getattr(meta, "column", 1),
        getattr(meta, "end_line", line),
        getattr(meta, "end_column", getattr(meta, "column", 1) + 1),
    )


_ESCAPES = {"n": "\n", "t": "\t"}


def _unescape(literal: str) -> str:
    return re.sub(r"\\(.)", lambda m: _ESCAPES.get(m.group(1), m.group(1)), literal[1:-1])


@v_args(meta=True)
class _ToAst(Transformer[Token, ast.SpecFile]):
    """The one Transformer from lark parse trees to `rtaa.spec.ast`."""

    def __init__(self, file: str) -> None:
        super().__init__(visit_tokens=False)
        self.file = file
        self.errors: list[Diagnostic] = []

    def _s(self, meta: object) -> ast.Span:
        return _span(self.file, meta)

    def _ident(self, tok: Token) -> ast.Ident:
        return ast.Ident(str(tok), span=_span(self.file, tok))

    def _name(self, tok: Token, allowed: frozenset[str] = frozenset()) -> ast.Ident:
        """A name the user chose (or refers to): keywords are reserved."""
        ident = self._ident(tok)
        if ident.name in KEYWORDS and ident.name not in allowed:
            self.errors.append(
                Diagnostic(
                    "E-SYNTAX",
                    ident.span,
                    f"'{ident.name}' is a keyword and cannot be used as a name",
                    "choose another name",
                )
            )
        return ident

    # declarations
    def start(self, meta, children):
        return ast.SpecFile(tuple(children), span=self._s(meta))

    def mission(self, meta, children):
        name, *items = children
        return ast.MissionDecl(self._name(name), tuple(items), span=self._s(meta))

    def faults(self, meta, children):
        name, mission, *faults = children
        return ast.FaultSchedule(
            self._name(name), self._name(mission), tuple(faults), span=self._s(meta)
        )

    def fault(self, meta, children):
        name, kind, body = children
        return ast.Fault(self._name(name), kind, body, span=self._s(meta))

    def fault_kind(self, meta, children):
        return self._ident(children[0])

    # mission items
    def description(self, meta, children):
        text = ast.Text(_unescape(children[0]), span=_span(self.file, children[0]))
        return ast.Description(text, span=self._s(meta))

    def section(self, meta, children):
        kind, body = children
        return ast.Section(str(kind), body, span=self._s(meta))

    def region(self, meta, children):
        kind, name, body = children
        return ast.Region(str(kind), self._name(name), body, span=self._s(meta))

    def order(self, meta, children):
        return ast.Order(tuple(self._name(t) for t in children), span=self._s(meta))

    def fallback(self, meta, children):
        # `fallback conservative` alone is the kind with no settings: an empty block.
        kind, body = (children[0], children[1]) if len(children) > 1 else (children[0], None)
        span = self._s(meta)
        if body is None:
            body = ast.Block((), span=span)
        return ast.Fallback(self._name(kind), body, span=span)

    def rule(self, meta, children):
        name, pattern = children
        return ast.Rule(self._name(name), pattern, span=self._s(meta))

    # blocks
    def block(self, meta, children):
        return ast.Block(tuple(children), span=self._s(meta))

    fallback_block = block

    def setting(self, meta, children):
        key, value = children
        return ast.Setting(self._ident(key), value, span=self._s(meta))

    def stretch(self, meta, children):
        return ast.Stretch(*children, span=self._s(meta))

    def constraint(self, meta, children):
        key, op, value = children
        return ast.Constraint(self._ident(key), str(op), value, span=self._s(meta))

    def activation(self, meta, children):
        return ast.Activation(children[0], span=self._s(meta))

    # values
    def text(self, meta, children):
        return ast.Text(_unescape(children[0]), span=self._s(meta))

    def ident(self, meta, children):
        return self._name(children[0])

    def range(self, meta, children):
        low, high = children
        return ast.Range(low, high, span=self._s(meta))

    def scalar(self, meta, children):
        number = float(children[0])
        if not math.isfinite(number):  # float() reads 1e999 as inf, silently
            self.errors.append(
                Diagnostic(
                    "E-RANGE",
                    _span(self.file, children[0]),
                    f"the number {children[0]} is too large",
                    f"numbers must lie within ±{sys.float_info.max:.3g}",
                )
            )
        unit = str(children[1]) if len(children) > 1 else None
        return ast.Quantity(number, unit, span=self._s(meta))

    # patterns
    def always(self, meta, children):
        return ast.Always(children[0], span=self._s(meta))

    def never(self, meta, children):
        return ast.Never(children[0], span=self._s(meta))

    def eventually(self, meta, children):
        within = children[0] if len(children) == 2 else None
        return ast.Eventually(children[-1], within, span=self._s(meta))

    def before(self, meta, children):
        return ast.Before(children[0], children[1], span=self._s(meta))

    def whenever(self, meta, children):
        trigger, within, response = children
        return ast.Whenever(trigger, within, response, span=self._s(meta))

    def within(self, meta, children):
        return children[0]

    # formulas
    def disjunction(self, meta, children):
        return ast.Or(tuple(children), span=self._s(meta))

    def conjunction(self, meta, children):
        return ast.And(tuple(children), span=self._s(meta))

    def negate(self, meta, children):
        return ast.Not(children[0], span=self._s(meta))

    def at(self, meta, children):
        return ast.At(self._name(children[0], _GOAL), span=self._s(meta))

    def in_region(self, meta, children):
        return ast.In(self._name(children[0], _GOAL), span=self._s(meta))

    def compare(self, meta, children):
        var, op, value = children
        return ast.Compare(self._ident(var), str(op), value, span=self._s(meta))

    def in_range(self, meta, children):
        var, rng = children
        return ast.InRange(self._ident(var), rng, span=self._s(meta))

    def true(self, meta, children):
        return ast.Bool(True, span=self._s(meta))

    def false(self, meta, children):
        return ast.Bool(False, span=self._s(meta))


def _tree_depth(tree: Tree) -> int:
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((c, depth + 1) for c in node.children if isinstance(c, Tree))
    return deepest


def parse_text(text: str, file: str = "<string>") -> ast.SpecFile:
    """Parse `.mission` source text into an AST; raise `SpecError` on bad input."""
    limit = nesting_error(text, file)
    if limit is not None:
        raise SpecError([limit], text)
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as err:
        raise SpecError([syntax_diagnostic(err, text, file, _parser())], text) from None
    if _tree_depth(tree) > 4 * MAX_NESTING:
        diag = Diagnostic("E-LIMIT", point(file, 1, 1), "the file is nested too deeply")
        raise SpecError([diag], text)
    builder = _ToAst(file)
    result = builder.transform(tree)
    if builder.errors:
        raise SpecError(builder.errors, text)
    return result


def read_source(path: str | Path) -> str:
    """The text of a `.mission` file; `SourceUnreadable` (E-IO) if it cannot be read as one."""
    path = Path(path)
    name = str(path)

    def fail(message: str, hint: str | None = None) -> SourceUnreadable:
        return SourceUnreadable([Diagnostic("E-IO", point(name, 1, 1), message, hint)])

    try:
        data = read_bounded(path, MAX_FILE_BYTES)
    except IsADirectoryError:
        raise fail("is a directory, not a .mission file") from None
    except FileNotFoundError:
        raise fail("no such file") from None
    except PermissionError:
        raise fail("permission denied") from None
    except OSError as err:
        raise fail(f"cannot read: {err.strerror or err}") from None
    if data is None:
        raise fail(f"file is larger than the limit of {MAX_FILE_BYTES} bytes")
    return decode_source(data, name)


def read_bounded(path: str | Path, limit: int) -> bytes | None:
    """At most `limit` bytes of the file at `path`, or None if it holds more.

    Whatever the file reports: ``/dev/zero`` reports size 0 and never ends, so
    the read itself is bounded. A FIFO is opened without blocking (a FIFO with
    no writer reads as empty instead of waiting for one forever); a directory
    raises `IsADirectoryError`. ``-`` reads standard input.
    """
    if str(path) == "-":
        return _bounded(sys.stdin.buffer.read, limit)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, "is a directory", str(path))
        if not stat.S_ISREG(mode):
            os.set_blocking(fd, True)  # opened without waiting; now read what comes
        return _bounded(lambda n: os.read(fd, n), limit)
    finally:
        os.close(fd)


def _bounded(read: Callable[[int], bytes], limit: int) -> bytes | None:
    chunks: list[bytes] = []
    total = 0
    while total <= limit:
        chunk = read(min(1 << 16, limit + 1 - total))
        if not chunk:
            break
        chunks.append(chunk)
        total += len(chunk)
    return None if total > limit else b"".join(chunks)


def decode_source(data: bytes, name: str) -> str:
    """The text of a spec's bytes, or `SourceUnreadable` (E-IO): binary, not UTF-8,
    CR-only line ends, or empty."""

    def fail(message: str, hint: str | None = None) -> SourceUnreadable:
        return SourceUnreadable([Diagnostic("E-IO", point(name, 1, 1), message, hint)])

    if b"\x00" in data:
        raise fail("binary file (contains NUL bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        before = data[: err.start].decode("utf-8", "replace")
        line, col = line_col(before, len(before))  # columns in characters, not bytes
        raise SourceUnreadable(
            [Diagnostic("E-IO", point(name, line, col), "file is not valid UTF-8")]
        ) from None
    text = text.removeprefix("\ufeff")
    if "\r" in text and "\n" not in text:
        raise fail(
            "line ends are CR only (old Mac style); rtaa reads LF or CR LF line ends",
            "convert the file, e.g. with: tr '\\r' '\\n'",
        )
    if not text.strip():
        raise fail("file is empty", "a file holds one 'mission' block")
    return text
