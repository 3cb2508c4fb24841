"""The static warnings of `rtaa check`: what is legal but almost surely a mistake.

- W-VACUOUS: a rule that can never hold, or always holds, decided by a sound
  three-valued (Kleene) evaluation of its state formulas over the domains of
  the state variables, refined by splitting the domains at the formula's
  constants (so ``at X and lane == k`` is known false when k is not X's lane);
- W-BLOCKED: restricted regions close every lane over a stretch the mission
  must cross;
- W-GOAL-RESTRICTED: the goal overlaps a restricted region on lanes it admits;
- W-HORIZON: the monitor looks ahead less than it takes to brake from the limit.

A warning is given only when it is certain; "unknown" is always a safe answer.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

from rtaa.errors import ConfigError
from rtaa.spec.diagnostics import CODES
from rtaa.spec.dot import describe
from rtaa.spec.formula import (
    AlwaysP,
    AtRegion,
    BeforeP,
    Cmp,
    Conj,
    Const,
    Disj,
    EventuallyP,
    Neg,
    Overlaps,
    StateFormula,
    WheneverP,
)
from rtaa.spec.mission import Mission

__all__ = ["MAX_CASES", "Finding", "lint", "truth_in"]

MAX_CASES = 2_000
"""Most sub-domains the vacuity check evaluates per formula before it answers
"unknown" (and warns about nothing)."""

_INF = float("inf")


@dataclass(frozen=True)
class Finding:
    """One result of the static analysis of a `Mission`, before it has a span.

    `subject` names what it is about, one of "checkpoint NAME", "restricted NAME",
    "goal", "budget.time", "budget.fuel", "rule NAME", "monitor", "order", "start";
    the compiler maps it to a source span and turns the finding into a `Diagnostic`.
    """

    code: str
    """A key of `rtaa.spec.diagnostics.CODES`."""
    subject: str
    message: str
    hint: str | None = None

    def __post_init__(self) -> None:
        if self.code not in CODES:
            raise ConfigError(f"unregistered diagnostic code {self.code!r}")


def lint(mission: Mission) -> tuple[Finding, ...]:
    """Every static warning about `mission`: vacuous rules, blocked stretches,
    goal inside a restricted region, a monitor horizon shorter than braking."""
    return (*_vacuous(mission), *_blocked(mission), *_goal_restricted(mission), *_horizon(mission))


# --- three-valued evaluation over a box of intervals --------------------------


@dataclass(frozen=True, slots=True)
class _Interval:
    low: float
    high: float
    low_closed: bool = True
    high_closed: bool = True

    def contains(self, c: float) -> bool:
        return (self.low < c or (self.low_closed and c == self.low)) and (
            c < self.high or (self.high_closed and c == self.high)
        )


Box = dict[str, _Interval]
Truth = bool | None
"""True, False, or None for "unknown"."""


def _compare(iv: _Interval, op: str, c: float) -> Truth:
    """``value OP c`` for every value in the (non-empty) interval."""
    less, equal, greater = iv.low < c, iv.contains(c), iv.high > c
    if op == "<":
        can_true, can_false = less, equal or greater
    elif op == "<=":
        can_true, can_false = less or equal, greater
    elif op == ">":
        can_true, can_false = greater, equal or less
    elif op == ">=":
        can_true, can_false = greater or equal, less
    elif op == "==":
        can_true, can_false = equal, less or greater
    else:
        can_true, can_false = less or greater, equal
    return None if can_true == can_false else can_true


def _and(values: Iterator[Truth]) -> Truth:
    result: Truth = True
    for v in values:
        if v is False:
            return False
        if v is None:
            result = None
    return result


def _not(v: Truth) -> Truth:
    return None if v is None else not v


def _kleene(f: StateFormula, box: Box) -> Truth:
    """The value of `f` on every state in `box`, or None when it may differ."""
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Cmp):
        return _compare(box[f.var], f.op, f.value)
    if isinstance(f, AtRegion):
        lane, pos = box["lane"], box["position"]
        tests = ((lane, ">=", f.lane_low), (lane, "<=", f.lane_high),
                 (pos, ">=", f.start), (pos, "<=", f.end))
        return _and(_compare(iv, op, c) for iv, op, c in tests)
    if isinstance(f, Overlaps):
        pos, y = box["position"], box["y"]
        # The footprint test is strict; a y exactly on its edge is left unknown,
        # so binary rounding of y ± half_width can never make a wrong verdict.
        low, high = f.y_low - f.half_width, f.y_high + f.half_width
        lateral: Truth = None
        if y.low > low and y.high < high:
            lateral = True
        elif y.high < low or y.low > high:
            lateral = False
        return _and(iter((_compare(pos, ">=", f.start), _compare(pos, "<=", f.end), lateral)))
    if isinstance(f, Neg):
        return _not(_kleene(f.operand, box))
    if isinstance(f, Conj):
        return _and(_kleene(g, box) for g in f.operands)
    if isinstance(f, Disj):
        return _not(_and(_not(_kleene(g, box)) for g in f.operands))
    raise TypeError(f"not a state formula: {f!r}")


def _constants(f: StateFormula, out: dict[str, set[float]]) -> None:
    """The values at which some atom of `f` may change its truth, per variable."""
    if isinstance(f, Cmp):
        out.setdefault(f.var, set()).add(f.value)
    elif isinstance(f, AtRegion):
        out.setdefault("lane", set())
        out.setdefault("position", set()).update((f.start, f.end))
    elif isinstance(f, Overlaps):
        out.setdefault("lane", set())
        out.setdefault("y", set()).update((f.y_low - f.half_width, f.y_high + f.half_width))
        out.setdefault("position", set()).update((f.start, f.end))
    elif isinstance(f, Neg):
        _constants(f.operand, out)
    elif isinstance(f, Conj | Disj):
        for g in f.operands:
            _constants(g, out)


def _cells(iv: _Interval, cuts: set[float]) -> list[_Interval]:
    """`iv` cut at every constant inside it: points and the open pieces between."""
    out: list[_Interval] = []
    low, low_closed = iv.low, iv.low_closed
    for c in sorted(c for c in cuts if iv.low <= c <= iv.high):
        if c > low:
            out.append(_Interval(low, c, low_closed, False))
        if iv.contains(c):
            out.append(_Interval(c, c))
        low, low_closed = c, False
    if iv.high > low:
        out.append(_Interval(low, iv.high, low_closed, iv.high_closed))
    return out


class _GiveUp(Exception):
    """Raised when a formula needs more than MAX_CASES sub-domains."""


_SPLIT_ORDER = ("lane", "y", "position", "speed", "time", "fuel", "gap", "ttc")


def _decide(f: StateFormula, box: Box, cuts: dict[str, set[float]], lanes: dict[int, _Interval],
            depth: int, budget: list[int]) -> Truth:
    """Kleene evaluation, refined by splitting the box variable by variable."""
    budget[0] -= 1
    if budget[0] < 0:
        raise _GiveUp
    value = _kleene(f, box)
    while value is None and depth < len(_SPLIT_ORDER) and _SPLIT_ORDER[depth] not in cuts:
        depth += 1
    if value is not None or depth == len(_SPLIT_ORDER):
        return value
    var = _SPLIT_ORDER[depth]
    if var == "lane":
        # The lane is finite: one case per lane, with y inside that lane's band.
        lane = box["lane"]
        boxes = [box | {"lane": _Interval(i, i), "y": lanes[i]}
                 for i in lanes if lane.low <= i <= lane.high]
    else:
        boxes = [box | {var: cell} for cell in _cells(box[var], cuts[var])]
    seen: Truth = None
    for i, sub in enumerate(boxes):
        v = _decide(f, sub, cuts, lanes, depth + 1, budget)
        if v is None or (i > 0 and v != seen):
            return None
        seen = v
    return seen


@dataclass(frozen=True)
class _Domains:
    """The values each state variable can take during the mission."""

    box: Box
    lanes: dict[int, _Interval]
    text: str

    @classmethod
    def of(cls, mission: Mission) -> _Domains:
        road, budget = mission.road, mission.budget
        w, n = road.lane_width, road.lanes
        lanes = {
            i: _Interval(-_INF if i == 0 else (i - 0.5) * w, _INF if i == n - 1 else (i + 0.5) * w)
            for i in range(n)
        }
        time_max = _INF if budget.time is None else max(budget.time, 0.0)
        fuel_max = _INF if budget.fuel is None else max(budget.fuel, 0.0)
        x0 = mission.start.position
        box = {
            "lane": _Interval(0, n - 1),
            "y": _Interval(-_INF, _INF),
            "position": _Interval(min(0.0, x0), max(road.length, x0)),
            "speed": _Interval(0.0, _INF, True, False),
            "time": _Interval(0.0, time_max, True, time_max < _INF),
            "fuel": _Interval(0.0, fuel_max, True, fuel_max < _INF),
            "gap": _Interval(0.0, _INF),
            "ttc": _Interval(0.0, _INF),
        }
        text = f"lanes 0..{n - 1}, position 0–{road.length:g} m"
        if budget.time is not None:
            text += f", time ≤ {budget.time:g} s"
        return cls(box, lanes, text)

    def truth(self, f: StateFormula, **narrow: _Interval) -> Truth:
        """The value of `f` in every state of the domains (narrowed), or None."""
        cuts: dict[str, set[float]] = {}
        _constants(f, cuts)
        try:
            return _decide(f, self.box | narrow, cuts, self.lanes, 0, [MAX_CASES])
        except _GiveUp:
            return None


def truth_in(mission: Mission, f: StateFormula, **narrow: tuple[float, float]) -> Truth:
    """The value of `f` in every state `mission` allows, with each named variable
    narrowed to a closed interval: True, False, or None when not certain."""
    return _Domains.of(mission).truth(f, **{k: _Interval(*v) for k, v in narrow.items()})


# --- W-VACUOUS -------------------------------------------------------------------

def _vacuous(mission: Mission) -> Iterator[Finding]:
    domains = _Domains.of(mission)
    for rule in mission.rules:
        verdict = _rule_verdict(rule.pattern, domains)
        if verdict is not None:
            holds, why = verdict
            what = "always holds" if holds else "can never hold"
            yield Finding("W-VACUOUS", f"rule {rule.name}", f"rule {rule.name} {what}: {why}",
                          f"the mission allows {domains.text}")


def _rule_verdict(pattern: object, d: _Domains) -> tuple[bool, str] | None:
    """(True, why) when the rule holds on every trace, (False, why) when on none."""
    never, every = "is false in every state", "is true in every state"
    if isinstance(pattern, AlwaysP):
        p = d.truth(pattern.formula)
        if p is not None:
            return p, f"`{describe(pattern.formula)}` {every if p else never}"
    elif isinstance(pattern, EventuallyP):
        within = pattern.within
        if within is not None and within < 0:
            return False, f"its window (within {within:g} s) closes before the mission starts"
        window = {} if within is None else {"time": _Interval(0.0, within)}
        if d.truth(pattern.formula, **window) is False:
            until = "" if within is None else f" up to {within:g} s"
            return False, f"`{describe(pattern.formula)}` {never}{until}"
        if d.truth(pattern.formula) is True:
            return True, f"`{describe(pattern.formula)}` {every}, so it holds at the start"
    elif isinstance(pattern, BeforeP):
        p, q = d.truth(pattern.first), d.truth(pattern.second)
        if q is False:
            return True, f"`{describe(pattern.second)}` {never}, so nothing has to precede it"
        if p is True:
            return True, f"`{describe(pattern.first)}` {every}"
        if p is False and q is True:
            return False, (f"`{describe(pattern.second)}` holds from the start and "
                           f"`{describe(pattern.first)}` never does")
    elif isinstance(pattern, WheneverP):
        trigger, response = d.truth(pattern.trigger), d.truth(pattern.response)
        if trigger is False:
            return True, f"its trigger `{describe(pattern.trigger)}` {never}"
        if response is True and pattern.within >= 0:
            return True, f"its response `{describe(pattern.response)}` {every}"
        if trigger is True and (response is False or pattern.within < 0):
            why = "never" if response is False else f"not within {pattern.within:g} s"
            return False, (f"its trigger `{describe(pattern.trigger)}` {every} and its response "
                           f"`{describe(pattern.response)}` can follow {why}")
    return None


# --- regions ----------------------------------------------------------------------


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The union of closed intervals, as disjoint closed intervals in order."""
    out: list[tuple[float, float]] = []
    for low, high in sorted(intervals):
        if out and low <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], high))
        else:
            out.append((low, high))
    return out


_Stretches = list[tuple[float, float]]


def _covers(bands: list[tuple[int, int]], last: int) -> bool:
    """The lane ranges `bands` together cover every lane 0 .. last."""
    reach = -1
    for low, high in sorted(bands):
        if low > reach + 1:
            return False
        reach = max(reach, high)
    return reach >= last


def _closed(mission: Mission) -> _Stretches:
    """Where every lane is restricted, without one pass per lane: which regions
    cover a position changes only at their ends, so probing each end and a
    point between neighbouring ends decides every position."""
    regions, last = mission.restricted, mission.road.lanes - 1
    cuts = sorted({x for r in regions for x in (r.start, r.end)})
    pieces = [(c, c) for c in cuts] + list(itertools.pairwise(cuts))
    closed = []
    for low, high in pieces:
        probe = low if low == high else low + (high - low) / 2
        if _covers([r.lanes for r in regions if r.start <= probe <= r.end], last):
            closed.append((low, high))
    return _merge(closed)


def _blocked(mission: Mission) -> Iterator[Finding]:
    """Stretches between the start and the goal where every lane is restricted:
    the vehicle must pass every position there, and its footprint is on some lane."""
    regions = mission.restricted
    start, goal = mission.start.position, mission.goal.start
    for low, high in _closed(mission):
        if high < start or low > goal:
            continue
        names = [r.name for r in regions if r.start <= high and r.end >= low]
        where = f"at {low:g} m" if low == high else f"from {low:g} m to {high:g} m"
        yield Finding(
            "W-BLOCKED", f"restricted {names[0]}",
            f"restricted {', '.join(names)} close every lane {where}, which the mission "
            f"must cross between the start ({start:g} m) and the goal ({goal:g} m)",
            "open a lane there, or the mission cannot succeed",
        )


def _goal_restricted(mission: Mission) -> Iterator[Finding]:
    goal = mission.goal
    low_lane, high_lane = goal.lanes or (0, mission.road.lanes - 1)
    for r in mission.restricted:
        if r.start <= goal.end and r.end >= goal.start and \
                r.lanes[0] <= high_lane and r.lanes[1] >= low_lane:
            span = f"{goal.start:g}–{goal.end:g} m" if goal.end < _INF else f"from {goal.start:g} m"
            yield Finding(
                "W-GOAL-RESTRICTED", "goal",
                f"goal ({span}) overlaps restricted {r.name} (lanes {r.lanes[0]}..{r.lanes[1]}, "
                f"{r.start:g}–{r.end:g} m)",
                f"reaching the goal on lanes {r.lanes[0]}..{r.lanes[1]} there enters {r.name}",
            )


# --- monitor -----------------------------------------------------------------------


def _horizon(mission: Mission) -> Iterator[Finding]:
    monitor, limit = mission.monitor, mission.road.speed_limit
    look, brake = monitor.horizon * monitor.step, limit / mission.vehicle.max_braking
    if look < brake:
        yield Finding(
            "W-HORIZON", "monitor",
            f"the monitor looks ahead {look:g} s (horizon {monitor.horizon} × {monitor.step:g} s), "
            f"less than the {brake:.1f} s it takes to brake from the speed limit "
            f"({limit:g} m/s at {mission.vehicle.max_braking:g} m/s²)",
            f"use horizon ≥ {_ceil_div(brake, monitor.step)} at this step",
        )


def _ceil_div(a: float, b: float) -> int | float:
    q = a // b
    if not math.isfinite(q):
        return q  # a step so small the horizon is beyond counting
    n = int(q)
    return n if n * b >= a else n + 1
