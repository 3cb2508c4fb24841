"""Visiting orders of the remaining checkpoints: which orders the feasibility bound
tries (`VisitPlans.plan`), and which remaining sets can no longer succeed
whatever the vehicle does. They depend only on which checkpoints remain, so
each set's `Plan` is built once and cached.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from rtaa.errors import ConfigError
from rtaa.spec.mission import Mission, Road
from rtaa.spec.obligations import Obligation, impossible, span

__all__ = ["MAX_ENUMERATED", "MAX_ORDERS", "Plan", "Stop", "VisitPlans", "lane_band"]

MAX_ENUMERATED = 6
"""Most remaining checkpoints whose visiting orders are all tried (6! = 720)."""

MAX_ORDERS = 120
"""Most visiting orders kept per evaluation; beyond, unordered checkpoints are
bounded one by one (looser, still sound) to keep an evaluation cheap."""

_INF = math.inf


@dataclass(frozen=True, slots=True)
class Stop:
    """A remaining checkpoint as the bound needs it."""

    name: str
    index: int
    """Its place among the mission's checkpoints (declaration order)."""
    start: float
    end: float
    reach: float
    """Last position at which a visit still lets the mission succeed, m."""
    band_low: float
    band_high: float
    """Lateral positions counted as its lane, m (outer lanes extend off the road)."""
    deadline: float
    """Mission time by which it must be visited, s; inf without a deadline."""


@dataclass(frozen=True, slots=True)
class Plan:
    """What depends only on which checkpoints remain: the visiting orders to try
    (`FeasibilityBound.plan`)."""

    stops: tuple[Stop, ...]
    sequences: tuple[tuple[Stop, ...], ...]
    loose: tuple[Stop, ...] = ()
    """Checkpoints bounded one by one (too many orders to try them all)."""
    failure: Obligation | None = None


def lane_band(road: Road, low_lane: int, high_lane: int) -> tuple[float, float]:
    """Lateral positions whose closest lane lies in [low_lane, high_lane], m.

    Bands are closed (a point halfway between two centres counts for both) and
    the outer lanes extend off the road: both only make the bound looser."""
    w = road.lane_width
    low = -_INF if low_lane <= 0 else (low_lane - 0.5) * w
    high = _INF if high_lane >= road.lanes - 1 else (high_lane + 0.5) * w
    return low, high


def _respects(seq: tuple[Stop, ...], ordered: tuple[Stop, ...]) -> bool:
    return tuple(s for s in seq if s in ordered) == ordered


def _fits(seq: tuple[Stop, ...]) -> bool:
    """Whether positions allow this order at all (from any start position)."""
    furthest = -_INF
    for stop in seq:
        furthest = max(furthest, stop.start)
        if furthest > stop.reach:
            return False
    return True


class VisitPlans:
    """The `Plan` of every set of remaining checkpoints of one mission, built on request."""

    def __init__(self, mission: Mission, max_enumerated: int = MAX_ENUMERATED) -> None:
        road, goal = mission.road, mission.goal
        self._max_enumerated = max_enumerated
        self._goal = goal
        self._order = mission.order
        # Without goal lanes the goal is reached on crossing goal.start, which ends
        # the mission; with them the vehicle may pass goal.start on another lane,
        # but past goal.end the goal can never be reached.
        last = goal.start if goal.lanes is None else goal.end
        self.stops: dict[str, Stop] = {
            c.name: Stop(
                c.name,
                i,
                c.start,
                c.end,
                min(c.end, last),
                *lane_band(road, c.lane, c.lane),
                _INF if c.deadline is None else c.deadline,
            )
            for i, c in enumerate(mission.checkpoints)
        }
        """Every checkpoint of the mission as the bound needs it, by name."""
        self._plans: dict[tuple[str, ...], Plan] = {}

    def plan(self, remaining: tuple[str, ...]) -> Plan:
        """The visiting orders tried when `remaining` checkpoints are left (cached).

        Raises `ConfigError` when `remaining` names a checkpoint the mission lacks.
        """
        plan = self._plans.get(remaining)
        if plan is None:
            plan = self._plans[remaining] = self._make_plan(remaining)
        return plan

    def _make_plan(self, remaining: tuple[str, ...]) -> Plan:
        unknown = sorted(set(remaining) - self.stops.keys())
        if unknown:
            raise ConfigError(f"progress names unknown checkpoints {unknown}")
        left = set(remaining)
        stops = tuple(s for s in self.stops.values() if s.name in left)
        failure = self._static_failure(stops)
        if failure is not None:
            return Plan(stops, (), failure=failure)
        ordered = tuple(self.stops[n] for n in self._order if n in left)
        unordered = tuple(s for s in stops if s not in ordered)
        sequences: tuple[tuple[Stop, ...], ...] = ()
        if len(stops) <= self._max_enumerated:
            sequences = tuple(
                seq
                for seq in itertools.permutations(stops)
                if _respects(seq, ordered) and _fits(seq)
            )
            if not sequences:
                names = ", ".join(s.name for s in stops)
                why = f"no order of visiting checkpoints {names} fits their ranges"
                return Plan(stops, (), failure=impossible("order", why))
        if not sequences or len(sequences) > MAX_ORDERS:
            return Plan(stops, (ordered,), loose=unordered)
        return Plan(stops, sequences)

    def _static_failure(self, stops: tuple[Stop, ...]) -> Obligation | None:
        """An obligation broken whatever the vehicle's state, or None."""
        left = {s.name for s in stops}
        pending = [n for n in self._order if n in left]
        visited = [n for n in self._order if n not in left]
        # The remaining ordered checkpoints must be a suffix of the order.
        if pending and visited and self._order.index(visited[-1]) > self._order.index(pending[0]):
            return impossible("order", f"checkpoint {visited[-1]} was visited before "
                               f"{pending[0]}, which the order puts first")
        goal = self._goal
        for stop in stops:
            if stop.start > stop.reach:
                why = (f"the goal's start ({goal.start:g} m): the mission ends when the goal "
                       "is reached" if goal.lanes is None else f"the goal's end "
                       f"({goal.end:g} m): past it the goal can no longer be reached")
                return impossible(f"checkpoint {stop.name}", f"checkpoint {stop.name} "
                                   f"({span(stop.start, stop.end)}) lies beyond {why}")
        # Position never decreases, so an ordered checkpoint is visited at or past
        # the start of every checkpoint the order puts before it.
        furthest: Stop | None = None
        for name in pending:
            stop = self.stops[name]
            if furthest is not None and stop.reach < furthest.start:
                return impossible("order", f"checkpoint {stop.name} "
                                   f"({span(stop.start, stop.end)}) lies behind checkpoint "
                                   f"{furthest.name} (from {furthest.start:g} m), which the "
                                   "order visits first")
            if furthest is None or stop.start > furthest.start:
                furthest = stop
        if goal.start > goal.end:
            return impossible("goal", f"goal range {goal.start:g}–{goal.end:g} m is empty")
        return None
