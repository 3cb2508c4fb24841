"""The reference evaluator: a mission's meaning on a whole finite trace.

Each element is judged by plain quantifiers over the trace, written from the
mission language's meaning and nothing else: no automaton, no state, and no
code shared with `rtaa.spec.automaton` beyond the formulas' ``holds``. The
property tests hold the mission automaton to this.

Time is counted in whole frames, as the language defines it: a sample at time
t is at frame j, the frame nearest t·f (`rtaa.spec.frames.frame_of`), and every
comparison with a mission time is decided on j in exact rational arithmetic
(`frame_test`), never on the float t. The automaton reaches the same verdicts
through float guards at half-frame thresholds; the two do not share that code.

Samples come in non-decreasing mission time. "Passed" is irrevocable: once a
checkpoint's range or deadline is passed unvisited, a later visit (after
driving backwards, say) does not count.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from rtaa.spec.formula import (
    AlwaysP,
    BeforeP,
    Cmp,
    Conj,
    Disj,
    EventuallyP,
    Neg,
    PatternSpec,
    Sample,
    StateFormula,
    WheneverP,
)
from rtaa.spec.frames import exact, frame_of, frame_test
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
    f = mission.simulation.frequency
    trace = tuple(_Framed(s, frame_of(s.time, f), f) for s in samples)
    results: dict[str, bool] = {}
    for c in mission.checkpoints:
        results[f"checkpoint {c.name}"] = _visited(c, trace)
    if mission.order:
        results["order"] = _in_order([mission.checkpoint(n) for n in mission.order], trace)
    for r in mission.restricted:
        results[f"restricted {r.name}"] = not any(
            _overlaps(r, mission.road, mission.vehicle, s.sample) for s in trace
        )
    results["goal"] = any(_at_goal(mission.goal, mission.road, s.sample) for s in trace)
    if mission.budget.time is not None:
        limit = mission.budget.time
        results["budget.time"] = not any(s.at(">", limit) for s in trace)
    if mission.budget.fuel is not None:
        results["budget.fuel"] = not any(s.sample.fuel > mission.budget.fuel for s in trace)
    for rule in mission.rules:
        results[f"rule {rule.name}"] = _holds(rule.pattern, trace)
    return Verdict(results, all(results.values()))


@dataclass(frozen=True, slots=True)
class _Framed:
    """A sample with its frame index j (at mission time j/f)."""

    sample: Sample
    frame: int | float
    """The frame index; a non-finite time is its own (float) frame."""
    frequency: float

    def at(self, op: str, seconds: float) -> bool:
        """``time OP seconds`` at this frame, exactly."""
        return frame_test(self.frame, op, seconds, self.frequency)

    def holds(self, f: StateFormula) -> bool:
        """`f` here, with its ``time`` atoms decided on the frame."""
        if isinstance(f, Cmp) and f.var == "time":
            return self.at(f.op, f.value)
        if isinstance(f, Neg):
            return not self.holds(f.operand)
        if isinstance(f, Conj):
            return all(self.holds(g) for g in f.operands)
        if isinstance(f, Disj):
            return any(self.holds(g) for g in f.operands)
        return f.holds(self.sample)


# --- mission elements ---------------------------------------------------------


def _visits(c: Checkpoint, s: _Framed) -> bool:
    """In C's lane and range, no later than its deadline."""
    on_time = c.deadline is None or s.at("<=", c.deadline)
    p = s.sample
    return p.lane == c.lane and c.start <= p.position <= c.end and on_time


def _passes(c: Checkpoint, s: _Framed) -> bool:
    """Beyond C's range, or later than its deadline."""
    return s.sample.position > c.end or (c.deadline is not None and s.at(">", c.deadline))


def _visited(c: Checkpoint, trace: Sequence[_Framed]) -> bool:
    """Some step visits C, and no earlier step passed it."""
    return any(
        _visits(c, s) and not any(_passes(c, p) for p in trace[:i]) for i, s in enumerate(trace)
    )


def _in_order(checkpoints: Sequence[Checkpoint], trace: Sequence[_Framed]) -> bool:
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


def _holds(pattern: PatternSpec, trace: Sequence[_Framed]) -> bool:
    """The finite-trace meaning of a rule pattern."""
    if isinstance(pattern, AlwaysP):
        return all(s.holds(pattern.formula) for s in trace)
    if isinstance(pattern, EventuallyP):
        within = pattern.within
        return any(
            s.holds(pattern.formula) and (within is None or s.at("<=", within)) for s in trace
        )
    if isinstance(pattern, BeforeP):
        first, second = pattern.first, pattern.second
        return all(
            any(p.holds(first) for p in trace[: j + 1])
            for j, s in enumerate(trace)
            if s.holds(second)
        )
    if isinstance(pattern, WheneverP):
        trigger, response = pattern.trigger, pattern.response
        # j − i ≤ within·f, in exact arithmetic (the frames the bound covers).
        covered = exact(pattern.within) * exact(trace[0].frequency) if trace else 0
        return all(
            any(
                trace[j].holds(response) and trace[j].frame - s.frame <= covered
                for j in range(i, len(trace))
            )
            for i, s in enumerate(trace)
            if s.holds(trigger)
        )
    raise TypeError(f"unknown rule pattern {pattern!r}")
