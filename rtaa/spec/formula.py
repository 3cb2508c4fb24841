"""Compiled state formulas and temporal patterns, evaluated on `Sample`s.

A `Sample` is one instant of a trace as the mission sees it. State formulas are
small immutable objects with ``holds(sample) -> bool``; region atoms carry
their geometry, so a formula needs nothing else to be evaluated. These are the
guards of the predicate automata (`rtaa.spec.automaton`) and the vocabulary of
the reference evaluator (`rtaa.spec.reference`).

What each formula means is written once, in `evaluate`, over a `Logic`: the
comparisons and connectives of one kind of value. `BOOLEAN` evaluates on a
`Sample` (`holds`); `SOURCE` writes the same formula as Python source (the
automaton's compiled guards); the compiled monitor's `CASADI_LOGIC`
(`rtaa.monitor.mission_kernel`) builds it on CasADi expressions. Only the
linter's three-valued evaluation over intervals (`rtaa.spec.lint`) is a twin,
held to `holds` by a property test.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeAlias, TypeVar

from rtaa.errors import ConfigError

__all__ = [
    "BOOLEAN",
    "SOURCE",
    "VARIABLES",
    "AlwaysP",
    "AtRegion",
    "BeforeP",
    "Cmp",
    "Conj",
    "Const",
    "Disj",
    "EventuallyP",
    "Logic",
    "Neg",
    "Overlaps",
    "PatternSpec",
    "Sample",
    "StateFormula",
    "WheneverP",
    "evaluate",
]


@dataclass(frozen=True, slots=True)
class Sample:
    """One instant of a trace: what mission predicates can read.

    `y` is the lateral position of the vehicle's centre (lane i is centred at
    i × lane width); `gap` and `ttc` are ``inf`` when no vehicle is relevant.
    """

    time: float
    """Mission time since the start, s."""
    position: float
    """Longitudinal position of the vehicle's centre, m."""
    lane: int
    y: float
    speed: float
    gap: float = math.inf
    ttc: float = math.inf
    fuel: float = 0.0
    """Fuel used since the start, L."""


VARIABLES: dict[str, str] = {
    "lane": "lane index",
    "speed": "speed",
    "gap": "length",
    "ttc": "time",
    "position": "length",
    "time": "time",
    "fuel": "fuel",
}
"""State variables a formula may compare, with the dimension of their value."""

_OPS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}


@dataclass(frozen=True, slots=True)
class Const:
    """A formula that always has the value `value`."""

    value: bool

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class Cmp:
    """``var OP value`` on a state variable (value in SI units)."""

    var: str
    op: str
    value: float

    def __post_init__(self) -> None:
        if self.var not in VARIABLES:
            raise ConfigError(f"unknown state variable {self.var!r}")
        if self.op not in _OPS:
            raise ConfigError(f"unknown comparison {self.op!r}")

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class AtRegion:
    """``at N``: lane in [lane_low, lane_high] and start ≤ position ≤ end."""

    name: str
    lane_low: int
    lane_high: int
    start: float
    end: float

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class Overlaps:
    """``in N``: position ∈ [start, end] and the footprint's lateral extent
    [y − half_width, y + half_width] overlaps (y_low, y_high)."""

    name: str
    y_low: float
    y_high: float
    start: float
    end: float
    half_width: float

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class Neg:
    """``not P``."""

    operand: StateFormula

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class Conj:
    """``P and Q and ...``."""

    operands: tuple[StateFormula, ...]

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


@dataclass(frozen=True, slots=True)
class Disj:
    """``P or Q or ...``."""

    operands: tuple[StateFormula, ...]

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return _holds(self, s)


StateFormula: TypeAlias = Const | Cmp | AtRegion | Overlaps | Neg | Conj | Disj


# --- what a formula means, once, over a logic ---------------------------------

V = TypeVar("V")


@dataclass(frozen=True)
class Logic(Generic[V]):
    """The comparisons and connectives of one kind of truth value `V`.

    A state variable's value is whatever ``read(name)`` gives `evaluate` (a float,
    a source text, a CasADi expression); `shift` adds a constant to one.
    """

    const: Callable[[bool], V]
    """A constant truth value."""
    compare: Callable[[Any, str, float], V]
    """``value OP constant`` for OP in ``< <= > >= == !=``."""
    all: Callable[[Iterable[V]], V]
    """Conjunction (true for no operands); may stop at the first false operand."""
    any: Callable[[Iterable[V]], V]
    """Disjunction (false for no operands); may stop at the first true operand."""
    not_: Callable[[V], V]
    """Negation."""
    shift: Callable[[Any, float], Any]
    """``value + constant`` (``y − w/2`` is ``y + (−w/2)``, the same float)."""


def evaluate(f: StateFormula, logic: Logic[V], read: Callable[[str], Any]) -> V:
    """The value of `f` in `logic`, the state variables read by `read`.

    The one definition of every formula's meaning:
    ``at N`` is lane_low ≤ lane ≤ lane_high ∧ start ≤ position ≤ end;
    ``in N`` is start ≤ position ≤ end ∧ y − half_width < y_high ∧
    y + half_width > y_low (the footprint's open overlap with the band).
    """
    if isinstance(f, Const):
        return logic.const(f.value)
    if isinstance(f, Cmp):
        return logic.compare(read(f.var), f.op, f.value)
    if isinstance(f, AtRegion):
        lane, position = read("lane"), read("position")
        return logic.all(
            logic.compare(value, op, bound)
            for value, op, bound in ((lane, ">=", f.lane_low), (lane, "<=", f.lane_high),
                                     (position, ">=", f.start), (position, "<=", f.end))
        )
    if isinstance(f, Overlaps):
        position, y = read("position"), read("y")
        return logic.all(
            logic.compare(value, op, bound)
            for value, op, bound in (
                (position, ">=", f.start), (position, "<=", f.end),
                (logic.shift(y, -f.half_width), "<", f.y_high),
                (logic.shift(y, f.half_width), ">", f.y_low),
            )
        )
    if isinstance(f, Neg):
        return logic.not_(evaluate(f.operand, logic, read))
    if isinstance(f, Conj):
        return logic.all(evaluate(g, logic, read) for g in f.operands)
    if isinstance(f, Disj):
        return logic.any(evaluate(g, logic, read) for g in f.operands)
    raise TypeError(f"unknown state formula {f!r}")


BOOLEAN: Logic[bool] = Logic(
    const=bool,
    compare=lambda value, op, bound: _OPS[op](value, bound),
    all=all,
    any=any,
    not_=operator.not_,
    shift=operator.add,
)
"""Truth on numbers: `holds`."""


def _holds(f: StateFormula, s: Sample) -> bool:
    return evaluate(f, BOOLEAN, lambda name: getattr(s, name))


def _number(x: float) -> str:
    # repr of a float reads back exactly; inf and nan are names of the compiled namespace.
    return repr(float(x))


def _source_compare(value: str, op: str, bound: float) -> str:
    if op not in _OPS:
        raise ValueError(f"cannot compile the comparison {op!r}")
    return f"({value} {op} {_number(bound)})"


SOURCE: Logic[str] = Logic(
    const=lambda value: "True" if value else "False",
    compare=_source_compare,
    all=lambda terms: "(" + " and ".join(terms) + ")" if (terms := list(terms)) else "True",
    any=lambda terms: "(" + " or ".join(terms) + ")" if (terms := list(terms)) else "False",
    not_=lambda term: f"(not {term})",
    shift=lambda value, offset: f"({value} + {_number(offset)})",
)
"""A formula as one Python expression; `evaluate` reads a variable as its source text
(``s.lane``): `rtaa.spec.automaton` compiles its guards so. Only validated operators
and floats reach the text."""


# --- temporal patterns (compiled rules) --------------------------------------


@dataclass(frozen=True, slots=True)
class AlwaysP:
    """P at every step (``never P`` compiles to ``AlwaysP(Neg(P))``)."""

    formula: StateFormula


@dataclass(frozen=True, slots=True)
class EventuallyP:
    """P at some step, at or before mission time `within` when given."""

    formula: StateFormula
    within: float | None = None


@dataclass(frozen=True, slots=True)
class BeforeP:
    """``P before Q``: every step where Q holds has P at that step or earlier."""

    first: StateFormula
    second: StateFormula


@dataclass(frozen=True, slots=True)
class WheneverP:
    """Every step where `trigger` holds is followed, within `within` seconds
    (at that step or later), by a step where `response` holds."""

    trigger: StateFormula
    response: StateFormula
    within: float


PatternSpec: TypeAlias = AlwaysP | EventuallyP | BeforeP | WheneverP
