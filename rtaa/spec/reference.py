"""The reference evaluator: a mission's meaning on a whole finite trace.

Each element is judged by plain quantifiers over the trace, written from the
mission language's meaning and nothing else: no automaton, no state, and no
code shared with `rtaa.spec.automaton` beyond the formulas' ``holds``. The
property tests hold the mission automaton to this.

Samples come in non-decreasing mission time. "Passed" is irrevocable: once a
checkpoint's range or deadline is passed unvisited, a later visit (after
driving backwards, say) does not count.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from rtaa.spec.formula import AlwaysP, BeforeP, EventuallyP, PatternSpec, Sample, WheneverP
from rtaa.spec.mission import Checkpoint, Goal, Mission, RestrictedRegion, Road, VehicleParams

__all__ = ["Verdict", "evaluate"]


@dataclass(frozen=True)
class Verdict:
    """The judgement of one finite trace against one mission."""

    results: dict[str, bool]
    """Per element, keyed like `MissionAutomaton.violations` names them:
    "checkpoint A", "order", "restricted R1", "goal", "budget.time",
    "budget.fuel", "rule early_A"."""
    success: bool
    """Every element holds."""

    @property
    def failures(self) -> tuple[str, ...]:
        """The elements that do not hold."""
        return tuple(name for name, ok in self.results.items() if not ok)


def evaluate(mission: Mission, samples: Iterable[Sample]) -> Verdict:
    """Judge the finite trace `samples` against `mission`."""
    trace = tuple(samples)
    results: dict[str, bool] = {}
    for c in mission.checkpoints:
        results[f"checkpoint {c.name}"] = _visited(c, trace)
    if mission.order:
        results["order"] = _in_order([mission.checkpoint(n) for n in mission.order], trace)
    for r in mission.restricted:
        results[f"restricted {r.name}"] = not any(
            _overlaps(r, mission.road, mission.vehicle, s) for s in trace
        )
    results["goal"] = any(_at_goal(mission.goal, mission.road, s) for s in trace)
    if mission.budget.time is not None:
        results["budget.time"] = not any(s.time > mission.budget.time for s in trace)
    if mission.budget.fuel is not None:
        results["budget.fuel"] = not any(s.fuel > mission.budget.fuel for s in trace)
    for rule in mission.rules:
        results[f"rule {rule.name}"] = _holds(rule.pattern, trace)
    return Verdict(results, all(results.values()))


# --- mission elements ---------------------------------------------------------


def _visits(c: Checkpoint, s: Sample) -> bool:
    """In C's lane and range, no later than its deadline."""
    on_time = c.deadline is None or s.time <= c.deadline
    return s.lane == c.lane and c.start <= s.position <= c.end and on_time


def _passes(c: Checkpoint, s: Sample) -> bool:
    """Beyond C's range, or later than its deadline."""
    return s.position > c.end or (c.deadline is not None and s.time > c.deadline)


def _visited(c: Checkpoint, trace: Sequence[Sample]) -> bool:
    """Some step visits C, and no earlier step passed it."""
    return any(
        _visits(c, s) and not any(_passes(c, p) for p in trace[:i]) for i, s in enumerate(trace)
    )


def _in_order(checkpoints: Sequence[Checkpoint], trace: Sequence[Sample]) -> bool:
    """Steps i_1 < … < i_n visit c_1 … c_n, each i_k the first visit of c_k after
    i_{k-1}, and c_k is not passed in between (while it was the one awaited)."""
    previous = -1
    for c in checkpoints:
        after = range(previous + 1, len(trace))
        first = next((i for i in after if _visits(c, trace[i])), None)
        if first is None:
            return False
        if any(_passes(c, trace[j]) for j in range(previous + 1, first)):
            return False
        previous = first
    return True


def _overlaps(r: RestrictedRegion, road: Road, vehicle: VehicleParams, s: Sample) -> bool:
    """Position in R's range and the footprint [y ± width/2] overlaps the open band
    of R's lanes, from the left edge of the lowest to the right edge of the highest."""
    w = road.lane_width
    band_low = r.lanes[0] * w - w / 2
    band_high = r.lanes[1] * w + w / 2
    half = vehicle.width / 2
    in_range = r.start <= s.position <= r.end
    return in_range and s.y - half < band_high and s.y + half > band_low


def _at_goal(goal: Goal, road: Road, s: Sample) -> bool:
    """Position in the goal range, on its lanes (any lane of the road if none given)."""
    low, high = goal.lanes if goal.lanes is not None else (0, road.lanes - 1)
    return low <= s.lane <= high and goal.start <= s.position <= goal.end


# --- rules ----------------------------------------------------------------------


def _holds(pattern: PatternSpec, trace: Sequence[Sample]) -> bool:
    """The finite-trace meaning of a rule pattern."""
    if isinstance(pattern, AlwaysP):
        return all(pattern.formula.holds(s) for s in trace)
    if isinstance(pattern, EventuallyP):
        within = pattern.within
        return any(pattern.formula.holds(s) and (within is None or s.time <= within) for s in trace)
    if isinstance(pattern, BeforeP):
        first, second = pattern.first, pattern.second
        return all(
            any(first.holds(p) for p in trace[: j + 1])
            for j, s in enumerate(trace)
            if second.holds(s)
        )
    if isinstance(pattern, WheneverP):
        trigger, response, within = pattern.trigger, pattern.response, pattern.within
        return all(
            any(
                response.holds(trace[j]) and trace[j].time - s.time <= within
                for j in range(i, len(trace))
            )
            for i, s in enumerate(trace)
            if trigger.holds(s)
        )
    raise TypeError(f"unknown rule pattern {pattern!r}")
