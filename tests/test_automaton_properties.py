"""The mission automaton agrees with the reference evaluator on generated
missions and traces, its violations are irrevocable, and the generated traces
reach the cases that matter."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import pytest
from branches import ran, requires
from hypothesis import event, given, settings
from hypothesis import strategies as st
from shared import SPEC_FILES

from rtaa.spec.automaton import MissionAutomaton, MissionState
from rtaa.spec.compile import load_mission
from rtaa.spec.dot import to_dot
from rtaa.spec.formula import AlwaysP, Sample
from rtaa.spec.mission import Mission, RuleSpec
from rtaa.spec.reference import evaluate
from rtaa.testing import formulas, missions, samples, traces


@st.composite
def missions_and_traces(draw: st.DrawFn) -> tuple[Mission, list[Sample]]:
    mission = draw(missions())
    return mission, draw(traces(mission))


def component_verdicts(automaton: MissionAutomaton, state: MissionState) -> dict[str, bool]:
    """Per component: is it in an accepting location?"""
    return {
        a.name: a.locations[location].accepting
        for a, location in zip(automaton.components, state.locations, strict=True)
    }


def _events(mission: Mission, trace: list[Sample], results: dict[str, bool]) -> None:
    for name, ok in results.items():
        event(f"{name.split()[0]} {'holds' if ok else 'fails'}")
    event(f"mission {'succeeds' if all(results.values()) else 'fails'}")
    event(f"trace length {min(len(trace), 10) // 5 * 5}+")


@requires("mission succeeds", "mission fails")
@given(missions_and_traces())
def test_automaton_verdict_equals_reference_per_element_and_overall(
    case: tuple[Mission, list[Sample]],
) -> None:
    mission, trace = case
    automaton = MissionAutomaton.from_mission(mission)
    state = automaton.initial()
    for sample in trace:
        state = automaton.step(state, sample)
    verdict = evaluate(mission, trace)
    _events(mission, trace, verdict.results)
    ran("mission succeeds" if verdict.success else "mission fails")
    assert component_verdicts(automaton, state) == verdict.results
    assert automaton.is_accepting(state) == verdict.success


@requires("rejected")
@given(missions_and_traces())
def test_rejecting_components_stay_rejecting_and_fail_every_extension(
    case: tuple[Mission, list[Sample]],
) -> None:
    mission, trace = case
    automaton = MissionAutomaton.from_mission(mission)
    full = evaluate(mission, trace).results
    state = automaton.initial()
    rejected: set[str] = set()
    for sample in trace:
        state = automaton.step(state, sample)
        now = set(automaton.violations(state))
        assert rejected <= now
        rejected = now
        if now:
            ran("rejected")
        assert automaton.is_rejecting(state) == bool(now)
    # The trace extends each of its prefixes: whatever a prefix rejected, the
    # whole trace fails too.
    assert all(not full[name] for name in rejected)


@requires("holds", "fails")
@given(st.data())
def test_compiled_guards_evaluate_like_the_formulas(data: st.DataObject) -> None:
    mission = data.draw(missions())
    formula = data.draw(formulas(mission))
    sample = data.draw(samples(mission))
    guarded = Mission(
        mission.name,
        mission.road,
        mission.start,
        mission.goal,
        rules=(RuleSpec("p", AlwaysP(formula)),),
    )
    automaton = MissionAutomaton.from_mission(guarded)
    state = automaton.step(automaton.initial(), sample)
    ran("holds" if formula.holds(sample) else "fails")
    assert ("rule p" in automaton.violations(state)) == (not formula.holds(sample))


@requires("moved")
@given(missions_and_traces())
def test_step_is_pure(case: tuple[Mission, list[Sample]]) -> None:
    mission, trace = case
    automaton = MissionAutomaton.from_mission(mission)
    other = MissionAutomaton.from_mission(mission)
    state = automaton.initial()
    for sample in trace:
        before = state
        state = automaton.step(before, sample)
        if state != before:
            ran("moved")
        assert automaton.step(before, sample) == state == other.step(before, sample)
    assert automaton.initial() == other.initial()


def test_generated_traces_visit_miss_enter_and_cross_deadlines() -> None:
    counts: Counter[str] = Counter()

    @settings(max_examples=200, derandomize=True, database=None)
    @given(missions_and_traces())
    def count(case: tuple[Mission, list[Sample]]) -> None:
        mission, trace = case
        results = evaluate(mission, trace).results
        for name, ok in results.items():
            counts[f"{name.split()[0]} {ok}"] += 1
        counts[f"success {all(results.values())}"] += 1
        automaton = MissionAutomaton.from_mission(mission)
        state = automaton.initial()
        for sample in trace:
            state = automaton.step(state, sample)
        counts["checkpoint missed"] += len(automaton.missed(state))
        deadlines = [c.deadline for c in mission.checkpoints if c.deadline is not None]
        counts["deadline crossed"] += any(s.time > d for s in trace for d in deadlines)
        counts["wanders back"] += any(
            later.position < earlier.position for earlier, later in itertools.pairwise(trace)
        )

    count()
    # Each interesting case in at least 5 % of 200 examples.
    for case in [
        "checkpoint True",
        "checkpoint False",
        "checkpoint missed",
        "deadline crossed",
        "order True",
        "order False",
        "restricted True",
        "restricted False",
        "goal True",
        "goal False",
        "budget.time False",
        "budget.fuel False",
        "rule True",
        "rule False",
        "success True",
        "wanders back",
    ]:
        assert counts[case] >= 10, (case, sorted(counts.items()))


SHIPPED = SPEC_FILES


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_spec_automaton_agrees_with_reference(path: Path) -> None:
    mission = load_mission(path)
    automaton = MissionAutomaton.from_mission(mission)
    assert to_dot(automaton, mission.name).startswith(f'digraph "{mission.name}" {{')

    @given(traces(mission))
    def agrees(trace: list[Sample]) -> None:
        state = automaton.initial()
        for sample in trace:
            state = automaton.step(state, sample)
        verdict = evaluate(mission, trace)
        assert component_verdicts(automaton, state) == verdict.results

    agrees()
