"""The canonical text of a `.mission` file: what ``rtaa fmt`` prints.

`format_spec` prints an AST; `format_text` formats source text and keeps its
comments. Both are idempotent, and ``parse_text(format_spec(tree)) == tree``.

The canonical style (one style, no options):

- Four spaces per level; one declaration, mission item or statement per line;
  statements are separated by new lines, never ``;``.
- Every block is written over several lines: the header ends in ``{``, each
  statement sits one level deeper, ``}`` stands alone at the header's level.
  An empty block is ``{}`` on the header's line.
- One blank line between top-level declarations. Inside a mission, one blank
  line between neighbouring items of different groups: description | road,
  traffic, start, simulation | checkpoint, restricted, goal, order | budget |
  platform | monitor, fallback | rule. No blank line after ``{`` or before
  ``}``; the faults of a schedule follow each other without blank lines.
- Single spaces around operators, ``..`` and ``->``; ``rule NAME: PATTERN``;
  ``fault NAME: TYPE {``.
- Numbers are the shortest text that reads back as the same float
  (``repr``), integral values without ``.0``: ``4``, ``0.5``, ``-3``,
  ``1e-05``, ``1.5e+300``. Units follow after one space, exactly as written.
- Strings are double-quoted with ``\\``, ``"``, new line and tab escaped as
  ``\\\\``, ``\\"``, ``\\n``, ``\\t``; every other character is kept as is.
- Formulas carry the fewest parentheses the precedence ``or < and < not <
  atom`` needs, plus the ones the parser's flattening needs: an ``and`` that
  is an operand of an ``and`` is parenthesised (``(a and b) and c`` is a
  different AST from ``a and b and c``), likewise ``or`` in ``or``. After a
  ``within`` bound without a unit, a formula that starts with a name is
  parenthesised, since the name would otherwise be read as the unit.
- Comments (`format_text`): a comment after code on its line stays at the end
  of that code's line, two spaces after it (the comment of a block written on
  one line goes to the block's header line); a comment on its own line stays
  on its own line above the statement that follows it, at that statement's
  level (above a ``}``: one level inside the block). A blank line above a
  comment, or between a comment and its statement, is kept as one blank line.
  Comment text is kept verbatim, without trailing whitespace.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

from rtaa.errors import ConfigError
from rtaa.spec import ast
from rtaa.spec.parser import parse_text
from rtaa.spec.syntax import scan_code

__all__ = ["INDENT", "format_formula", "format_pattern", "format_spec", "format_text"]

INDENT = "    "
"""One level of indentation."""

# Neighbouring mission items of different groups get a blank line between them.
_GROUPS: dict[str, str] = {
    word: group
    for group, words in {
        "world": "road traffic start simulation",
        "route": "checkpoint restricted goal order",
        "assurance": "monitor fallback",
    }.items()
    for word in words.split()
}

# Words that begin a formula without being a name (see `_guard_unit`).
_FORMULA_KEYWORDS = frozenset({"at", "in", "not", "true", "false"})
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


# --- values -----------------------------------------------------------------


def _number(value: float) -> str:
    number = float(value)
    if number != number or number in (float("inf"), float("-inf")):
        raise ConfigError(f"a .mission file cannot hold the number {number!r}")
    text = repr(number)
    return text[:-2] if text.endswith(".0") else text


def _quantity(q: ast.Quantity) -> str:
    return _number(q.value) if q.unit is None else f"{_number(q.value)} {q.unit}"


def _string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + escaped.replace("\n", "\\n").replace("\t", "\\t") + '"'


def _value(value: ast.Value) -> str:
    if isinstance(value, ast.Quantity):
        return _quantity(value)
    if isinstance(value, ast.Range):
        return f"{_quantity(value.low)} .. {_quantity(value.high)}"
    if isinstance(value, ast.Text):
        return _string(value.value)
    return value.name


# --- formulas and patterns --------------------------------------------------


def format_formula(formula: ast.Formula) -> str:
    """A state formula with the fewest parentheses that parse back to it."""
    if isinstance(formula, ast.Or):
        return " or ".join(_operand(f, (ast.Or,)) for f in formula.operands)
    if isinstance(formula, ast.And):
        return " and ".join(_operand(f, (ast.Or, ast.And)) for f in formula.operands)
    if isinstance(formula, ast.Not):
        return "not " + _operand(formula.operand, (ast.Or, ast.And))
    if isinstance(formula, ast.Bool):
        return "true" if formula.value else "false"
    if isinstance(formula, ast.At):
        return f"at {formula.region.name}"
    if isinstance(formula, ast.In):
        return f"in {formula.region.name}"
    if isinstance(formula, ast.Compare):
        return f"{formula.var.name} {formula.op} {_quantity(formula.value)}"
    return f"{formula.var.name} in {_value(formula.range)}"


def _operand(formula: ast.Formula, bracketed: tuple[type, ...]) -> str:
    text = format_formula(formula)
    return f"({text})" if isinstance(formula, bracketed) else text


def _guard_unit(within: ast.Quantity, formula: ast.Formula) -> str:
    # `within 25 lane == 1` would lex `lane` as the unit of 25.
    text = format_formula(formula)
    word = _WORD.match(text)
    if within.unit is None and word and word.group() not in _FORMULA_KEYWORDS:
        return f"({text})"
    return text


def format_pattern(pattern: ast.Pattern) -> str:
    """A rule's temporal pattern as written after ``rule NAME:``."""
    if isinstance(pattern, ast.Always):
        return f"always {format_formula(pattern.formula)}"
    if isinstance(pattern, ast.Never):
        return f"never {format_formula(pattern.formula)}"
    if isinstance(pattern, ast.Eventually):
        if pattern.within is None:
            return f"eventually {format_formula(pattern.formula)}"
        bound = _quantity(pattern.within)
        return f"eventually within {bound} {_guard_unit(pattern.within, pattern.formula)}"
    if isinstance(pattern, ast.Before):
        return f"{format_formula(pattern.first)} before {format_formula(pattern.second)}"
    bound = _quantity(pattern.within)
    response = _guard_unit(pattern.within, pattern.response)
    return f"whenever {format_formula(pattern.trigger)} then eventually within {bound} {response}"


def _statement(statement: ast.Statement) -> str:
    if isinstance(statement, ast.Setting):
        return f"{statement.key.name} {_value(statement.value)}"
    if isinstance(statement, ast.Stretch):
        end = "" if statement.end is None else f" to {_quantity(statement.end)}"
        return f"from {_quantity(statement.start)}{end}"
    if isinstance(statement, ast.Constraint):
        return f"{statement.key.name} {statement.op} {_quantity(statement.value)}"
    return f"active when {format_formula(statement.formula)}"


# --- the layout: a list of lines, each knowing the node it stands for ----------


@dataclass(frozen=True)
class _Line:
    depth: int
    text: str
    role: Literal["leaf", "open", "close"]
    node: ast.Node
    gap: bool = False
    """A blank line goes above this line."""


@dataclass
class _Layout:
    """Builds the lines of a file; `expand(node)` forces an empty block open."""

    expand: Callable[[ast.Node], bool] = lambda node: False
    lines: list[_Line] = field(default_factory=list)

    def file(self, tree: ast.SpecFile) -> list[_Line]:
        for i, decl in enumerate(tree.declarations):
            if isinstance(decl, ast.MissionDecl):
                self.container(f"mission {decl.name.name}", decl, decl.items, 0, i > 0)
            else:
                header = f"faults {decl.name.name} for {decl.mission.name}"
                self.container(header, decl, decl.faults, 0, i > 0)
        return self.lines

    def container(
        self, header: str, node: ast.Node, children: tuple, depth: int, gap: bool
    ) -> None:
        if not children and not self.expand(node):
            self.lines.append(_Line(depth, header + " {}", "leaf", node, gap))
            return
        self.lines.append(_Line(depth, header + " {", "open", node, gap))
        previous: str | None = None
        for child in children:
            group = _group(child)
            self.child(child, depth + 1, previous is not None and group != previous)
            previous = group
        self.lines.append(_Line(depth, "}", "close", node))

    def child(self, node: ast.Node, depth: int, gap: bool) -> None:
        if isinstance(node, ast.Section):
            self.container(node.kind, node, node.body.statements, depth, gap)
        elif isinstance(node, ast.Region):
            self.container(f"{node.kind} {node.name.name}", node, node.body.statements, depth, gap)
        elif isinstance(node, ast.Fallback) and not node.body.statements:
            self.lines.append(_Line(depth, f"fallback {node.kind.name}", "leaf", node, gap))
        elif isinstance(node, ast.Fallback):
            self.container(f"fallback {node.kind.name}", node, node.body.statements, depth, gap)
        elif isinstance(node, ast.Fault):
            header = f"fault {node.name.name}: {node.kind.name}"
            self.container(header, node, node.body.statements, depth, gap)
        else:
            self.lines.append(_Line(depth, _leaf(node), "leaf", node, gap))


_ITEM_WORDS: dict[type, str] = {
    ast.Description: "description",
    ast.Order: "order",
    ast.Fallback: "fallback",
    ast.Rule: "rule",
}


def _group(node: ast.Node) -> str:
    """The blank-line group of a mission item; statements and faults share ``""``."""
    word = node.kind if isinstance(node, ast.Section | ast.Region) else _ITEM_WORDS.get(type(node))
    return _GROUPS.get(word, word) if word else ""


def _leaf(node: ast.Node) -> str:
    if isinstance(node, ast.Description):
        return f"description {_string(node.text.value)}"
    if isinstance(node, ast.Order):
        return "order " + " -> ".join(name.name for name in node.names)
    if isinstance(node, ast.Rule):
        return f"rule {node.name.name}: {format_pattern(node.pattern)}"
    return _statement(node)  # type: ignore[arg-type]


def format_spec(tree: ast.SpecFile) -> str:
    """The canonical text of an AST (no comments: the AST holds none)."""
    out: list[str] = []
    for line in _Layout().file(tree):
        if line.gap:
            out.append("")
        out.append(INDENT * line.depth + line.text)
    return "\n".join(out) + "\n" if out else ""


# --- comments -----------------------------------------------------------------


@dataclass(frozen=True)
class _Comment:
    offset: int
    line: int
    text: str
    own_line: bool
    """Nothing but whitespace precedes it on its line."""
    blank_above: bool


class _Source:
    """Offsets of the source's lines, braces and comments (strings skipped)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.line_starts = [0, *(i + 1 for i, c in enumerate(text) if c == "\n")]
        self.opens: list[int] = []
        self.close_of: dict[int, int] = {}
        self.comments: list[_Comment] = []
        self._scan()

    def _scan(self) -> None:
        text, stack = self.text, []
        for offset, c in scan_code(text, comments=True):
            if c == "{":
                self.opens.append(offset)
                stack.append(offset)
            elif c == "}" and stack:
                self.close_of[stack.pop()] = offset
            elif c == "#":
                self.comments.append(self._comment(offset))

    def _comment(self, offset: int) -> _Comment:
        line = self.line_of(offset)
        start = self.line_starts[line - 1]
        end = self.text.find("\n", offset)
        body = self.text[offset : len(self.text) if end < 0 else end].rstrip()
        return _Comment(
            offset,
            line,
            body,
            own_line=not self.text[start:offset].strip(),
            blank_above=line > 1 and self.is_blank(line - 1),
        )

    def line_of(self, offset: int) -> int:
        return bisect.bisect_right(self.line_starts, offset)

    def is_blank(self, line: int) -> bool:
        start = self.line_starts[line - 1]
        end = self.text.find("\n", start)
        return not self.text[start : len(self.text) if end < 0 else end].strip()

    def start(self, node: ast.Node) -> int:
        return self.line_starts[node.span.line - 1] + node.span.column - 1

    def end(self, node: ast.Node) -> int:
        return self.line_starts[node.span.end_line - 1] + node.span.end_column - 1

    def braces(self, node: ast.Node) -> tuple[int, int]:
        """The offsets of the ``{`` and ``}`` of a declaration, section, region or fault."""
        brace = self.opens[bisect.bisect_left(self.opens, self.start(node))]
        return brace, self.close_of[brace]


def _anchor(line: _Line, src: _Source) -> tuple[int, int]:
    """The source offsets a formatted line stands for: [start, end)."""
    if line.role == "leaf":
        return src.start(line.node), src.end(line.node)
    opening, closing = src.braces(line.node)
    if line.role == "open":
        return src.start(line.node), opening + 1
    return closing, closing + 1


@dataclass
class _Placement:
    """Where each comment goes: above line i (`leading[i]`, the last entry is
    the end of the file) or at the end of line i (`trailing[i]`)."""

    leading: list[list[_Comment]]
    trailing: list[_Comment | None]

    def trail(self, i: int, comment: _Comment) -> None:
        # Only a header can collect two (`mission x  # a` NEWLINE `{  # b`): the
        # second goes on its own line below, which keeps the comments in order.
        if self.trailing[i] is None:
            self.trailing[i] = comment
        else:
            self.leading[i + 1].append(replace(comment, own_line=True, blank_above=False))


def _place(lines: list[_Line], starts: list[int], ends: list[int], src: _Source) -> _Placement:
    placed = _Placement([[] for _ in range(len(lines) + 1)], [None] * len(lines))
    opened = {id(line.node): i for i, line in enumerate(lines) if line.role == "open"}
    for comment in src.comments:
        i = bisect.bisect_right(starts, comment.offset) - 1
        if i >= 0 and lines[i].role == "open" and comment.offset < ends[i]:
            # Between a header and its `{`: as if written just after the `{`.
            if comment.own_line:
                placed.leading[i + 1].append(comment)
            else:
                placed.trail(i, comment)
            continue
        j = bisect.bisect_right(ends, comment.offset) - 1
        if comment.own_line or j < 0:
            placed.leading[i + 1].append(comment)
            continue
        line = lines[j]
        if line.role == "close" and src.line_of(src.braces(line.node)[0]) == comment.line:
            j = opened[id(line.node)]  # a block written on one line: to its header
        placed.trail(j, comment)
    return placed


@dataclass
class _Printer:
    """Emits lines and comments, collapsing blank lines."""

    out: list[str] = field(default_factory=list)
    after_open: bool = True

    def blank(self) -> None:
        if self.out and not self.after_open and self.out[-1]:
            self.out.append("")

    def emit(self, depth: int, text: str, opens: bool = False) -> None:
        self.out.append(INDENT * depth + text)
        self.after_open = opens

    def comments(self, depth: int, comments: list[_Comment]) -> None:
        for comment in comments:
            if comment.blank_above:
                self.blank()
            self.emit(depth, comment.text)


def format_text(text: str, file: str = "<string>") -> str:
    """The canonical text of `.mission` source with its comments kept (see the
    module docstring for where they go); `SpecError` if it does not parse."""
    tree = parse_text(text, file)
    src = _Source(text)
    offsets = [c.offset for c in src.comments]

    def holds_comment(node: ast.Node) -> bool:
        first = bisect.bisect_left(offsets, src.start(node))
        return first < len(offsets) and offsets[first] < src.braces(node)[1]

    lines = _Layout(expand=holds_comment).file(tree)
    anchors = [_anchor(line, src) for line in lines]
    starts = [start for start, _ in anchors]
    placed = _place(lines, starts, [end for _, end in anchors], src)

    printer = _Printer()
    for i, line in enumerate(lines):
        if line.gap:
            printer.blank()
        leading = placed.leading[i]
        printer.comments(line.depth + (line.role == "close"), leading)
        above = src.line_of(starts[i]) - 1
        if leading and line.role != "close" and above > leading[-1].line and src.is_blank(above):
            printer.blank()
        comment = placed.trailing[i]
        suffix = "" if comment is None else f"  {comment.text}"
        printer.emit(line.depth, line.text + suffix, opens=line.role == "open")
    printer.comments(0, placed.leading[-1])
    return "\n".join(printer.out) + "\n" if printer.out else ""
