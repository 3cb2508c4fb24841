"""The predicate automata of a mission: one small automaton per element and rule.

Every mission element (checkpoint, order, restricted region, goal, budget) and
every rule becomes a deterministic automaton: numbered locations, some
accepting, some rejecting (a rejecting location is a sink: the violation is
irrevocable), and edges guarded by `rtaa.spec.formula` state formulas. Timed
obligations may also read and write one real-valued register ``r``, like a
timed automaton with one clock. A component's edges out of a location are
tried in order; the first enabled one fires; if none is, the component stays.
Every automaton starts in location 0.

Samples are read in non-decreasing mission time; the deadline automata rely on
it. Time is counted in whole frames of the mission's simulation frequency: every
comparison with a mission time (deadlines, the time budget, ``time`` atoms and
``within`` bounds) is converted here, once and exactly, by `rtaa.spec.frames`.
`rtaa.spec.automaton` builds their product.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from rtaa.errors import ConfigError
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
from rtaa.spec.frames import frame_count, half_frame, pattern_on_frames, time_test
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    RestrictedRegion,
    Road,
    RuleSpec,
    VehicleParams,
)

__all__ = [
    "GOAL_REACHED",
    "MISSED",
    "VISITED",
    "ClockGuard",
    "Edge",
    "Location",
    "PredicateAutomaton",
    "Update",
    "at_checkpoint",
    "at_goal",
    "components_of",
    "in_restricted",
]

# --- region atoms -------------------------------------------------------------


def at_checkpoint(checkpoint: Checkpoint) -> AtRegion:
    """``at C``: in the checkpoint's lane with position in its range."""
    c = checkpoint
    return AtRegion(c.name, c.lane, c.lane, c.start, c.end)


def in_restricted(region: RestrictedRegion, road: Road, vehicle: VehicleParams) -> Overlaps:
    """``in R``: the footprint (half width = vehicle width / 2) overlaps the band
    of lanes ``lo .. hi``, y ∈ (lo·w − w/2, hi·w + w/2), with position in range."""
    w = road.lane_width
    low, high = region.lanes
    return Overlaps(
        region.name, low * w - w / 2, high * w + w / 2, region.start, region.end, vehicle.width / 2
    )


def at_goal(goal: Goal, road: Road) -> AtRegion:
    """``at goal``: position in the goal range, on its lanes or on any lane of the road."""
    low, high = goal.lanes if goal.lanes is not None else (0, road.lanes - 1)
    return AtRegion("goal", low, high, goal.start, goal.end)


# --- automata as data -----------------------------------------------------------


class Update(StrEnum):
    """What an edge does to the component's register."""

    KEEP = "keep"
    SET = "set"
    """r := the sample's time."""
    CLEAR = "clear"
    """r := 0 (so equal locations give equal states, whatever the history)."""


@dataclass(frozen=True, slots=True)
class ClockGuard:
    """``time − r OP bound``: how long ago the register was set, compared to `bound` s."""

    op: str
    bound: float
    within: float | None = None
    """The ``within`` bound as written, s, when `bound` is its half-frame
    threshold (for pictures; `bound` decides)."""

    def __post_init__(self) -> None:
        if self.op not in ("<=", ">"):
            raise ConfigError(f"clock guards compare with <= or >, found {self.op!r}")


@dataclass(frozen=True, slots=True)
class Location:
    """A location of a predicate automaton; a rejecting one is a sink."""

    name: str
    accepting: bool = False
    rejecting: bool = False


@dataclass(frozen=True, slots=True)
class Edge:
    """``source --[guard ∧ clock] / update--> target``."""

    source: int
    target: int
    guard: StateFormula
    clock: ClockGuard | None = None
    update: Update = Update.KEEP


@dataclass(frozen=True)
class PredicateAutomaton:
    """One mission element or rule as a deterministic automaton; starts in location 0."""

    name: str
    """As reported by `MissionAutomaton.violations`: "checkpoint A", "rule early_A", …"""
    kind: str
    """checkpoint, order, restricted, goal, budget or rule."""
    locations: tuple[Location, ...]
    edges: tuple[Edge, ...]

    def outgoing(self, location: int) -> tuple[Edge, ...]:
        """The edges out of `location`, in the order they are tried."""
        return tuple(e for e in self.edges if e.source == location)


def _both(*operands: StateFormula) -> StateFormula:
    return Conj(operands)


def _either(*operands: StateFormula) -> StateFormula:
    return Disj(operands)


_TRUE = Const(True)

_PENDING = 0
VISITED = 1
"""The location of a checkpoint automaton once the checkpoint is visited."""
MISSED = 2
"""The (rejecting) location of a checkpoint automaton once it is missed."""
GOAL_REACHED = 1
"""The location of the goal automaton once the goal is reached."""


def _checkpoint(c: Checkpoint, frequency: float) -> PredicateAutomaton:
    visit, passed = _visit_and_passed(c, frequency)
    return PredicateAutomaton(
        f"checkpoint {c.name}",
        "checkpoint",
        (
            Location("pending"),
            Location("visited", accepting=True),
            Location("missed", rejecting=True),
        ),
        (Edge(_PENDING, VISITED, visit), Edge(_PENDING, MISSED, passed)),
    )


def _visit_and_passed(c: Checkpoint, frequency: float) -> tuple[StateFormula, StateFormula]:
    """When C counts as visited, and when, not visited, it is missed. The two
    never hold together: a visit needs position ≤ end and time ≤ deadline."""
    at = at_checkpoint(c)
    beyond = Cmp("position", ">", c.end)
    if c.deadline is None:
        return at, beyond
    on_time, late = time_test("<=", c.deadline, frequency), time_test(">", c.deadline, frequency)
    return _both(at, on_time), _either(beyond, late)


def _order(mission: Mission, frequency: float) -> PredicateAutomaton:
    # Location k awaits order[k]; one index per step at most, so a step that
    # completes c_k cannot also count for c_{k+1} (i_k < i_{k+1} strictly).
    n = len(mission.order)
    done, violated = n, n + 1
    locations = [Location(f"await {name}") for name in mission.order]
    locations += [Location("done", accepting=True), Location("violated", rejecting=True)]
    edges = []
    for k, name in enumerate(mission.order):
        visit, passed = _visit_and_passed(mission.checkpoint(name), frequency)
        edges += [Edge(k, k + 1 if k + 1 < n else done, visit), Edge(k, violated, passed)]
    return PredicateAutomaton("order", "order", tuple(locations), tuple(edges))


def _restricted(r: RestrictedRegion, road: Road, vehicle: VehicleParams) -> PredicateAutomaton:
    return PredicateAutomaton(
        f"restricted {r.name}",
        "restricted",
        (Location("clear", accepting=True), Location("entered", rejecting=True)),
        (Edge(0, 1, in_restricted(r, road, vehicle)),),
    )


def _goal(goal: Goal, road: Road) -> PredicateAutomaton:
    return PredicateAutomaton(
        "goal",
        "goal",
        (Location("en route"), Location("reached", accepting=True)),
        (Edge(0, GOAL_REACHED, at_goal(goal, road)),),
    )


def _exceeds(var: str, limit: float, frequency: float) -> StateFormula:
    return time_test(">", limit, frequency) if var == "time" else Cmp(var, ">", limit)


def _budget(budget: Budget, frequency: float) -> list[PredicateAutomaton]:
    limits = [("time", budget.time), ("fuel", budget.fuel)]
    return [
        PredicateAutomaton(
            f"budget.{var}",
            "budget",
            (Location("within", accepting=True), Location("exceeded", rejecting=True)),
            (Edge(0, 1, _exceeds(var, limit, frequency)),),
        )
        for var, limit in limits
        if limit is not None
    ]


def _negate(f: StateFormula) -> StateFormula:
    # `never P` arrives as AlwaysP(Neg(P)); its violation guard reads "P", not "not not P".
    return f.operand if isinstance(f, Neg) else Neg(f)


def _rule(rule: RuleSpec, frequency: float) -> PredicateAutomaton:
    p = pattern_on_frames(rule.pattern, frequency)
    name = f"rule {rule.name}"
    locations: tuple[Location, ...]
    if isinstance(p, AlwaysP):
        locations = (Location("holding", accepting=True), Location("violated", rejecting=True))
        return PredicateAutomaton(name, "rule", locations, (Edge(0, 1, _negate(p.formula)),))
    if isinstance(p, EventuallyP):
        if p.within is None:
            locations = (Location("waiting"), Location("done", accepting=True))
            return PredicateAutomaton(name, "rule", locations, (Edge(0, 1, p.formula),))
        # Time never decreases, so once time > within no later step can count.
        locations = (
            Location("waiting"),
            Location("done", accepting=True),
            Location("expired", rejecting=True),
        )
        edges = (
            Edge(0, 1, _both(p.formula, time_test("<=", p.within, frequency))),
            Edge(0, 2, time_test(">", p.within, frequency)),
        )
        return PredicateAutomaton(name, "rule", locations, edges)
    if isinstance(p, BeforeP):
        locations = (
            Location("waiting", accepting=True),
            Location("released", accepting=True),
            Location("violated", rejecting=True),
        )
        edges = (Edge(0, 1, p.first), Edge(0, 2, _both(p.second, _negate(p.first))))
        return PredicateAutomaton(name, "rule", locations, edges)
    if isinstance(p, WheneverP):
        return _whenever(name, p, frequency)
    raise TypeError(f"unknown rule pattern {p!r}")


def _whenever(name: str, p: WheneverP, frequency: float) -> PredicateAutomaton:
    # One register suffices: r holds the time of the earliest undischarged
    # trigger. Time never decreases, so every later trigger's deadline is no
    # earlier than r + within: a response in time for r is in time for all of
    # them and discharges them together, and if r's deadline passes the rule is
    # violated whatever the later triggers do. A trigger at a step where the
    # response holds is discharged at once (j = i), hence "P and not Q".
    if p.within < 0:
        raise ConfigError(f"{name}: 'within' must be ≥ 0, found {p.within}")
    locations = (
        Location("idle", accepting=True),
        Location("pending"),
        Location("violated", rejecting=True),
    )
    # j − i ≤ W frames, W = ⌊within·f⌋, read on times in seconds as
    # (time − r) ≤ (W + ½)/f: exact for times within a quarter frame of frames.
    bound = p.within
    if math.isfinite(bound):
        bound = half_frame(frame_count(bound, frequency), frequency)
    edges = (
        Edge(0, 1, _both(p.trigger, _negate(p.response)), update=Update.SET),
        Edge(1, 2, _TRUE, ClockGuard(">", bound, p.within)),
        Edge(1, 0, p.response, ClockGuard("<=", bound, p.within), Update.CLEAR),
    )
    return PredicateAutomaton(name, "rule", locations, edges)


def components_of(mission: Mission) -> tuple[PredicateAutomaton, ...]:
    """Every predicate automaton of `mission`: checkpoints, order, restricted
    regions, goal, budget, rules, in that order."""
    frequency = mission.simulation.frequency
    parts = [_checkpoint(c, frequency) for c in mission.checkpoints]
    if mission.order:
        parts.append(_order(mission, frequency))
    parts += [_restricted(r, mission.road, mission.vehicle) for r in mission.restricted]
    parts.append(_goal(mission.goal, mission.road))
    parts += _budget(mission.budget, frequency)
    parts += [_rule(rule, frequency) for rule in mission.rules]
    return tuple(parts)
