"""Hypothesis strategies for missions and the traces that judge them.

`missions()` draws small valid `Mission`s (2–4 lanes, 1–3 checkpoints with or
without deadlines, 0–2 restricted regions, an optional order, a goal, a budget,
0–3 rules of all five patterns over random formulas). `traces(mission)` draws
finite traces meant to exercise that mission: values are biased to the
mission's own landmarks (region bounds, deadlines, budget limits, the constants
its rules compare with), exactly and one floating-point step to either side,
so visits, misses, restricted entries and deadline crossings are common rather
than lucky. Times fall on simulation frames (steps are frames): the frame
nearest the drawn time, written j/f or j·(1/f) — the float a simulator that
multiplies by the frame length computes, one ulp off j/f. Time never
decreases; positions mostly increase; ``y`` stays within half a lane of
``lane × lane_width``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from typing import TypeVar

from hypothesis import strategies as st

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
    PatternSpec,
    Sample,
    StateFormula,
    WheneverP,
)
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    RestrictedRegion,
    Road,
    RuleSpec,
    StartState,
)
from rtaa.spec.predicates import at_checkpoint, at_goal, in_restricted

__all__ = ["formulas", "missions", "patterns", "samples", "traces"]

T = TypeVar("T")

_COMPARISONS = ("<", "<=", ">", ">=", "==", "!=")
_TIME_SCALE = 60.0
"""Mission times drawn lie in [0, _TIME_SCALE] s (plus landmarks beyond)."""
_FUEL_SCALE = 0.2
"""Fuel values drawn lie in [0, _FUEL_SCALE] L."""


# Values are drawn from these fixed strategies and shaped in Python: a
# strategy built afresh per draw costs hypothesis a validation each time, which
# dominated the cost of a generated example.
_FRACTION = st.floats(0.0, 1.0)
_MAYBE = st.booleans()


def _below(draw: st.DrawFn, n: int) -> int:
    # `st.integers` is cached by its arguments, so this builds nothing new.
    return draw(st.integers(0, n - 1))


def _pick(draw: st.DrawFn, options: Sequence[T]) -> T:
    return options[_below(draw, len(options))]


def _lanes(draw: st.DrawFn, road: Road) -> tuple[int, int]:
    low = _below(draw, road.lanes)
    return low, low + _below(draw, road.lanes - low)


# --- missions -----------------------------------------------------------------


def _metres(draw: st.DrawFn, length: float) -> float:
    # Whole multiples of 10 m: region bounds are then exact landmarks, and a
    # failing example reads well.
    return 10.0 * _below(draw, int(length) // 10)


def _seconds(draw: st.DrawFn) -> float:
    return _below(draw, 2 * int(_TIME_SCALE) + 1) / 2


def _stretch(draw: st.DrawFn, length: float) -> tuple[float, float]:
    start = _metres(draw, length)
    return start, min(start + _pick(draw, (0.0, 10.0, 40.0, 100.0)), length)


def _checkpoints(draw: st.DrawFn, road: Road) -> tuple[Checkpoint, ...]:
    result = []
    for name in "ABC"[: 1 + _below(draw, 3)]:
        start, end = _stretch(draw, road.length)
        deadline = _seconds(draw) if draw(_MAYBE) else None
        result.append(Checkpoint(name, _below(draw, road.lanes), start, end, deadline))
    return tuple(result)


def _restricted(draw: st.DrawFn, road: Road) -> tuple[RestrictedRegion, ...]:
    result = []
    for k in range(_below(draw, 3)):
        lanes = _lanes(draw, road)
        start, end = _stretch(draw, road.length)
        result.append(RestrictedRegion(f"R{k + 1}", lanes, start, end))
    return tuple(result)


def _goal(draw: st.DrawFn, road: Road) -> Goal:
    start = _metres(draw, road.length)
    end = _pick(draw, (math.inf, start, start + 50.0))
    return Goal(start, end, _lanes(draw, road) if draw(_MAYBE) else None)


def _order(draw: st.DrawFn, checkpoints: Sequence[Checkpoint]) -> tuple[str, ...]:
    # Half the orders follow the road (feasible when driving forwards), half
    # are any permutation; either may leave checkpoints out.
    if len(checkpoints) < 2 or draw(_MAYBE):
        return ()
    if draw(_MAYBE):
        names = [c.name for c in sorted(checkpoints, key=lambda c: (c.start, c.end))]
    else:
        names = draw(st.permutations([c.name for c in checkpoints]))
    return tuple(names[: 2 + _below(draw, len(names) - 1)])


def _budget(draw: st.DrawFn) -> Budget:
    # Each limit is present in about three missions out of four.
    time = _seconds(draw) if _below(draw, 4) != 1 else None
    fuel = _below(draw, 21) * _FUEL_SCALE / 20 if _below(draw, 4) != 1 else None
    return Budget(time, fuel)


# A formula's shape is drawn once per formula from one module-level recursive
# strategy (building `st.recursive` per mission is slow); `_realize` then
# resolves the shape's atoms against a mission: ("region", k) is the k-th region
# atom modulo their number, ("cmp", var, op, k) compares var with its k-th
# value, ("const", b) is a constant.
_VALUES: dict[str, tuple[float, ...]] = {
    "lane": (0.0, 1.0, 2.0, 3.0),
    "speed": (0.0, 10.0, 20.0, 25.0, 30.0),
    "gap": (5.0, 10.0, 30.0),
    "ttc": (1.5, 3.0),
    "time": tuple(float(t) for t in range(0, 61, 5)),
    "fuel": tuple(k * _FUEL_SCALE / 10 for k in range(11)),
    "position": tuple(float(x) for x in range(0, 1001, 50)),
}

_ATOM_SHAPES = st.one_of(
    st.tuples(st.just("region"), st.integers(0, 7)),
    st.tuples(
        st.just("cmp"),
        st.sampled_from(sorted(_VALUES)),
        st.sampled_from(_COMPARISONS),
        st.integers(0, 20),
    ),
    st.tuples(st.just("const"), st.booleans()),
)


def _combine(inner: st.SearchStrategy[tuple]) -> st.SearchStrategy[tuple]:
    several = st.lists(inner, min_size=2, max_size=3).map(tuple)
    return st.one_of(
        st.tuples(st.just("not"), inner),
        st.tuples(st.just("and"), several),
        st.tuples(st.just("or"), several),
    )


_SHAPES = st.recursive(_ATOM_SHAPES, _combine, max_leaves=4)


def _regions(mission: Mission) -> list[StateFormula]:
    regions: list[StateFormula] = [at_checkpoint(c) for c in mission.checkpoints]
    regions.append(at_goal(mission.goal, mission.road))
    regions += [in_restricted(r, mission.road, mission.vehicle) for r in mission.restricted]
    return regions


def _realize(shape: tuple, regions: Sequence[StateFormula]) -> StateFormula:
    kind = shape[0]
    if kind == "region":
        return regions[shape[1] % len(regions)]
    if kind == "cmp":
        _, var, op, k = shape
        values = _VALUES[var]
        return Cmp(var, op, values[k % len(values)])
    if kind == "const":
        return Const(shape[1])
    if kind == "not":
        return Neg(_realize(shape[1], regions))
    operands = tuple(_realize(sub, regions) for sub in shape[1])
    return Conj(operands) if kind == "and" else Disj(operands)


def formulas(mission: Mission) -> st.SearchStrategy[StateFormula]:
    """State formulas over every atom `mission` offers (``at`` its checkpoints and
    goal, ``in`` its restricted regions, every variable compared with a value of
    the mission's scale, constants), combined with ``not``, ``and``, ``or``."""
    regions = _regions(mission)
    return _SHAPES.map(lambda shape: _realize(shape, regions))


_WITHIN = st.integers(0, 40).map(lambda k: k / 2)
_SECONDS = st.integers(0, 2 * int(_TIME_SCALE)).map(lambda k: k / 2)
_PATTERN_SHAPES = st.one_of(
    st.tuples(st.just("always"), _SHAPES),
    st.tuples(st.just("never"), _SHAPES),
    st.tuples(st.just("eventually"), _SHAPES, st.none() | _SECONDS),
    st.tuples(st.just("before"), _SHAPES, _SHAPES),
    st.tuples(st.just("whenever"), _SHAPES, _SHAPES, _WITHIN),
)


def _realize_pattern(shape: tuple, regions: Sequence[StateFormula]) -> PatternSpec:
    kind, first, *rest = shape
    p = _realize(first, regions)
    if kind == "always":
        return AlwaysP(p)
    if kind == "never":
        return AlwaysP(Neg(p))
    if kind == "eventually":
        return EventuallyP(p, rest[0])
    q = _realize(rest[0], regions)
    return BeforeP(p, q) if kind == "before" else WheneverP(p, q, rest[1])


def patterns(mission: Mission) -> st.SearchStrategy[PatternSpec]:
    """Rule patterns of all five kinds (``never P`` as ``AlwaysP(Neg(P))``) over
    `formulas(mission)`."""
    regions = _regions(mission)
    return _PATTERN_SHAPES.map(lambda shape: _realize_pattern(shape, regions))


@st.composite
def missions(draw: st.DrawFn) -> Mission:
    """Small valid missions with every kind of element and rule."""
    lanes = 2 + _below(draw, 3)
    road = Road(lanes, _pick(draw, (300.0, 600.0, 1000.0)), 30.0)
    checkpoints = _checkpoints(draw, road)
    mission = Mission(
        "generated",
        road,
        StartState(_below(draw, lanes), 0.0, 20.0),
        _goal(draw, road),
        checkpoints=checkpoints,
        restricted=_restricted(draw, road),
        order=_order(draw, checkpoints),
        budget=_budget(draw),
    )
    rules = tuple(RuleSpec(f"r{k}", draw(patterns(mission))) for k in range(_below(draw, 4)))
    return dataclasses.replace(mission, rules=rules)


# --- samples and traces ---------------------------------------------------------


def _formula_constants(f: StateFormula) -> Iterator[tuple[str, float]]:
    if isinstance(f, Cmp):
        yield f.var, f.value
    elif isinstance(f, AtRegion | Overlaps):
        yield "position", f.start
        yield "position", f.end
    elif isinstance(f, Neg):
        yield from _formula_constants(f.operand)
    elif isinstance(f, Conj | Disj):
        for g in f.operands:
            yield from _formula_constants(g)


def _pattern_constants(p: PatternSpec) -> Iterator[tuple[str, float]]:
    if isinstance(p, AlwaysP):
        yield from _formula_constants(p.formula)
    elif isinstance(p, EventuallyP):
        yield from _formula_constants(p.formula)
        if p.within is not None:
            yield "time", p.within
    elif isinstance(p, BeforeP):
        yield from _formula_constants(p.first)
        yield from _formula_constants(p.second)
    else:
        yield from _formula_constants(p.trigger)
        yield from _formula_constants(p.response)


def _landmarks(mission: Mission) -> dict[str, list[float]]:
    """Per variable, the values where the mission's verdict may change."""
    marks: dict[str, set[float]] = {
        "position": set(),
        "time": set(),
        "fuel": set(),
        "speed": set(),
        "gap": set(),
        "ttc": set(),
    }
    for c in mission.checkpoints:
        marks["position"] |= {c.start, c.end}
        if c.deadline is not None:
            marks["time"].add(c.deadline)
    for r in mission.restricted:
        marks["position"] |= {r.start, r.end}
    marks["position"] |= {mission.goal.start, mission.goal.end}
    if mission.budget.time is not None:
        marks["time"].add(mission.budget.time)
    if mission.budget.fuel is not None:
        marks["fuel"].add(mission.budget.fuel)
    for rule in mission.rules:
        for var, value in _pattern_constants(rule.pattern):
            if var in marks:
                marks[var].add(value)
    return {var: sorted(v for v in values if math.isfinite(v)) for var, values in marks.items()}


_NUDGES = (-1.0, -0.25, 0.25, 1.0)


def _near(draw: st.DrawFn, marks: Sequence[float], low: float, high: float) -> float:
    """A landmark exactly, one float step or a small step to either side of one,
    or anything in [low, high]."""
    way = _pick(draw, ("exact", "adjacent", "nudged", "anywhere")) if marks else "anywhere"
    if way == "anywhere":
        return low + draw(_FRACTION) * (high - low)
    mark = _pick(draw, marks)
    if way == "exact":
        return mark
    if way == "adjacent":
        return math.nextafter(mark, _pick(draw, (-math.inf, math.inf)))
    return mark + _pick(draw, _NUDGES)


def _lateral(draw: st.DrawFn, mission: Mission, lane: int) -> float:
    w = mission.road.lane_width
    # ±(w/2 − half width) puts the footprint's edge exactly on the neighbouring
    # lane's band edge: the boundary of every `Overlaps`.
    edge = w / 2 - mission.vehicle.width / 2
    offset = _pick(draw, (0.0, edge, -edge, None))
    if offset is None:
        offset = (draw(_FRACTION) - 0.5) * w
    return lane * w + offset


def _targets(mission: Mission) -> list[tuple[int, int, float, float]]:
    """Where a trace may head: (lowest lane, highest lane, start, end) of every
    region (restricted ones widened by a lane each side, to graze them), and of
    the whole road."""
    last = mission.road.lanes - 1
    targets = [(c.lane, c.lane, c.start, c.end) for c in mission.checkpoints]
    targets += [
        (max(r.lanes[0] - 1, 0), min(r.lanes[1] + 1, last), r.start, r.end)
        for r in mission.restricted
    ]
    low, high = mission.goal.lanes or (0, last)
    goal = mission.goal
    targets.append((low, high, goal.start, min(goal.end, goal.start + 50.0)))
    targets.append((0, last, -10.0, mission.road.length + 10.0))
    return targets


def _waypoint(
    draw: st.DrawFn, targets: Sequence[tuple[int, int, float, float]]
) -> tuple[float, int]:
    """A (position, lane) in, at the edge of, or just outside a target."""
    low, high, start, end = _pick(draw, targets)
    position = _near(draw, (start, end), start - 20.0, end + 20.0)
    return position, low + _below(draw, high - low + 1)


def _on_frame(draw: st.DrawFn, mission: Mission, time: float) -> float:
    """The time of the frame nearest `time`, as j/f or as j·(1/f)."""
    f = mission.simulation.frequency
    if not math.isfinite(time):
        return time
    j = round(time * f)
    return j / f if draw(_MAYBE) else j * (1.0 / f)


def _top(draw: st.DrawFn, marks: Sequence[float], scale: float) -> float:
    # The largest value a trace reaches: at, just beside or away from a limit,
    # so that about half the traces cross each one.
    return max(_near(draw, marks, 0.0, scale), 0.0)


def _rising(draw: st.DrawFn, marks: Sequence[float], top: float, size: int) -> list[float]:
    # Non-decreasing values in [0, top] ending at top, biased to the landmarks
    # below top.
    if size == 0:
        return []
    below = [m for m in marks if 0.0 <= m <= top] + [top]
    values = [min(max(_near(draw, below, 0.0, top), 0.0), top) for _ in range(size - 1)]
    return [*sorted(values), top]


def _frames_rising(draw: st.DrawFn, mission: Mission, times: list[float]) -> list[float]:
    # j/f and j·(1/f) may differ by an ulp either way: keep the snapped times
    # non-decreasing.
    out: list[float] = []
    for t in times:
        snapped = _on_frame(draw, mission, t)
        out.append(max(snapped, out[-1]) if out else snapped)
    return out


def _others(draw: st.DrawFn, marks: dict[str, list[float]]) -> dict[str, float]:
    # speed, gap and ttc near the constants rules compare them with; gap and
    # ttc are sometimes inf (no vehicle relevant).
    values = {var: _near(draw, marks[var], 0.0, 40.0) for var in ("speed", "gap", "ttc")}
    for var in ("gap", "ttc"):
        if _below(draw, 4) == 0:
            values[var] = math.inf
    return values


def _tour(draw: st.DrawFn, mission: Mission) -> list[tuple[float, int]]:
    # A stop inside every checkpoint and the goal: with positions sorted, the
    # traces that can succeed.
    stops = [(c.start, c.end, c.lane, c.lane) for c in mission.checkpoints]
    goal = mission.goal
    low, high = goal.lanes or (0, mission.road.lanes - 1)
    stops.append((goal.start, min(goal.end, goal.start + 50.0), low, high))
    return [
        (start + draw(_FRACTION) * (end - start), low + _below(draw, high - low + 1))
        for start, end, low, high in stops
    ]


@st.composite
def samples(draw: st.DrawFn, mission: Mission) -> Sample:
    """One instant near `mission`'s landmarks, with ``y`` consistent with ``lane``."""
    marks = _landmarks(mission)
    position, lane = _waypoint(draw, _targets(mission))
    time = _on_frame(draw, mission, _top(draw, marks["time"], _TIME_SCALE))
    fuel = _top(draw, marks["fuel"], _FUEL_SCALE)
    y = _lateral(draw, mission, lane)
    return Sample(time, position, lane, y, fuel=fuel, **_others(draw, marks))


@st.composite
def traces(draw: st.DrawFn, mission: Mission, max_size: int = 10) -> list[Sample]:
    """Finite traces for `mission`: up to `max_size` steps each heading for one
    of its regions (or anywhere on the road), and in half of the traces one
    more step inside each checkpoint and the goal. Positions increase, except
    in about one trace in ten, which wanders back and forth; time and fuel
    never decrease and end at, just beside or away from the mission's limits."""
    marks = _landmarks(mission)
    targets = _targets(mission)
    size = draw(st.integers(0, max_size))
    waypoints = [_waypoint(draw, targets) for _ in range(size)]
    if _below(draw, 2) == 0:
        waypoints += _tour(draw, mission)
    if _below(draw, 10) > 0:
        waypoints.sort()
    n = len(waypoints)
    rising = _rising(draw, marks["time"], _top(draw, marks["time"], _TIME_SCALE), n)
    times = _frames_rising(draw, mission, rising)
    fuel = _rising(draw, marks["fuel"], _top(draw, marks["fuel"], _FUEL_SCALE), n)
    trace = []
    for (position, lane), time, used in zip(waypoints, times, fuel, strict=True):
        y = _lateral(draw, mission, lane)
        trace.append(Sample(time, position, lane, y, fuel=used, **_others(draw, marks)))
    return trace
