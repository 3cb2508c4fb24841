"""The compiled S_m (`rtaa.monitor.mission_kernel`) decides as the Python automaton and bound do.

The successor-safe monitor with ``compiled_sm=False`` steps `MissionAutomaton`
and evaluates `FeasibilityBound` at every successor in Python: the reference.
Both monitors see the same input and the same compiled prediction, so every
decision must agree to the violation (predicate, region, k); on generated
missions and states, and at every decision of real faulted drives in highway-env.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from branches import ran, requires
from hypothesis import event, given
from hypothesis import strategies as st
from shared import SPECS

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Decision
from rtaa.monitor.mission_kernel import (
    MAX_COMPILED_CHECKPOINTS,
    SAMPLE_FIELDS,
    automaton_function,
    feasibility_function,
)
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.sim.runner import Episode, RunSettings
from rtaa.spec.automaton import MissionAutomaton, MissionState
from rtaa.spec.compile import load_mission
from rtaa.spec.feasibility import FeasibilityBound, Progress
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Checkpoint, Mission
from rtaa.testing.missions import missions, samples, traces
from rtaa.testing.monitor import commands, monitor_inputs

pytestmark = pytest.mark.compile

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]

_pairs: dict[tuple[int, int], tuple[SuccessorSafeMonitor, SuccessorSafeMonitor]] = {}


def pair(mission: Mission, horizon: int) -> tuple[SuccessorSafeMonitor, SuccessorSafeMonitor]:
    """(compiled S_m, Python S_m) monitors of `mission` on CasADi's virtual machine,
    with nominal traffic, so that S_p rarely stops the check before S_m is read."""
    key = (id(mission), horizon)
    if key not in _pairs or _pairs[key][0].mission is not mission:
        options = {"horizon": horizon, "jit": False, "traffic": "nominal"}
        _pairs[key] = (
            SuccessorSafeMonitor(mission, **options),
            SuccessorSafeMonitor(mission, compiled_sm=False, **options),
        )
    return _pairs[key]


def same(fast: Decision, reference: Decision) -> None:
    assert fast.accepted == reference.accepted
    assert fast.violation == reference.violation or (
        # Margins may be NaN on both sides; compare the rest then.
        fast.violation is not None and reference.violation is not None
        and dataclasses.replace(fast.violation, margin=0.0)
        == dataclasses.replace(reference.violation, margin=0.0)
        and np.isnan(fast.violation.margin) and np.isnan(reference.violation.margin)
    )
    assert fast.nominal == reference.nominal and fast.replacement == reference.replacement


def row(sample: Sample) -> list[float]:
    return [float(getattr(sample, name)) for name in SAMPLE_FIELDS]


@st.composite
def varied_missions(draw: st.DrawFn) -> Mission:
    """Generated missions, some with instant lane changes or zero fuel constants (the
    bound's branches on constants), some with the most checkpoints compiled."""
    mission = draw(st.sampled_from(SHIPPED) | missions())
    car = mission.vehicle
    car = dataclasses.replace(
        car,
        lane_change_time=draw(st.sampled_from([car.lane_change_time, 0.0, 3.0])),
        fuel_idle=draw(st.sampled_from([car.fuel_idle, 0.0])),
        fuel_drag=draw(st.sampled_from([car.fuel_drag, 0.0])),
    )
    mission = dataclasses.replace(mission, vehicle=car)
    missing = MAX_COMPILED_CHECKPOINTS - len(mission.checkpoints)
    if missing > 0 and draw(st.booleans()):
        deadline = draw(st.sampled_from([None, 10.0, 30.0]))
        extra = tuple(
            Checkpoint(f"X{i}", i % mission.road.lanes, 100.0 + 60 * i, 150.0 + 60 * i, deadline)
            for i in range(missing)
        )
        mission = dataclasses.replace(mission, checkpoints=mission.checkpoints + extra)
    return mission


_ODD = [math.nan, math.inf, -math.inf, -1.0, 0.0, -0.0, 1e308, 5e-324]


def odd(draw: st.DrawFn, sample: Sample) -> Sample:
    """`sample`, in a third of the cases with some fields (not the lane) NaN,
    infinite, huge or tiny."""
    if draw(st.integers(0, 2)) > 0:
        return sample
    for name in SAMPLE_FIELDS:
        if name != "lane" and draw(st.integers(0, 9)) == 0:
            sample = dataclasses.replace(sample, **{name: draw(st.sampled_from(_ODD))})
    return sample


@requires("moved")
@given(data=st.data())
def test_compiled_automaton_steps_as_the_python_automaton(data):
    mission = data.draw(varied_missions())
    automaton = MissionAutomaton.from_mission(mission)
    step = automaton_function(automaton)
    state = automaton.initial()
    for sample in data.draw(traces(mission)):
        sample = odd(data.draw, sample)
        locations, registers = step(list(state.locations), list(state.registers), row(sample))
        moved = automaton.step(state, sample)
        if moved != state:
            ran("moved")
        state = moved
        assert np.asarray(locations).ravel().tolist() == list(state.locations)
        np.testing.assert_array_equal(np.asarray(registers).ravel(), state.registers)
    event(f"ends {'accepting' if automaton.is_accepting(state) else 'not accepting'}")


@requires("feasible", "infeasible")
@given(data=st.data())
def test_compiled_bound_is_feasible_exactly_where_the_python_bound_is(data):
    mission = data.draw(varied_missions())
    names = [c.name for c in mission.checkpoints]
    visited = data.draw(st.lists(st.booleans(), min_size=len(names), max_size=len(names)))
    sample: Sample = odd(data.draw, data.draw(samples(mission)))
    if data.draw(st.booleans()):
        # Early in the mission, where most missions are still feasible.
        start = Progress.at_start(mission)
        sample = dataclasses.replace(
            sample, position=start.position, lane=start.lane, y=start.y or 0.0,
            time=data.draw(st.floats(0.0, 5.0)), fuel=data.draw(st.floats(0.0, 0.01)),
        )
    if mission.budget.fuel is not None and data.draw(st.booleans()):
        # Near the fuel budget, where the fuel obligation decides.
        sample = dataclasses.replace(
            sample, fuel=data.draw(st.floats(0.5, 1.2)) * mission.budget.fuel
        )
    remaining = tuple(n for n, v in zip(names, visited, strict=True) if not v)
    progress = Progress(sample.position, sample.lane, sample.speed, sample.time, sample.fuel,
                        remaining, sample.y)
    expected = FeasibilityBound.from_mission(mission).is_feasible(progress)
    event(f"feasible: {expected}; {len(names)} checkpoints")
    ran("feasible" if expected else "infeasible")
    compiled = feasibility_function(mission)([float(v) for v in visited], row(sample))
    assert bool(float(compiled)) == expected


@requires("S_m")
@given(data=st.data())
def test_compiled_s_m_decides_as_the_python_automaton_and_bound(data):
    mission = data.draw(varied_missions())
    horizon = data.draw(st.integers(1, 6))
    inp: MonitorInput = data.draw(monitor_inputs(mission))
    u_nom: Command = data.draw(commands(mission))
    fast, reference = pair(mission, horizon)
    decision = fast.decide(inp, u_nom)
    same(decision, reference.decide(inp, u_nom))
    region = decision.violation.region if decision.violation else "accepted"
    event(f"{region}; compiled S_m {'built' if fast.mission_kernel else 'not built'}")
    ran(region)
    # Beyond the decision: the first k ∉ S_m over all H, with the prediction just made.
    state = fast.admissibility.state_of(inp)
    if fast.mission_kernel is None or state is None or decision.successors is None:
        return
    first_k, needs_python = fast.mission_kernel.evaluate(state, inp.time)
    if needs_python:
        event("two entry frames in a period: decided in Python")
        return
    violation = fast._mission_violation(fast.kernel, inp, state, horizon)
    assert first_k == (violation.step if violation else 0)


def test_missions_with_many_checkpoints_check_s_m_in_python():
    base = SHIPPED[0]
    extra = tuple(
        Checkpoint(f"X{i}", 0, 400.0 + 10 * i, 405.0 + 10 * i, None)
        for i in range(MAX_COMPILED_CHECKPOINTS + 1 - len(base.checkpoints))
    )
    mission = dataclasses.replace(base, checkpoints=base.checkpoints + extra)
    assert pair(mission, 3)[0].mission_kernel is None
    assert pair(base, 3)[0].mission_kernel is not None


def _drive(spec: str, schedule: str, seed: int) -> tuple[int, int]:
    """Drive a faulted episode guarded by the compiled monitor; at every decision the
    Python-S_m twin must decide alike. (decisions, rejections)."""
    mission = load_mission(SPECS / f"{spec}.mission")
    episode = Episode(
        mission, RunSettings(schedule=schedule, seed=seed, monitor="rtaa", traffic="nominal",
                             fallback="conservative")
    )
    shield = episode.env.env
    fast = shield.monitor
    assert isinstance(fast, SuccessorSafeMonitor) and fast.mission_kernel is not None
    reference = SuccessorSafeMonitor(mission, traffic="nominal", compiled_sm=False)
    counts = [0, 0]

    def both(inp: MonitorInput, u_nom: Command) -> Decision:
        decision = SuccessorSafeMonitor.decide(fast, inp, u_nom)
        same(decision, reference.decide(inp, u_nom))
        counts[0] += 1
        counts[1] += not decision.accepted
        return decision

    fast.decide = both  # type: ignore[method-assign]
    episode.run()
    return counts[0], counts[1]


@pytest.mark.sim
@pytest.mark.parametrize(
    ("spec", "schedule", "seed"),
    [("adjacent_early", "checkpoint_persistent", 1), ("staggered_mid", "restricted_persistent", 0)],
)
def test_compiled_s_m_decides_as_python_at_every_decision_of_a_faulted_drive(spec, schedule, seed):
    decisions, rejections = _drive(spec, schedule, seed)
    assert decisions > 10
    assert rejections > 0  # the faults are seen, so S_m violations were compared too


def test_a_period_entering_two_regions_at_different_frames_is_decided_in_python():
    # B starts 10 m past A: at 20 m/s the ego enters A and B at different frames
    # of the first period, which the kernel does not step through; Python does.
    base = load_mission(SPECS / "adjacent_early.mission")
    a, b = base.checkpoints
    mission = dataclasses.replace(base, checkpoints=(
        dataclasses.replace(a, lane=0, start=200.0, end=204.0),
        dataclasses.replace(b, lane=0, start=210.0, end=212.0),
    ))
    fast, reference = pair(mission, 2)
    assert fast.mission_kernel is not None
    inp = MonitorInput(
        time=9.0, fuel=0.02, x=195.0, y=0.0, heading=0.0, speed=20.0, lane=0, target_lane=0,
        target_speed=20.0, others=OtherVehicles.from_rows([]), visited=frozenset(),
        goal_reached=False, mission_state=fast.admissibility.automaton.initial(),
    )
    decision = fast.decide(inp, Command(0, 20.0))
    assert fast.mission_kernel.evaluate(inp.mission_state, inp.time)[1]  # needs Python
    same(decision, reference.decide(inp, Command(0, 20.0)))
    # B, shorter than a period's travel, is visited between two successors.
    assert decision.accepted


@pytest.mark.parametrize(("time", "feasible"), [(33.0, True), (33.5, False)])
def test_compiled_bound_counts_the_lane_changes_a_checkpoint_still_needs(time, feasible):
    # B (lane 1, from 380 m, by 34 s) is 1 m ahead but two lanes away: the lane
    # changes, not the distance, decide whether its deadline can still be met.
    mission = load_mission(SPECS / "adjacent_early.mission")
    sample = Sample(time, 379.0, 3, 12.0, 20.0, fuel=0.05)
    progress = Progress(379.0, 3, 20.0, time, 0.05, ("B",), 12.0)
    assert FeasibilityBound.from_mission(mission).is_feasible(progress) is feasible
    assert bool(float(feasibility_function(mission)([1.0, 0.0], row(sample)))) is feasible


def _start_input(mission: Mission, state: MissionState, **changes: object) -> MonitorInput:
    inp = MonitorInput(
        time=9.0, fuel=0.02, x=150.0, y=0.0, heading=0.0, speed=20.0, lane=0, target_lane=0,
        target_speed=20.0, others=OtherVehicles.from_rows([]), visited=frozenset(),
        goal_reached=False, mission_state=state,
    )
    return dataclasses.replace(inp, **changes)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("locations", "registers"),
    [((7,), (0.0,)), ((1.5,), (0.0,)), ((-1,), (0.0,)), ((True,), (0.0,)), ((0,), (math.nan,))],
    ids=["beyond", "fractional", "negative", "bool", "nan register"],
)
def test_a_malformed_mission_state_is_rejected_by_both_paths(locations, registers):
    mission = SHIPPED[0]
    fast, reference = pair(mission, 4)
    good = fast.admissibility.automaton.initial()
    state = MissionState(
        locations + good.locations[1:], registers + good.registers[1:]
    )
    inp = _start_input(mission, state)
    for monitor in (fast, reference):
        decision = monitor.decide(inp, Command(0, 20.0))
        assert not decision.accepted
        assert decision.violation is not None and decision.violation.region == "input"


def test_a_nan_fuel_budget_is_infeasible_in_both_paths():
    base = SHIPPED[0]
    mission = dataclasses.replace(base, budget=dataclasses.replace(base.budget, fuel=math.nan))
    fast, reference = pair(mission, 2)
    inp = _start_input(mission, fast.admissibility.automaton.initial())
    same(fast.decide(inp, Command(0, 20.0)), reference.decide(inp, Command(0, 20.0)))
    assert not fast.decide(inp, Command(0, 20.0)).accepted


@pytest.mark.parametrize(
    ("obligation", "checkpoints"),
    [("budget.time", True), ("checkpoint B", True), ("budget.fuel", True), ("budget.fuel", False)],
)
def test_compiled_bound_agrees_with_python_at_the_exact_tie_and_one_ulp_either_side(
    obligation, checkpoints
):
    # The state whose need equals what is available, found by the Python bound;
    # a different rounding in the compiled twin would flip one of the three.
    mission = SHIPPED[0]  # adjacent_early: A 200–260 m, B by 34 s, 55 s, 0.11 L
    if not checkpoints:
        mission = dataclasses.replace(mission, checkpoints=(), order=())
    remaining = ("A", "B") if checkpoints else ()
    bound, feasible = FeasibilityBound.from_mission(mission), feasibility_function(mission)
    checked = 0
    farthest = 250.0 if checkpoints else 800.0  # A still ahead or under way
    grid = itertools.product(np.linspace(0.0, farthest, 201), (12.0, 25.0, 31.0), (0.0, 3.7, 11.1))
    for x, speed, time in grid:
        progress = Progress(float(x), 1, speed, time, 0.0, remaining, 4.0)
        need = next(o for o in bound.obligations(progress) if o.subject == obligation)
        if obligation == "budget.fuel":
            field, value = "fuel", need.available - need.needed
        else:
            field, value = "time", time + need.available - need.needed
        for near in (value, math.nextafter(value, math.inf), math.nextafter(value, -math.inf)):
            tied = dataclasses.replace(progress, **{field: near})
            sample = Sample(tied.time, tied.position, 1, 4.0, speed, fuel=tied.fuel)
            visited = [0.0] * len(remaining)
            compiled = bool(float(feasible(visited, row(sample))))
            assert compiled == bound.is_feasible(tied), (tied, obligation)
            checked += 1
    assert checked == 201 * 3 * 3 * 3
