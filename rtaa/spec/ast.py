"""The abstract syntax of `.mission` files.

Every node is a frozen dataclass carrying a `Span`. Spans never take part in
equality, so two ASTs compare equal when they say the same thing, wherever it
was written: this is what makes ``parse(format(ast)) == ast`` a law.

Quantities keep the unit exactly as written (``km/h``, ``min``); conversion to
SI happens in `rtaa.spec.units` during compilation, so the AST round-trips.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

__all__ = [
    "NO_SPAN",
    "Activation",
    "Always",
    "And",
    "At",
    "Before",
    "Block",
    "Bool",
    "Compare",
    "Constraint",
    "Declaration",
    "Description",
    "Eventually",
    "Fallback",
    "Fault",
    "FaultSchedule",
    "Formula",
    "Ident",
    "In",
    "InRange",
    "MissionDecl",
    "MissionItem",
    "Never",
    "Node",
    "Not",
    "Or",
    "Order",
    "Pattern",
    "Quantity",
    "Range",
    "Region",
    "Rule",
    "Section",
    "Setting",
    "Span",
    "SpecFile",
    "Statement",
    "Stretch",
    "Text",
    "Value",
    "Whenever",
]


@dataclass(frozen=True, order=True)
class Span:
    """Where a node was written: 1-based line and column, end exclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


NO_SPAN = Span("<generated>", 0, 0, 0, 0)


@dataclass(frozen=True)
class Node:
    """Base of every AST node; `span` is excluded from equality and repr."""

    span: Span = field(default=NO_SPAN, compare=False, repr=False, kw_only=True)


# --- values -----------------------------------------------------------------


@dataclass(frozen=True)
class Ident(Node):
    """A name as written: a mission, region, rule, fault, setting or variable."""

    name: str


@dataclass(frozen=True)
class Quantity(Node):
    """A number with the unit it was written with; ``unit is None`` for a bare number."""

    value: float
    unit: str | None = None


@dataclass(frozen=True)
class Range(Node):
    """``low .. high``: inclusive, both ends of one dimension (checked later)."""

    low: Quantity
    high: Quantity


@dataclass(frozen=True)
class Text(Node):
    """A string literal (free text: descriptions, hazards), unescaped."""

    value: str


Value: TypeAlias = Quantity | Range | Text | Ident


# --- state formulas ---------------------------------------------------------


@dataclass(frozen=True)
class Bool(Node):
    """``true`` or ``false``."""

    value: bool


@dataclass(frozen=True)
class At(Node):
    """``at N``: in checkpoint or goal N's region and lane."""

    region: Ident


@dataclass(frozen=True)
class In(Node):
    """``in N``: the ego footprint overlaps region N."""

    region: Ident


@dataclass(frozen=True)
class Compare(Node):
    """``var OP value`` with OP one of ``< <= > >= == !=``."""

    var: Ident
    op: str
    value: Quantity


@dataclass(frozen=True)
class InRange(Node):
    """``var in a .. b``, which means ``var >= a and var <= b``."""

    var: Ident
    range: Range


@dataclass(frozen=True)
class Not(Node):
    """``not P``."""

    operand: Formula


@dataclass(frozen=True)
class And(Node):
    """``P and Q and ...``: two or more operands, flattened left to right."""

    operands: tuple[Formula, ...]


@dataclass(frozen=True)
class Or(Node):
    """``P or Q or ...``: two or more operands, flattened left to right."""

    operands: tuple[Formula, ...]


Formula: TypeAlias = Bool | At | In | Compare | InRange | Not | And | Or


# --- rule patterns ----------------------------------------------------------


@dataclass(frozen=True)
class Always(Node):
    """``always P``."""

    formula: Formula


@dataclass(frozen=True)
class Never(Node):
    """``never P`` (= ``always not P``)."""

    formula: Formula


@dataclass(frozen=True)
class Eventually(Node):
    """``eventually [within t] P``."""

    formula: Formula
    within: Quantity | None = None


@dataclass(frozen=True)
class Before(Node):
    """``P before Q``: Q does not hold before P has held once."""

    first: Formula
    second: Formula


@dataclass(frozen=True)
class Whenever(Node):
    """``whenever P then eventually within t Q``."""

    trigger: Formula
    within: Quantity
    response: Formula


Pattern: TypeAlias = Always | Never | Eventually | Before | Whenever


# --- block statements -------------------------------------------------------


@dataclass(frozen=True)
class Setting(Node):
    """``key value`` inside a block (``lanes 4``, ``target A``, ``hazard "..."``)."""

    key: Ident
    value: Value


@dataclass(frozen=True)
class Stretch(Node):
    """``from a [to b]``: a longitudinal stretch of road."""

    start: Quantity
    end: Quantity | None = None


@dataclass(frozen=True)
class Constraint(Node):
    """``key OP value`` inside a block (``gap >= 5 m`` in ``platform``)."""

    key: Ident
    op: str
    value: Quantity


@dataclass(frozen=True)
class Activation(Node):
    """``active when P`` inside a fault."""

    formula: Formula


Statement: TypeAlias = Setting | Stretch | Constraint | Activation


@dataclass(frozen=True)
class Block(Node):
    """``{ statement; statement ... }``."""

    statements: tuple[Statement, ...] = ()


# --- mission items ----------------------------------------------------------


@dataclass(frozen=True)
class Description(Node):
    """``description "..."``."""

    text: Text


@dataclass(frozen=True)
class Section(Node):
    """An unnamed block: ``road``, ``traffic``, ``start``, ``goal``, ``budget``,
    ``platform`` or ``monitor``; `kind` is that keyword."""

    kind: str
    body: Block


@dataclass(frozen=True)
class Region(Node):
    """A named region: `kind` is ``checkpoint`` or ``restricted``."""

    kind: str
    name: Ident
    body: Block


@dataclass(frozen=True)
class Order(Node):
    """``order A -> B -> C`` (two or more checkpoints)."""

    names: tuple[Ident, ...]


@dataclass(frozen=True)
class Fallback(Node):
    """``fallback KIND { ... }``, or ``fallback KIND`` with no settings (an empty block)."""

    kind: Ident
    body: Block


@dataclass(frozen=True)
class Rule(Node):
    """``rule NAME: PATTERN``."""

    name: Ident
    pattern: Pattern


MissionItem: TypeAlias = Description | Section | Region | Order | Fallback | Rule


@dataclass(frozen=True)
class MissionDecl(Node):
    """``mission NAME { item ... }``, items in the order written."""

    name: Ident
    items: tuple[MissionItem, ...] = ()


@dataclass(frozen=True)
class Fault(Node):
    """``fault NAME: TYPE { ... }``; `kind` is the fault type as written."""

    name: Ident
    kind: Ident
    body: Block


@dataclass(frozen=True)
class FaultSchedule(Node):
    """``faults NAME for MISSION { fault ... }``."""

    name: Ident
    mission: Ident
    faults: tuple[Fault, ...] = ()


Declaration: TypeAlias = MissionDecl | FaultSchedule


@dataclass(frozen=True)
class SpecFile(Node):
    """A whole file: its top-level declarations in the order written."""

    declarations: tuple[Declaration, ...] = ()
