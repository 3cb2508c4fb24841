"""What the language server knows about one open `.mission` document.

Pure analysis, no protocol: the diagnostics `rtaa check` reports for the text,
the checkpoint and region names with every place they are written, and what a
hover shows at a place. Positions are rtaa's (1-based line and column, in
characters); `rtaa.lsp.server` converts them to the protocol's.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field

from rtaa.errors import SpecError
from rtaa.spec import ast
from rtaa.spec import mission as m
from rtaa.spec.compile import CheckResult, check_text
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.formula import VARIABLES
from rtaa.spec.parser import decode_source, parse_text
from rtaa.spec.units import DIMENSIONS, UNITS, to_si

__all__ = ["GOAL", "Document", "Symbol", "check_document"]

GOAL = "goal"
"""The name formulas use for the goal region (``at goal``)."""

_MEANING = {
    "lane": "the ego's current lane index (0 is the leftmost)",
    "speed": "the ego's speed",
    "gap": "the distance to the nearest vehicle",
    "ttc": "the time-to-collision to the vehicle ahead",
    "position": "the longitudinal position of the ego's centre",
    "time": "the mission time since the start, counted in whole frames",
    "fuel": "the fuel used since the start",
}


def check_document(text: str, file: str, fallback_kinds: Collection[str] | None) -> CheckResult:
    """`rtaa check` of a document's text: the file checks of `read_source` (binary,
    not UTF-8, CR-only, empty) on the text's bytes, then `check_text`.

    Bytes an editor could not decode arrive as lone surrogates (Python's
    ``surrogateescape``) and are read back as the bytes they were.
    """
    try:
        data = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:
        data = text.encode("utf-8", "replace")
    try:
        decoded = decode_source(data, file)
    except SpecError as err:
        return CheckResult(file, None, err.diagnostics)
    return check_text(decoded, file, fallback_kinds)


@dataclass(frozen=True)
class Symbol:
    """A checkpoint, restricted region or the goal: where it is declared and used."""

    name: str
    kind: str
    """``checkpoint``, ``restricted`` or ``goal``."""
    declaration: ast.Span
    """The declared name (for the goal, its ``goal`` keyword)."""
    references: list[ast.Span] = field(default_factory=list)

    @property
    def spans(self) -> list[ast.Span]:
        """The declaration and every reference."""
        return [self.declaration, *self.references]


class Document:
    """One version of an open document, analysed once."""

    def __init__(self, text: str, file: str, fallback_kinds: Collection[str] | None) -> None:
        self.text = text
        self.file = file
        self.result = check_document(text, file, fallback_kinds)
        self.tree = _parse(self.result)
        self.symbols: dict[str, Symbol] = {}
        self.quantities: list[ast.Quantity] = []
        self.variables: list[ast.Ident] = []
        if self.tree is not None:
            self._collect(self.tree)

    @property
    def diagnostics(self) -> tuple[Diagnostic, ...]:
        """Exactly what ``rtaa check`` reports for the text."""
        return self.result.diagnostics

    @property
    def mission(self) -> m.Mission | None:
        """The compiled mission, when the text has no errors."""
        return self.result.mission

    # --- names -----------------------------------------------------------------

    def symbol_at(self, line: int, column: int) -> Symbol | None:
        """The symbol whose declaration or reference covers the place, if any."""
        for symbol in self.symbols.values():
            if any(_covers(s, line, column) for s in symbol.spans):
                return symbol
        return None

    def _collect(self, tree: ast.SpecFile) -> None:
        for node in _walk(tree):
            if isinstance(node, ast.Region):
                self.symbols.setdefault(
                    node.name.name, Symbol(node.name.name, node.kind, node.name.span)
                )
            elif isinstance(node, ast.Section) and node.kind == GOAL:
                s = node.span
                keyword = ast.Span(s.file, s.line, s.column, s.line, s.column + len(GOAL))
                self.symbols.setdefault(GOAL, Symbol(GOAL, GOAL, keyword))
        for node in _walk(tree):
            if isinstance(node, ast.At | ast.In):
                self._refer(node.region)
            elif isinstance(node, ast.Order):
                for ident in node.names:
                    self._refer(ident)
            elif isinstance(node, ast.Setting) and node.key.name == "target":
                if isinstance(node.value, ast.Ident):
                    self._refer(node.value)
            elif isinstance(node, ast.Quantity):
                self.quantities.append(node)
            elif isinstance(node, ast.Compare | ast.InRange) and node.var.name in VARIABLES:
                self.variables.append(node.var)

    def _refer(self, ident: ast.Ident) -> None:
        symbol = self.symbols.get(ident.name)
        if symbol is not None:
            symbol.references.append(ident.span)

    # --- hover -----------------------------------------------------------------

    def hover(self, line: int, column: int) -> tuple[str, ast.Span] | None:
        """Markdown for the place (a region name, a state variable, a quantity), and
        the span it describes."""
        symbol = self.symbol_at(line, column)
        if symbol is not None:
            span = next(s for s in symbol.spans if _covers(s, line, column))
            return self._describe(symbol), span
        for var in self.variables:
            if _covers(var.span, line, column):
                dimension = VARIABLES[var.name]
                kind = f"{dimension}, in {DIMENSIONS[dimension]}" if dimension in DIMENSIONS else (
                    "a whole number, no unit")  # fmt: skip
                return f"**{var.name}**: {_MEANING[var.name]}; {kind}", var.span
        for q in sorted(self.quantities, key=lambda q: _width(q.span)):
            if _covers(q.span, line, column):
                return _describe_quantity(q), q.span
        return None

    def _describe(self, symbol: Symbol) -> str:
        mission = self.mission
        if symbol.kind == "checkpoint" and mission is not None:
            c = next((c for c in mission.checkpoints if c.name == symbol.name), None)
            if c is not None:
                by = f", by {c.deadline:g} s" if c.deadline is not None else ""
                return (f"**checkpoint {c.name}**: lane {c.lane}, {_stretch(c.start, c.end)}{by}"
                        f"\n\n`at {c.name}`: in lane {c.lane} while {_stretch(c.start, c.end)}")
        if symbol.kind == "restricted" and mission is not None:
            r = next((r for r in mission.restricted if r.name == symbol.name), None)
            if r is not None:
                lanes = f"lanes {r.lanes[0]} .. {r.lanes[1]}"
                return (f"**restricted {r.name}**: {lanes}, {_stretch(r.start, r.end)}"
                        f"\n\n`in {r.name}`: the footprint overlaps {lanes} while "
                        f"{_stretch(r.start, r.end)}")
        if symbol.kind == GOAL and mission is not None:
            g = mission.goal
            lanes = f"lanes {g.lanes[0]} .. {g.lanes[1]}" if g.lanes else "any lane"
            return f"**goal**: {_stretch(g.start, g.end)}, {lanes}"
        return f"**{symbol.kind} {symbol.name}** (line {symbol.declaration.line})"


def _describe_quantity(q: ast.Quantity) -> str:
    if q.unit is None:
        return f"`{q.value:g}`: a bare number"
    unit = UNITS.get(q.unit)
    if unit is None:
        return f"`{q.value:g} {q.unit}`: unknown unit '{q.unit}'"
    si = to_si(q.value, unit)
    value = "beyond the largest double" if si is None else f"{si:.17g}"
    return f"`{q.value:g} {q.unit}`: {unit.dimension}, {value} {DIMENSIONS[unit.dimension]} in SI"


def _stretch(start: float, end: float) -> str:
    if math.isinf(end):
        return f"position ≥ {start:g} m"
    return f"{start:g} m ≤ position ≤ {end:g} m"


def _covers(span: ast.Span, line: int, column: int) -> bool:
    """Whether the place is inside the span (its end column counts: a cursor just
    after a name is still on it)."""
    return (span.line, span.column) <= (line, column) <= (span.end_line, span.end_column)


def _width(span: ast.Span) -> tuple[int, int]:
    return (span.end_line - span.line, span.end_column - span.column)


def _parse(result: CheckResult) -> ast.SpecFile | None:
    if result.source is None:
        return None
    try:
        return parse_text(result.source, result.file)
    except SpecError:
        return None


def _walk(node: object) -> Iterator[ast.Node]:
    """Every AST node under `node`, parents first."""
    if isinstance(node, ast.Node):
        yield node
        for f in dataclasses.fields(node):
            if f.name != "span":
                yield from _walk(getattr(node, f.name))
    elif isinstance(node, tuple):
        for item in node:
            yield from _walk(item)
