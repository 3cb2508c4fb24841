"""Semantic checks on the AST: values, units, settings of a block.

`Checker` collects diagnostics instead of raising, so one run reports every
error of a file. `read_block` reads a block against a schema (which settings
it allows, of which kind) and converts every value to SI; `rtaa.spec.compile`
builds the `Mission` from what it returns.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any

from rtaa.errors import did_you_mean
from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.limits import block_of, out_of_range
from rtaa.spec.units import DIMENSIONS, UNITS, example, to_si, units_of

__all__ = ["Checker", "Field", "define_once", "read_block"]

# Kinds of value a setting may take, besides the physical dimensions of units.py.
COUNT = "count"  # a bare non-negative number (vehicles, density, horizon)
LANE = "lane"  # a bare integer lane index
LANES = "lanes"  # a lane index or a range of lane indices
NAME = "name"  # an identifier
TEXT = "text"  # a string
DURATION = "duration"  # a time, or `persistent`


@dataclass
class Checker:
    """Collects diagnostics for one file."""

    file: str
    diagnostics: list[Diagnostic] = field(default_factory=list)

    def error(self, code: str, node: ast.Node | ast.Span, message: str, hint: str | None = None):
        """Record a diagnostic at `node`'s span."""
        span = node if isinstance(node, ast.Span) else node.span
        self.diagnostics.append(Diagnostic(code, span, message, hint))

    @property
    def failed(self) -> bool:
        """True once any error (not warning) has been recorded."""
        return any(d.code.startswith("E-") for d in self.diagnostics)

    # --- values ---------------------------------------------------------------

    def quantity(self, q: ast.Quantity, dimension: str) -> float | None:
        """`q` converted to SI if it is a quantity of `dimension`, else a diagnostic."""
        if not math.isfinite(q.value):
            self.error("E-RANGE", q, "number is too large", "use a finite number")
            return None
        if q.unit is None:
            self.error(
                "E-UNIT",
                q,
                f"expected a {dimension}, found a bare number",
                f"write '{example(q.value, dimension)}'",
            )
            return None
        unit = UNITS.get(q.unit)
        if unit is None:
            hint = did_you_mean(q.unit, UNITS) or f"units of {dimension}: " + ", ".join(
                units_of(dimension)
            )
            self.error("E-UNIT", q, f"unknown unit '{q.unit}'", hint)
            return None
        if unit.dimension != dimension:
            self.error(
                "E-UNIT",
                q,
                f"expected a {dimension}, found a {unit.dimension} ('{q.unit}')",
                f"units of {dimension}: " + ", ".join(units_of(dimension)),
            )
            return None
        si = to_si(q.value, unit)
        if si is None:
            self.error(
                "E-RANGE",
                q,
                f"{q.value:g} {q.unit} is too large in {DIMENSIONS[dimension]}",
                f"numbers must lie within ±{sys.float_info.max:.3g} after conversion",
            )
        return si

    def number(self, q: ast.Quantity, what: str, integer: bool = False) -> float | None:
        """A bare number (no unit); an integer when `integer`."""
        if not math.isfinite(q.value):
            self.error("E-RANGE", q, "number is too large", "use a finite number")
            return None
        if q.unit is not None:
            self.error(
                "E-UNIT", q, f"{what} takes no unit, found '{q.unit}'", f"write '{q.value:g}'"
            )
            return None
        if integer and q.value != int(q.value):
            self.error("E-RANGE", q, f"{what} must be a whole number, found {q.value:g}")
            return None
        return q.value

    def value(self, value: ast.Value, kind: str, what: str) -> object:
        """Convert a setting's value of `kind`; None after a diagnostic."""
        if kind in DIMENSIONS:
            if isinstance(value, ast.Quantity):
                return self.quantity(value, kind)
            return self._wrong(value, f"a {kind}", what, example(1, kind))
        if kind in (COUNT, LANE):
            if isinstance(value, ast.Quantity):
                return self.number(value, what, integer=kind == LANE)
            return self._wrong(value, "a number", what)
        if kind == LANES:
            if isinstance(value, ast.Quantity):
                lane = self.number(value, what, integer=True)
                return None if lane is None else (int(lane), int(lane))
            if isinstance(value, ast.Range):
                low = self.number(value.low, what, integer=True)
                high = self.number(value.high, what, integer=True)
                if low is None or high is None:
                    return None
                if low > high:
                    self.error(
                        "E-RANGE",
                        value,
                        f"lane range {low:g} .. {high:g} is inverted",
                        f"write '{high:g} .. {low:g}'",
                    )
                    return None
                return (int(low), int(high))
            return self._wrong(value, "a lane or a range of lanes", what, "2 .. 3")
        if kind == NAME:
            return (
                value.name if isinstance(value, ast.Ident) else self._wrong(value, "a name", what)
            )
        if kind == TEXT:
            if isinstance(value, ast.Text):
                return value.value
            return self._wrong(value, "a string", what, '"..."')
        if kind == DURATION:
            if isinstance(value, ast.Ident):
                if value.name == "persistent":
                    return math.inf
                hint = did_you_mean(value.name, ["persistent"]) or "write 'persistent' or a time"
                self.error("E-UNKNOWN", value, f"unknown duration '{value.name}'", hint)
                return None
            if isinstance(value, ast.Quantity):
                return self.quantity(value, "time")
            return self._wrong(value, "'persistent' or a time", what)
        raise ValueError(f"unknown value kind {kind!r}")

    def _wrong(self, value: ast.Value, expected: str, what: str, sample: str | None = None) -> Any:
        found = {
            ast.Quantity: "a number",
            ast.Range: "a range",
            ast.Text: "a string",
            ast.Ident: "a name",
        }[type(value)]
        hint = f"for example '{what} {sample}'" if sample else None
        self.error("E-KIND", value, f"'{what}' takes {expected}, found {found}", hint)
        return None


@dataclass(frozen=True)
class Field:
    """One setting a block allows: its kind, and what its value must satisfy."""

    kind: str
    required: bool = False
    positive: bool = False
    """The value must be > 0."""
    integer: bool = False
    """The value must be a whole number."""


STRETCH = "from"  # the key a `from a [to b]` statement is stored under
ACTIVE = "active when"  # the key an `active when` statement is stored under


def read_block(
    checker: Checker,
    block: ast.Block,
    what: str,
    fields: dict[str, Field],
    owner: ast.Node,
) -> dict[str, tuple[Any, ast.Node]]:
    """Read `block` (called `what` in messages) against `fields`.

    Returns each present setting's converted value (None where a diagnostic
    was recorded) with its node. `fields` may contain `STRETCH` (a `from a [to
    b]` statement, value ``(start, end | None)``), `ACTIVE` (an `active when`
    formula, value the AST formula) and constraint keys of kind ``">=" +
    dimension`` (``gap >= 5 m``).
    """
    out: dict[str, tuple[Any, ast.Node]] = {}
    unknown: list[str] = []
    for stmt in block.statements:
        key, node = _key(stmt)
        spec = fields.get(key)
        if spec is None:
            _unknown(checker, stmt, key, what, fields)
            unknown.append(key)
            continue
        if key in out:
            first = out[key][1].span
            checker.error(
                "E-DUPLICATE",
                stmt,
                f"'{key}' is set twice in {what}",
                f"first set at line {first.line}",
            )
            continue
        value = _convert(checker, stmt, spec, key)
        value = _bounded(checker, stmt, spec, key, value)
        out[key] = (_in_range(checker, stmt, what, key, value), node)
    for key, spec in fields.items():
        misspelt = any(did_you_mean(u, [key]) for u in unknown)  # already has a hint
        if spec.required and key not in out and not misspelt:
            sample = "from 100 m to 200 m" if key == STRETCH else key
            checker.error(
                "E-MISSING",
                owner,
                f"{what} needs '{key}'",
                f"add '{sample} ...'" if key != STRETCH else f"add '{sample}'",
            )
    return out


def _bounded(checker: Checker, stmt: ast.Statement, spec: Field, key: str, value):
    if not isinstance(value, float):
        return value
    if spec.integer and value != int(value):
        checker.error("E-RANGE", stmt, f"'{key}' must be a whole number, found {value:g}")
        return None
    if spec.positive and value <= 0:
        checker.error("E-RANGE", stmt, f"'{key}' must be positive, found {value:g}")
        return None
    if value < 0 and spec.kind in (COUNT, LANE, "length", "speed", "time", "fuel", "frequency"):
        checker.error("E-RANGE", stmt, f"'{key}' must not be negative, found {value:g}")
        return None
    return value


def _in_range(checker: Checker, stmt: ast.Statement, what: str, key: str, value):
    """`value`, or None after an E-RANGE when it lies outside `rtaa.spec.limits.LIMITS`."""
    if value is None:
        return None
    reason = out_of_range(block_of(what), key, value)
    if reason is None:
        return value
    checker.error("E-RANGE", stmt, reason, "the ranges are listed in docs/language.md")
    return None


def _key(stmt: ast.Statement) -> tuple[str, ast.Node]:
    if isinstance(stmt, ast.Setting | ast.Constraint):
        return stmt.key.name, stmt
    if isinstance(stmt, ast.Stretch):
        return STRETCH, stmt
    return ACTIVE, stmt


def _unknown(checker: Checker, stmt: ast.Statement, key: str, what: str, fields) -> None:
    if isinstance(stmt, ast.Stretch):
        checker.error("E-UNKNOWN", stmt, f"{what} has no 'from ... to ...' stretch")
    elif isinstance(stmt, ast.Activation):
        checker.error("E-UNKNOWN", stmt, f"'active when' belongs in a fault, not in {what}")
    elif isinstance(stmt, ast.Constraint) and key not in fields:
        hint = did_you_mean(key, fields)
        checker.error("E-UNKNOWN", stmt.key, f"unknown limit '{key}' in {what}", hint)
    else:
        names = [k for k in fields if k not in (STRETCH, ACTIVE)]
        hint = did_you_mean(key, names) or ("allowed here: " + ", ".join(names) if names else None)
        checker.error("E-UNKNOWN", stmt.key, f"unknown setting '{key}' in {what}", hint)


def _convert(checker: Checker, stmt: ast.Statement, spec: Field, key: str) -> object:
    if isinstance(stmt, ast.Stretch):
        start = checker.quantity(stmt.start, "length")
        end = None if stmt.end is None else checker.quantity(stmt.end, "length")
        if start is None or (stmt.end is not None and end is None):
            return None
        if end is not None and end < start:
            checker.error(
                "E-RANGE",
                stmt,
                f"stretch from {start:g} m to {end:g} m is inverted",
                "the start must not lie after the end",
            )
            return None
        return (start, end)
    if isinstance(stmt, ast.Activation):
        return stmt.formula
    if isinstance(stmt, ast.Constraint):
        if not spec.kind.startswith(">="):
            checker.error(
                "E-KIND", stmt, f"'{key}' is a setting, not a limit", f"write '{key} <value>'"
            )
            return None
        if stmt.op != ">=":
            checker.error(
                "E-UNKNOWN",
                stmt,
                f"platform limits are lower bounds, found '{stmt.op}'",
                f"write '{key} >= ...'",
            )
            return None
        return checker.quantity(stmt.value, spec.kind[2:])
    if spec.kind.startswith(">="):
        checker.error("E-KIND", stmt, f"'{key}' is a limit", f"write '{key} >= ...'")
        return None
    return checker.value(stmt.value, spec.kind, key)


def define_once(
    checker: Checker,
    seen: dict[str, Any],
    key: str,
    node: ast.Node,
    what: str,
    at: ast.Node | None = None,
) -> None:
    """Record `node` as the definition of `key`, or report it as a duplicate."""
    if key in seen:
        checker.error(
            "E-DUPLICATE",
            at or node,
            f"{what} is defined twice",
            f"first defined at line {seen[key].span.line}",
        )
    else:
        seen[key] = node
