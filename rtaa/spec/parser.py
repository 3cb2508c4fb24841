"""Text → AST: the lark LALR parser, its Transformer, and named syntax errors.

`parse_text` never raises anything but `SpecError`: lexer and parser errors
become one ``E-SYNTAX`` diagnostic at the place the user would fix, with a
name for the common mistakes (a missing brace, ``=`` for ``==``, ``..`` with
one side, a keyword used as a name, a misspelt keyword); input nested deeper
than `MAX_NESTING` is an ``E-LIMIT`` diagnostic, checked before any recursion.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Iterator
from functools import cache
from pathlib import Path

from lark import Lark, Token, Transformer, Tree, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic, SpecError, did_you_mean

__all__ = ["KEYWORDS", "MAX_FILE_BYTES", "MAX_NESTING", "parse_file", "parse_text", "read_source"]

MAX_NESTING = 64
"""Deepest nesting of parentheses / ``not`` a formula may have."""

MAX_FILE_BYTES = 1_000_000
"""Largest `.mission` file rtaa reads."""

KEYWORDS = frozenset(
    [
        "mission",
        "faults",
        "for",
        "fault",
        "description",
        "order",
        "fallback",
        "rule",
        "from",
        "to",
        "active",
        "when",
        "always",
        "never",
        "eventually",
        "within",
        "before",
        "whenever",
        "then",
        "at",
        "in",
        "not",
        "and",
        "or",
        "true",
        "false",
        "road",
        "traffic",
        "start",
        "goal",
        "budget",
        "platform",
        "monitor",
        "simulation",
        "checkpoint",
        "restricted",
    ]
)
"""Words that cannot be used as names."""

_GOAL = frozenset({"goal"})  # `at goal`, `in goal` name the (unnamed) goal region

_TERMINAL_NAMES = {
    "NAME": "a name",
    "NUMBER": "a number",
    "UNIT": "a unit",
    "STRING": 'a string ("...")',
    "CMP": "a comparison (<, <=, >, >=, ==, !=)",
    "_SEP": "a new line or ';'",
    "$END": "the end of the file",
    "SECTION_KIND": "a block (road, traffic, start, goal, budget, platform, monitor)",
    "REGION_KIND": "'checkpoint' or 'restricted'",
}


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
        kind, body = children
        return ast.Fallback(self._name(kind), body, span=self._s(meta))

    def rule(self, meta, children):
        name, pattern = children
        return ast.Rule(self._name(name), pattern, span=self._s(meta))

    # blocks
    def block(self, meta, children):
        return ast.Block(tuple(children), span=self._s(meta))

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


# --- syntax errors with names ------------------------------------------------


def _point(file: str, line: int, column: int, width: int = 1) -> ast.Span:
    return ast.Span(file, line, column, line, column + max(width, 1))


def _line_col(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def scan_code(text: str, comments: bool = False) -> Iterator[tuple[int, str]]:
    """Yield (offset, char) of the characters outside strings and comments.

    With `comments`, each comment is also reported once, by its ``#``.
    """
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            if comments:
                yield i, c
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c == '"':
            j = i + 1
            while j < n and text[j] not in '"\n':
                j += 2 if text[j] == "\\" else 1
            i = j + 1
            continue
        yield i, c
        i += 1


_SCOPE_WORDS = re.compile(r"(not|and|or|before|then)(?![A-Za-z0-9_])")


def _nesting_error(text: str, file: str) -> Diagnostic | None:
    # A `not` nests until its operand ends, i.e. until the next `and`, `or`,
    # `before` or `then` at its parenthesis level (or that level's `)`), so
    # `not a and not b and ...` stays at depth 1 however long it is.
    depth, pending = 0, [0]  # pending: the open `not`s of each parenthesis level
    for offset, c in scan_code(text):
        if c == "(":
            depth += 1
            pending.append(0)
        elif c == ")":
            if len(pending) > 1:
                depth -= 1 + pending.pop()
        elif c in "\n;{}":
            depth, pending = 0, [0]
        elif c in "nabot" and (offset == 0 or not _word(text[offset - 1])):
            word = _SCOPE_WORDS.match(text, offset)
            if word and word.group(1) == "not":
                depth += 1
                pending[-1] += 1
            elif word:
                depth -= pending[-1]
                pending[-1] = 0
        if depth > MAX_NESTING:
            line, col = _line_col(text, offset)
            return Diagnostic(
                "E-LIMIT",
                _point(file, line, col),
                f"formula nested deeper than {MAX_NESTING} levels",
                "split the formula into several rules",
            )
    return None


def _word(c: str) -> bool:
    return c.isalnum() or c == "_"


def _unclosed_brace(text: str, upto: int | None = None) -> int | None:
    """Offset of the innermost '{' still open at offset `upto` (default: the end)."""
    stack: list[int] = []
    for offset, c in scan_code(text):
        if upto is not None and offset >= upto:
            break
        if c == "{":
            stack.append(offset)
        elif c == "}" and stack:
            stack.pop()
    return stack[-1] if stack else None


def _expected_words(parser: Lark, expected: set[str]) -> list[str]:
    words = []
    for name in expected:
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            continue
        if pattern.type == "str":
            words.append(pattern.value)
        elif name in ("SECTION_KIND", "REGION_KIND"):
            words.extend(re.findall(r"[a-z]+", pattern.value.split("(?!")[0]))
    return sorted(words)


def _describe_expected(parser: Lark, expected: set[str]) -> str:
    shown = []
    for name in sorted(expected):
        if name in _TERMINAL_NAMES:
            shown.append(_TERMINAL_NAMES[name])
            continue
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            continue
        if pattern.type == "str":
            shown.append(f"'{pattern.value}'")
    shown = sorted(set(shown))
    if len(shown) > 6:
        shown = [*shown[:6], "..."]
    return ", ".join(shown)


def _syntax_diagnostic(err: UnexpectedInput, text: str, file: str) -> Diagnostic:
    parser = _parser()
    if isinstance(err, UnexpectedCharacters):
        pos = err.pos_in_stream or 0
        c = text[pos] if pos < len(text) else ""
        span = _point(file, err.line, err.column)
        if c == "=":
            return Diagnostic("E-SYNTAX", span, "'=' is not an operator", "use '==' to compare")
        if c == '"':
            return Diagnostic("E-SYNTAX", span, "unterminated string", 'close it with "')
        if c == ".":
            return Diagnostic(
                "E-SYNTAX", span, "'..' needs a value on both sides", "write a range as 'a .. b'"
            )
        shown = repr(c) if c.isprintable() else f"U+{ord(c):04X}"
        return Diagnostic("E-SYNTAX", span, f"unexpected character {shown}")

    assert isinstance(err, UnexpectedToken | UnexpectedEOF)
    expected = set(err.expected)
    token = getattr(err, "token", None)
    at_end = token is None or token.type == "$END"
    if at_end:
        brace = _unclosed_brace(text)
        if brace is not None:
            line, col = _line_col(text, brace)
            return Diagnostic(
                "E-SYNTAX",
                _point(file, line, col),
                "this '{' is never closed",
                "add the missing '}' at the end of the block",
            )
        line, col = _line_col(text, len(text.rstrip()) or 0)
        return Diagnostic(
            "E-SYNTAX",
            _point(file, line, col),
            f"unexpected end of file; expected {_describe_expected(parser, expected)}",
        )

    assert token is not None
    value = str(token)
    opened = _unclosed_brace(text, token.start_pos)
    block_start = token.type == "LBRACE" or (value in ("mission", "faults") and opened is not None)
    if block_start and opened is not None:
        line, col = _line_col(text, opened)
        return Diagnostic(
            "E-SYNTAX",
            _point(file, line, col),
            "this '{' is not closed before the next block",
            f"add '}}' before line {token.line}",
        )
    span = _point(file, token.line or 1, token.column or 1, len(value.split("\n")[0]) or 1)
    before = text[: token.start_pos].rstrip(" \t")
    if before.endswith("..") or value == "..":
        where = (
            _point(file, *_line_col(text, len(before) - 2), 2) if before.endswith("..") else span
        )
        return Diagnostic(
            "E-SYNTAX", where, "'..' needs a value on both sides", "write a range as 'a .. b'"
        )
    if token.type == "RBRACE" and "NUMBER" in expected:
        return Diagnostic("E-SYNTAX", span, "a value is missing before '}'")
    if token.type == "_SEP" and "NUMBER" in expected:
        line, col = _line_col(text, len(before))
        return Diagnostic("E-SYNTAX", _point(file, line, col), "a value is missing here")
    if "NAME" in expected and value in KEYWORDS:
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"'{value}' is a keyword and cannot be used as a name",
            "choose another name",
        )
    if token.type in ("NAME", "UNIT"):
        hint = did_you_mean(value, _expected_words(parser, expected))
        if hint:
            return Diagnostic("E-SYNTAX", span, f"unknown word '{value}'", hint)
    misspelt = _misspelt_before(text, before, expected, file)
    if misspelt is not None:
        return misspelt
    if (
        "RBRACE" in expected
        and token.type in ("SECTION_KIND", "REGION_KIND")
        and "_SEP" in expected
    ):
        return Diagnostic("E-SYNTAX", span, "statements must be separated by a new line or ';'")
    if "_SEP" in expected and token.type == "NAME":
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"missing ';' or a new line before '{value}'",
            "separate statements with a new line or ';'",
        )
    if "_SEP" in expected and token.type != "_SEP" and not expected - {"_SEP", "RBRACE"}:
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"unexpected '{value}' after a complete statement",
            "separate statements with a new line or ';'",
        )
    shown = value if token.type != "_SEP" else "end of line"
    return Diagnostic(
        "E-SYNTAX",
        span,
        f"unexpected '{shown}'; expected {_describe_expected(parser, expected)}",
    )


def _misspelt_before(text: str, before: str, expected: set[str], file: str) -> Diagnostic | None:
    # `always` misspelt as `allways` lexes as the name a comparison starts
    # with, so the parser only stumbles on the word after it: name the word.
    previous = re.search(r"([A-Za-z_][A-Za-z0-9_]*)$", before)
    if previous is None or not expected <= {"IN", "CMP"} or previous.group(1) in KEYWORDS:
        return None
    hint = did_you_mean(previous.group(1), KEYWORDS)
    if hint is None:
        return None
    line, col = _line_col(text, previous.start(1))
    where = _point(file, line, col, len(previous.group(1)))
    return Diagnostic("E-SYNTAX", where, f"unknown word '{previous.group(1)}'", hint)


def _tree_depth(tree: Tree) -> int:
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((c, depth + 1) for c in node.children if isinstance(c, Tree))
    return deepest


def parse_text(text: str, file: str = "<string>") -> ast.SpecFile:
    """Parse `.mission` source text into an AST; raise `SpecError` on bad input."""
    limit = _nesting_error(text, file)
    if limit is not None:
        raise SpecError([limit], text)
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as err:
        raise SpecError([_syntax_diagnostic(err, text, file)], text) from None
    if _tree_depth(tree) > 4 * MAX_NESTING:
        diag = Diagnostic("E-LIMIT", _point(file, 1, 1), "the file is nested too deeply")
        raise SpecError([diag], text)
    builder = _ToAst(file)
    result = builder.transform(tree)
    if builder.errors:
        raise SpecError(builder.errors, text)
    return result


def read_source(path: str | Path) -> str:
    """The text of a `.mission` file; `SpecError` (E-IO) if it cannot be read as one."""
    path = Path(path)
    name = str(path)

    def fail(message: str, hint: str | None = None) -> SpecError:
        return SpecError([Diagnostic("E-IO", _point(name, 1, 1), message, hint)])

    try:
        if path.is_dir():
            raise fail("is a directory, not a .mission file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise fail(f"file is {size} bytes; the limit is {MAX_FILE_BYTES}")
        data = path.read_bytes()
    except FileNotFoundError:
        raise fail("no such file") from None
    except PermissionError:
        raise fail("permission denied") from None
    except OSError as err:
        raise fail(f"cannot read: {err.strerror or err}") from None
    if b"\x00" in data:
        raise fail("binary file (contains NUL bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line, col = _line_col(data[: err.start].decode("utf-8", "replace"), err.start)
        raise SpecError(
            [Diagnostic("E-IO", _point(name, line, col), "file is not valid UTF-8")]
        ) from None
    text = text.removeprefix("\ufeff")
    if not text.strip():
        raise fail("file is empty", "a file holds one 'mission' block")
    return text


def parse_file(path: str | Path) -> tuple[ast.SpecFile, str]:
    """Read and parse a file; returns the AST and its source text."""
    text = read_source(path)
    return parse_text(text, str(path)), text
