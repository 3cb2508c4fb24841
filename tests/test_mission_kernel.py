"""The compiled S_m (`rtaa.monitor.mission_kernel`) decides as the Python automaton and bound do.

The successor-safe monitor with ``compiled_sm=False`` steps `MissionAutomaton`
and evaluates `FeasibilityBound` at every successor in Python: the reference.
Both monitors see the same input and the same compiled prediction, so every
decision must agree to the violation (predicate, region, k); on generated
missions and states, and at every decision of real faulted drives in highway-env.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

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
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import load_mission
from rtaa.spec.feasibility import FeasibilityBound, Progress
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Checkpoint, Mission
from rtaa.testing.missions import missions, samples, traces
from rtaa.testing.monitor import commands, monitor_inputs

SPECS = Path(__file__).resolve().parents[1] / "specs"
SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]

_pairs: dict[tuple[int, int], tuple[SuccessorSafeMonitor, SuccessorSafeMonitor]] = {}


def pair(mission: Mission, horizon: int) -> tuple[SuccessorSafeMonitor, SuccessorSafeMonitor]:
    """(compiled S_m, Python S_m) monitors of `mission` on CasADi's virtual machine."""
    key = (id(mission), horizon)
    if key not in _pairs or _pairs[key][0].mission is not mission:
        _pairs[key] = (
            SuccessorSafeMonitor(mission, horizon=horizon, jit=False),
            SuccessorSafeMonitor(mission, horizon=horizon, jit=False, compiled_sm=False),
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
    assert fast.command == reference.command


def row(sample: Sample) -> list[float]:
    return [float(getattr(sample, name)) for name in SAMPLE_FIELDS]


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_compiled_automaton_steps_as_the_python_automaton(data):
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    automaton = MissionAutomaton.from_mission(mission)
    step = automaton_function(automaton)
    state = automaton.initial()
    for sample in data.draw(traces(mission)):
        locations, registers = step(list(state.locations), list(state.registers), row(sample))
        state = automaton.step(state, sample)
        assert np.asarray(locations).ravel().tolist() == list(state.locations)
        assert np.asarray(registers).ravel().tolist() == list(state.registers)
    event(f"ends {'accepting' if automaton.is_accepting(state) else 'not accepting'}")


@settings(max_examples=400, deadline=None)
@given(data=st.data())
def test_compiled_bound_is_feasible_exactly_where_the_python_bound_is(data):
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    names = [c.name for c in mission.checkpoints]
    visited = data.draw(st.lists(st.booleans(), min_size=len(names), max_size=len(names)))
    sample: Sample = data.draw(samples(mission))
    if mission.budget.fuel is not None and data.draw(st.booleans()):
        # Near the fuel budget, where the fuel obligation decides.
        sample = dataclasses.replace(
            sample, fuel=data.draw(st.floats(0.5, 1.2)) * mission.budget.fuel
        )
    remaining = tuple(n for n, v in zip(names, visited, strict=True) if not v)
    progress = Progress(sample.position, sample.lane, sample.speed, sample.time, sample.fuel,
                        remaining, sample.y)
    expected = FeasibilityBound.from_mission(mission).is_feasible(progress)
    event(f"feasible: {expected}")
    compiled = feasibility_function(mission)([float(v) for v in visited], row(sample))
    assert bool(float(compiled)) == expected


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_compiled_s_m_decides_as_the_python_automaton_and_bound(data):
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    horizon = data.draw(st.integers(1, 6))
    inp: MonitorInput = data.draw(monitor_inputs(mission))
    u_nom: Command = data.draw(commands(mission))
    fast, reference = pair(mission, horizon)
    decision = fast.decide(inp, u_nom)
    same(decision, reference.decide(inp, u_nom))
    region = decision.violation.region if decision.violation else "accepted"
    event(f"{region}; compiled S_m {'built' if fast.mission_kernel else 'not built'}")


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
        mission, RunSettings(schedule=schedule, seed=seed, monitor="rtaa", traffic="nominal")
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
