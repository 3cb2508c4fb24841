"""S_m along the predicted successors as one compiled CasADi Function.

`MissionKernel` is the successor-safe monitor's S_m on its hot path. From the
frames, the per-successor S_p values and the region-entry frames that
`rtaa.monitor.kernel.AdmissibilityKernel` computed, and from z_t, it steps the
mission automaton along the prediction exactly as
`SuccessorSafeMonitor._mission_violation` does in Python — at the frame of a
period at which the ego enters a region atom, then at x̂_{t+k} — and checks
(x̂_{t+k}, ẑ_{t+k}) against S_m: no rejecting location, and the feasibility
lower bound of `rtaa.spec.feasibility` fits. It returns the first k at which
(x̂, ẑ) ∉ S_m, or 0.

Everything is translated term by term from the Python definitions, which stay
the reference, with the same floating-point operations in the same order (the
Python bound divides by v_max and multiplies out powers because CasADi
rewrites x·(1/v) as x/v and d³ as d·d²). The tests hold the two equal on
generated missions and states, at exact ties of the bound and one ulp either
side, and at every decision of faulted drives. z_t itself is checked by
`MissionAdmissibility.state_of` before either runs (locations its components
have, finite registers). The translation:

- state formulas and clock guards of `rtaa.spec.predicates` become SX
  comparisons and logic (`_formula`), each component's locations a chain of
  ``if_else`` over its edges in the order they are tried (`automaton_function`);
- the bound is built for every set of remaining checkpoints from its
  `FeasibilityBound.plan` (the visiting orders are fixed per set), and the set
  the automaton has left at ẑ_{t+k} selects one (`feasibility_function`).

Two cases fall back to the Python path, which `needs_python` reports: a period
in which the ego enters region atoms at two different frames (Python steps at
each; the kernel steps at one), and missions with more than
`MAX_COMPILED_CHECKPOINTS` checkpoints (2^n bounds would be built), for which
no S_m Function is built at all (`mission_function` returns None).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from rtaa.errors import ConfigError
from rtaa.model.compiled import compiled
from rtaa.monitor.kernel import lane_of
from rtaa.spec.automaton import MissionAutomaton, MissionState
from rtaa.spec.feasibility import FeasibilityBound, Plan
from rtaa.spec.formula import Logic, StateFormula, evaluate
from rtaa.spec.mission import Mission
from rtaa.spec.predicates import GOAL_REACHED, VISITED, PredicateAutomaton, Update

__all__ = [
    "MAX_COMPILED_CHECKPOINTS",
    "SAMPLE_FIELDS",
    "MissionKernel",
    "automaton_function",
    "feasibility_function",
    "mission_function",
]

MAX_COMPILED_CHECKPOINTS = 4
"""Most checkpoints for which S_m is compiled (one bound per subset: 16)."""

_INF = math.inf

SAMPLE_FIELDS = ("time", "position", "lane", "y", "speed", "gap", "ttc", "fuel")
"""A sample as the compiled functions read it: the fields of `rtaa.spec.formula.Sample`."""
_Sample = dict[str, Any]


# --- the mission automaton -------------------------------------------------------

_COMPARE = {
    "<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b, "==": lambda a, b: a == b, "!=": lambda a, b: a != b,
}


def _all(terms: list[Any]) -> Any:
    out: Any = ca.SX(1)
    for term in terms:
        out = ca.logic_and(out, term)
    return out


def _any(terms: list[Any]) -> Any:
    out: Any = ca.SX(0)
    for term in terms:
        out = ca.logic_or(out, term)
    return out


CASADI_LOGIC: Logic[Any] = Logic(
    const=lambda value: ca.SX(1 if value else 0),
    compare=lambda value, op, bound: _COMPARE[op](value, float(bound)),
    all=lambda terms: _all(list(terms)),
    any=lambda terms: _any(list(terms)),
    not_=ca.logic_not,
    shift=lambda value, offset: value + offset,
)
"""Truth on SX expressions (1 true, 0 false), for `rtaa.spec.formula.evaluate`."""


def _formula(f: StateFormula, s: _Sample) -> Any:
    """`f.holds(s)` as an SX expression: the one definition, `evaluate`, over SX."""
    return evaluate(f, CASADI_LOGIC, s.__getitem__)


def _component_step(a: PredicateAutomaton, location: Any, register: Any, s: _Sample) -> Any:
    """(location, register) of component `a` after reading `s`: in each location the
    first enabled edge fires; with none, the component stays."""
    new_location, new_register = location, register
    for source in range(len(a.locations)):
        target, value = ca.SX(source), register
        for e in reversed(a.outgoing(source)):
            condition = _formula(e.guard, s)
            if e.clock is not None:
                condition = ca.logic_and(
                    _COMPARE[e.clock.op](s["time"] - register, e.clock.bound), condition
                )
            after = {Update.KEEP: register, Update.SET: s["time"], Update.CLEAR: ca.SX(0.0)}
            target = ca.if_else(condition, e.target, target)
            value = ca.if_else(condition, after[e.update], value)
        if a.outgoing(source):
            here = location == source
            new_location = ca.if_else(here, target, new_location)
            new_register = ca.if_else(here, value, new_register)
    return new_location, new_register


def automaton_function(automaton: MissionAutomaton) -> ca.Function:
    """`MissionAutomaton.step` as an SX Function:
    step:(locations[n], registers[n], sample[8]) → (locations[n], registers[n]),
    the sample's fields in `SAMPLE_FIELDS` order."""
    n = len(automaton.components)
    locations, registers = ca.SX.sym("locations", n), ca.SX.sym("registers", n)
    sample = ca.SX.sym("sample", len(SAMPLE_FIELDS))
    s = dict(zip(SAMPLE_FIELDS, (sample[i] for i in range(len(SAMPLE_FIELDS))), strict=True))
    moved = [
        _component_step(a, locations[i], registers[i], s)
        for i, a in enumerate(automaton.components)
    ]
    return ca.Function(
        "step", [locations, registers, sample],
        [ca.vertcat(*(m[0] for m in moved)), ca.vertcat(*(m[1] for m in moved))],
        ["locations", "registers", "sample"], ["next_locations", "next_registers"],
    )


def _rejecting(automaton: MissionAutomaton, locations: Any) -> Any:
    return _any([
        locations[i] == k
        for i, a in enumerate(automaton.components)
        for k, loc in enumerate(a.locations)
        if loc.rejecting
    ])


def _succeeded(automaton: MissionAutomaton, locations: Any) -> Any:
    """The mission succeeded at these locations: the goal reached and every component
    accepting (`MissionAutomaton.goal_reached` and `is_accepting`), which ends the
    episode; nothing after it is judged."""
    goal = next((i for i, a in enumerate(automaton.components) if a.kind == "goal"), None)
    if goal is None:
        return ca.SX(0)
    accepting = [
        _any([locations[i] == k for k, loc in enumerate(a.locations) if loc.accepting])
        for i, a in enumerate(automaton.components)
    ]
    return ca.logic_and(locations[goal] == GOAL_REACHED, _all(accepting))


# --- the feasibility bound ------------------------------------------------------


def _interval_gap(low: Any, high: Any, band_low: float, band_high: float) -> Any:
    # feasibility._gap
    return ca.if_else(high < band_low, band_low - high,
                      ca.if_else(low > band_high, low - band_high, 0.0))


def _least_fuel(bound: FeasibilityBound, distance: Any, least_time: Any, time_left: Any) -> Any:
    # FeasibilityBound._least_fuel, with the branches on constants taken here.
    idle, per_metre, drag = bound.fuel_constants
    low = ca.fmax(least_time, 0.0)
    best = distance * (2.0 * drag / idle) ** (1.0 / 3.0) if idle > 0 else _INF
    duration = ca.fmin(ca.fmax(best, low), ca.fmax(time_left, low))
    spent = ca.if_else(
        duration == _INF,
        per_metre * distance,
        idle * duration + per_metre * distance
        + drag * (distance * distance * distance) / (duration * duration),
    )
    return ca.if_else(distance <= 0.0, idle * low, spent)


def _plan_feasible(bound: FeasibilityBound, plan: Plan, s: _Sample) -> Any:
    """`FeasibilityBound.is_feasible` at `s` with `plan`'s checkpoints left, on SX."""
    if plan.failure is not None:
        return ca.SX(0)
    if plan.loose:
        raise ValueError("loose checkpoints are not compiled")
    goal = bound.mission.goal
    x, t0, y = s["position"], s["time"], s["y"]
    finite = _all([ca.fabs(s[v]) < _INF for v in ("position", "time", "speed", "fuel", "y")])
    v_max = ca.fmax(bound.speed_limit, s["speed"])
    k = bound.lateral
    far = ca.fmax(x, goal.start)
    reachable = [x <= stop.reach for stop in plan.stops]
    for stop in plan.stops:
        far = ca.fmax(far, stop.start)
    earliest: dict[int, Any] = {}
    best_goal: Any = ca.SX(_INF)
    g_low, g_high = bound.goal_band
    for seq in plan.sequences:
        # The plan's orders fit their ranges, so with x within every reach the
        # Python loop never breaks: every sequence counts.
        pos, now, low, high = x, t0, y, y
        for stop in seq:
            pos = ca.fmax(pos, stop.start)
            gap = _interval_gap(low, high, stop.band_low, stop.band_high)
            t = ca.fmax(t0 + (pos - x) / v_max, now + gap * k)
            if k == 0.0:
                low, high = ca.SX(stop.band_low), ca.SX(stop.band_high)
            else:
                r = ca.fmax((t - now) / k, gap)
                edge = ca.if_else(high < stop.band_low, stop.band_low, stop.band_high)
                low2, high2 = ca.fmax(low - r, stop.band_low), ca.fmin(high + r, stop.band_high)
                crossed = low2 > high2  # binary rounding at a band edge
                low, high = ca.if_else(crossed, edge, low2), ca.if_else(crossed, edge, high2)
            now = t
            earliest[stop.index] = ca.fmin(earliest.get(stop.index, _INF), t)
        t_goal = ca.fmax(t0 + (far - x) / v_max, now + _interval_gap(low, high, g_low, g_high) * k)
        best_goal = ca.fmin(best_goal, t_goal)
    budget_time, budget_fuel = bound.budget
    fits = [finite, far <= goal.end, best_goal < _INF, *reachable]
    fits += [earliest[stop.index] <= stop.deadline for stop in plan.stops]
    fits.append(best_goal <= budget_time)
    if budget_fuel < _INF:
        fuel = s["fuel"] + _least_fuel(bound, far - x, best_goal - t0, budget_time - t0)
        fits.append(fuel <= budget_fuel)
    else:  # Python compares a fuel of 0 with it: false for a NaN budget
        fits.append(ca.SX(1 if budget_fuel >= 0.0 else 0))
    return _all(fits)


def feasibility_function(mission: Mission) -> ca.Function:
    """`FeasibilityBound.is_feasible` as an SX Function:
    feasible:(visited[c], sample[8]) → 1 or 0, where visited[j] is 1 when
    checkpoint j (declaration order) is visited and the rest remain; the
    sample's fields in `SAMPLE_FIELDS` order.

    Raises `ConfigError` for more than `MAX_COMPILED_CHECKPOINTS` checkpoints."""
    names = tuple(c.name for c in mission.checkpoints)
    if len(names) > MAX_COMPILED_CHECKPOINTS:
        raise ConfigError(f"{len(names)} checkpoints: S_m is compiled for at most "
                         f"{MAX_COMPILED_CHECKPOINTS}")
    bound = FeasibilityBound.from_mission(mission)
    visited = ca.SX.sym("visited", len(names))
    sample = ca.SX.sym("sample", len(SAMPLE_FIELDS))
    s = dict(zip(SAMPLE_FIELDS, (sample[i] for i in range(len(SAMPLE_FIELDS))), strict=True))
    selected = []
    for mask in range(2 ** len(names)):
        remaining = tuple(n for j, n in enumerate(names) if not mask >> j & 1)
        chosen = _all([
            visited[j] != 0 if mask >> j & 1 else visited[j] == 0 for j in range(len(names))
        ])
        selected.append(ca.logic_and(chosen, _plan_feasible(bound, bound.plan(remaining), s)))
    return ca.Function(
        "feasible", [visited, sample], [_any(selected)], ["visited", "sample"], ["feasible"]
    )


# --- the Function ---------------------------------------------------------------


def _period(mission: Mission, automaton: MissionAutomaton, frames_per_step: int,
            frame_dt: float, regions: int) -> ca.Function:
    """S_m over one period k: (locations[n], registers[n], frames[5×F], step[5],
    events[regions], t0, base, elapsed) → (locations[n], registers[n], outside,
    needs_python, succeeded), where `base` = (k − 1)·F and `elapsed` = k·F·Δt;
    `succeeded` when the mission succeeds in the period (then `outside` is 0)."""
    step, feasible = automaton_function(automaton), feasibility_function(mission)
    checkpoints = [i for i, a in enumerate(automaton.components) if a.kind == "checkpoint"]
    road, n, f_count = mission.road, len(automaton.components), frames_per_step
    locations, registers = ca.SX.sym("locations", n), ca.SX.sym("registers", n)
    frames, values = ca.SX.sym("frames", 5, f_count), ca.SX.sym("step", 5)
    events = ca.SX.sym("events", regions)
    t0, base, elapsed = ca.SX.sym("t0"), ca.SX.sym("base"), ca.SX.sym("elapsed")
    gap, ttc, lane, earliest = (values[row] for row in (0, 1, 3, 4))
    # The one frame of the period at which the ego enters a region atom, if any.
    entering = earliest < f_count - 1
    needs_python = _any([
        ca.logic_and(events[r] < f_count - 1, events[r] != earliest) for r in range(regions)
    ])
    state = ca.SX.zeros(5)
    for f in range(f_count - 1):
        state += ca.if_else(earliest == f, frames[:, f], 0.0)
    entry = ca.vertcat(
        t0 + (base + earliest + 1) * frame_dt, state[0],
        lane_of(state[1], road.lane_width, road.lanes), state[1], state[3], gap, ttc, state[4],
    )
    entered_locations, entered_registers = step(locations, registers, entry)
    after = ca.if_else(entering, entered_locations, locations)
    held = ca.if_else(entering, entered_registers, registers)
    # x̂_{t+k} itself.
    successor = frames[:, f_count - 1]
    sample = ca.vertcat(
        t0 + elapsed, successor[0], lane, successor[1], successor[3], gap, ttc, successor[4],
    )
    succeeded_first = ca.logic_and(entering, _succeeded(automaton, after))
    after, held = step(after, held, sample)
    visited = ca.vertcat(*(after[i] == VISITED for i in checkpoints))
    outside = ca.logic_or(_rejecting(automaton, after), ca.logic_not(feasible(visited, sample)))
    succeeded = ca.logic_or(succeeded_first, _succeeded(automaton, after))
    outside = ca.logic_and(outside, ca.logic_not(succeeded))
    results = ca.cse([after, held, outside, needs_python, succeeded])
    return ca.Function(
        "mission_period", [locations, registers, frames, values, events, t0, base, elapsed],
        results,
    )


def _build(mission: Mission, horizon: int, frames_per_step: int, frame_dt: float,
           regions: int) -> ca.Function:
    """(frames[5×HF], steps[5×H], events[regions×H], t0, locations[n], registers[n])
    → summary[2] = (first k with (x̂, ẑ) ∉ S_m or 0, 1 when the Python path is needed).

    One period's Function accumulated over the H periods (`mapaccum`): the
    generated code loops over it, so its size does not grow with H.
    """
    automaton = MissionAutomaton.from_mission(mission)
    n = len(automaton.components)
    period = _period(mission, automaton, frames_per_step, frame_dt, regions)
    frames = ca.MX.sym("frames", 5, horizon * frames_per_step)
    steps = ca.MX.sym("steps", 5, horizon)
    events = ca.MX.sym("events", regions, horizon)
    t0 = ca.MX.sym("t0")
    locations, registers = ca.MX.sym("locations", n), ca.MX.sym("registers", n)
    base = ca.DM([[(k - 1) * frames_per_step for k in range(1, horizon + 1)]])
    # The successor's time offset as the Python loop computes it: (k·F)·Δt.
    elapsed = ca.DM([[k * frames_per_step * frame_dt for k in range(1, horizon + 1)]])
    along = period.mapaccum("mission_periods", horizon, 2)
    _, _, outside, needs_python, succeeded = along(
        locations, registers, frames, steps, events, ca.repmat(t0, 1, horizon), base, elapsed
    )
    # The first period outside S_m, unless the mission succeeded before it (the episode
    # ends there).
    first_k = ca.MX(0)
    for k in range(horizon, 0, -1):
        before = ca.mmax(succeeded[: k - 1]) if k > 1 else ca.MX(0)
        first_k = ca.if_else(ca.logic_and(outside[k - 1], ca.logic_not(before)), k, first_k)
    summary = ca.vertcat(first_k, ca.mmax(needs_python))
    return ca.Function(
        "mission_sm", [frames, steps, events, t0, locations, registers], [summary],
        ["frames", "steps", "events", "t0", "locations", "registers"], ["summary"],
    )


def mission_function(mission: Mission, horizon: int, frames_per_step: int, frame_dt: float,
                     regions: int) -> ca.Function | None:
    """S_m of `mission` along H successors, uncompiled, for the prediction kernel to
    evaluate in its own call (`rtaa.monitor.kernel.AdmissibilityKernel`):
    (frames[5×HF], steps[5×H], events[regions×H], t0, locations[n], registers[n]) →
    summary[2] = (first k with (x̂, ẑ) ∉ S_m or 0, 1 when the Python path is needed);
    None when the mission has more than `MAX_COMPILED_CHECKPOINTS` checkpoints."""
    if len(mission.checkpoints) > MAX_COMPILED_CHECKPOINTS:
        return None
    return compiled(
        ("mission_sm", mission, horizon, frames_per_step, frame_dt, regions),
        lambda: _build(mission, horizon, frames_per_step, frame_dt, regions),
        False,
    )


class MissionKernel:
    """S_m of one mission along H predicted successors, evaluated in the prediction
    kernel's own call (an `AdmissibilityKernel` built with `mission_function`, which
    reads z_t with the rest of its input: `AdmissibilityKernel.load`'s `state`).

    `result()` is then (first k with (x̂, ẑ) ∉ S_m or 0, whether the Python path must
    decide instead).
    """

    def __init__(self, kernel: Any) -> None:
        if kernel.mission_summary is None:
            raise ConfigError("the kernel was built without the mission's S_m")
        self.kernel = kernel
        """The `AdmissibilityKernel` whose call evaluates S_m."""

    def result(self) -> tuple[int, bool]:
        """(first k with (x̂_{t+k}, ẑ_{t+k}) ∉ S_m, or 0; True when a period enters
        region atoms at two frames and the Python path must decide), of the kernel's
        last evaluation."""
        return self.result_of(tuple(self.kernel.mission_summary.tolist()))

    @staticmethod
    def result_of(summary: tuple[float, ...]) -> tuple[int, bool]:
        """`result` from the kernel's `mission_summary` values (what
        `AdmissibilityKernel.run` returns after the platform summary)."""
        first_k, needs_python = summary
        return int(first_k), needs_python != 0.0

    def evaluate(self, state: MissionState, t0: float) -> tuple[int, bool]:
        """`result` for z_t = `state` at `t0`, on the prediction loaded in the kernel
        (evaluated again)."""
        self.kernel.load_mission(state, t0)
        self.kernel.evaluate()
        return self.result()
