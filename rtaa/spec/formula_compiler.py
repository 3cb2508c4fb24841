"""AST formulas and patterns → compiled `rtaa.spec.formula` objects (SI units).

Region names are resolved here, so a compiled atom carries its geometry:
``at A`` becomes an `AtRegion` with A's lane and stretch, ``in R1`` an
`Overlaps` with R1's lateral band.
"""

from __future__ import annotations

from rtaa.errors import did_you_mean
from rtaa.spec import ast
from rtaa.spec import formula as f
from rtaa.spec import mission as m
from rtaa.spec.semantics import Checker

__all__ = ["GOAL", "FormulaCompiler"]

GOAL = "goal"
"""The name by which formulas refer to the goal region (`at goal`)."""

class FormulaCompiler:
    """Compiles the formulas of one mission, reporting errors to `checker`."""

    def __init__(
        self,
        checker: Checker,
        road: m.Road | None,
        checkpoints: list[m.Checkpoint],
        restricted: list[m.RestrictedRegion],
        goal: m.Goal | None,
        declared: set[str] = frozenset(),  # type: ignore[assignment]
        half_width: float = m.VehicleParams().width / 2,
    ) -> None:
        self.checker = checker
        self.road = road or m.Road(lanes=1, length=1.0, speed_limit=1.0)
        self.declared = declared
        """Region names written in the file, valid or not: no cascade of errors."""
        self.checkpoints = {c.name: c for c in checkpoints}
        self.restricted = {r.name: r for r in restricted}
        self.goal = goal
        self.half_width = half_width

    def pattern(self, node: ast.Pattern) -> f.PatternSpec | None:
        """A compiled rule pattern, or None after diagnostics."""
        if isinstance(node, ast.Always | ast.Never):
            body = self.formula(node.formula)
            if body is None:
                return None
            return f.AlwaysP(body if isinstance(node, ast.Always) else f.Neg(body))
        if isinstance(node, ast.Eventually):
            body = self.formula(node.formula)
            within = None if node.within is None else self._time(node.within)
            if body is None or (node.within is not None and within is None):
                return None
            return f.EventuallyP(body, within)
        if isinstance(node, ast.Before):
            first, second = self.formula(node.first), self.formula(node.second)
            return None if first is None or second is None else f.BeforeP(first, second)
        trigger, response = self.formula(node.trigger), self.formula(node.response)
        within = self._time(node.within)
        if trigger is None or response is None or within is None:
            return None
        return f.WheneverP(trigger, response, within)

    def _time(self, q: ast.Quantity) -> float | None:
        t = self.checker.quantity(q, "time")
        if t is not None and t < 0:
            self.checker.error("E-RANGE", q, "a time bound must be ≥ 0")
            return None
        return t

    def formula(self, node: ast.Formula) -> f.StateFormula | None:
        """A compiled state formula, or None after diagnostics (all of them)."""
        if isinstance(node, ast.Bool):
            return f.Const(node.value)
        if isinstance(node, ast.Not):
            inner = self.formula(node.operand)
            return None if inner is None else f.Neg(inner)
        if isinstance(node, ast.And | ast.Or):
            parts = [self.formula(p) for p in node.operands]
            if any(p is None for p in parts):
                return None
            return (f.Conj if isinstance(node, ast.And) else f.Disj)(tuple(parts))  # type: ignore[arg-type]
        if isinstance(node, ast.At):
            return self._at(node.region)
        if isinstance(node, ast.In):
            return self._in(node.region)
        if isinstance(node, ast.Compare):
            value = self._operand(node.var, node.value)
            return None if value is None else f.Cmp(node.var.name, node.op, value)
        low = self._operand(node.var, node.range.low)
        high = self._operand(node.var, node.range.high)
        if low is None or high is None:
            return None
        if low > high:
            self.checker.error("E-RANGE", node.range, "range is inverted", "write 'low .. high'")
            return None
        return f.Conj((f.Cmp(node.var.name, ">=", low), f.Cmp(node.var.name, "<=", high)))

    def _operand(self, var: ast.Ident, q: ast.Quantity) -> float | None:
        if var.name not in f.VARIABLES:
            hint = did_you_mean(var.name, f.VARIABLES) or "variables: " + ", ".join(f.VARIABLES)
            self.checker.error("E-UNKNOWN", var, f"unknown variable '{var.name}'", hint)
            return None
        if var.name == "lane":
            return self.checker.number(q, "a lane", integer=True)
        return self.checker.quantity(q, f.VARIABLES[var.name])

    def _names(self) -> list[str]:
        return [*self.checkpoints, *self.restricted, GOAL]

    def _undefined(self, ident: ast.Ident) -> None:
        if ident.name in self.declared:
            return  # declared but invalid: already reported
        hint = did_you_mean(ident.name, self._names())
        self.checker.error("E-UNDEFINED", ident, f"no region named '{ident.name}'", hint)

    def _band(self, low: int, high: int) -> tuple[float, float]:
        w = self.road.lane_width
        return low * w - w / 2, high * w + w / 2

    def _goal_lanes(self) -> tuple[int, int]:
        assert self.goal is not None
        return self.goal.lanes or (0, self.road.lanes - 1)

    def _at(self, ident: ast.Ident) -> f.StateFormula | None:
        name = ident.name
        if name in self.checkpoints:
            c = self.checkpoints[name]
            return f.AtRegion(name, c.lane, c.lane, c.start, c.end)
        if name == GOAL and self.goal is not None:
            low, high = self._goal_lanes()
            return f.AtRegion(GOAL, low, high, self.goal.start, self.goal.end)
        if name in self.restricted:
            self.checker.error(
                "E-KIND",
                ident,
                f"'at' takes a checkpoint or the goal; '{name}' is a restricted region",
                f"write 'in {name}'",
            )
            return None
        self._undefined(ident)
        return None

    def _in(self, ident: ast.Ident) -> f.StateFormula | None:
        name = ident.name
        if name in self.restricted:
            r = self.restricted[name]
            return f.Overlaps(name, *self._band(*r.lanes), r.start, r.end, self.half_width)
        if name in self.checkpoints:
            c = self.checkpoints[name]
            return f.Overlaps(name, *self._band(c.lane, c.lane), c.start, c.end, self.half_width)
        if name == GOAL and self.goal is not None:
            band = self._band(*self._goal_lanes())
            return f.Overlaps(GOAL, *band, self.goal.start, self.goal.end, self.half_width)
        self._undefined(ident)
        return None
