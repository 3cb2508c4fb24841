"""Compiled state formulas and temporal patterns, evaluated on `Sample`s.

A `Sample` is one instant of a trace as the mission sees it. State formulas are
small immutable objects with ``holds(sample) -> bool``; region atoms carry
their geometry, so a formula needs nothing else to be evaluated. These are the
guards of the predicate automata (`rtaa.spec.automaton`) and the vocabulary of
the reference evaluator (`rtaa.spec.reference`).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

from rtaa.errors import ConfigError

__all__ = [
    "VARIABLES",
    "AlwaysP",
    "AtRegion",
    "BeforeP",
    "Cmp",
    "Conj",
    "Const",
    "Disj",
    "EventuallyP",
    "Neg",
    "Overlaps",
    "PatternSpec",
    "Sample",
    "StateFormula",
    "WheneverP",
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
        return self.value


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
        return _OPS[self.op](getattr(s, self.var), self.value)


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
        return self.lane_low <= s.lane <= self.lane_high and self.start <= s.position <= self.end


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
        return (
            self.start <= s.position <= self.end
            and s.y - self.half_width < self.y_high
            and s.y + self.half_width > self.y_low
        )


@dataclass(frozen=True, slots=True)
class Neg:
    """``not P``."""

    operand: StateFormula

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return not self.operand.holds(s)


@dataclass(frozen=True, slots=True)
class Conj:
    """``P and Q and ...``."""

    operands: tuple[StateFormula, ...]

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return all(f.holds(s) for f in self.operands)


@dataclass(frozen=True, slots=True)
class Disj:
    """``P or Q or ...``."""

    operands: tuple[StateFormula, ...]

    def holds(self, s: Sample) -> bool:
        """The formula's value at `s`."""
        return any(f.holds(s) for f in self.operands)


StateFormula: TypeAlias = Const | Cmp | AtRegion | Overlaps | Neg | Conj | Disj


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
