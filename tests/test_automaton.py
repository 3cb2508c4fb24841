"""The mission automaton, component by component, on hand-built traces; and its DOT."""

from __future__ import annotations

import re

import pytest
from hand_traces import AT_A, AT_B, R1, ROAD, A, B, at, mission

from rtaa.spec.automaton import MissionAutomaton, MissionState, run
from rtaa.spec.dot import describe, to_dot
from rtaa.spec.formula import (
    AlwaysP,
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
    WheneverP,
)
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    RuleSpec,
    StartState,
)


def example() -> Mission:
    """The example of docs/mission-language.md (adjacent_early), built by hand."""
    return Mission(
        "adjacent_early",
        ROAD,
        StartState(lane=1, position=0.0, speed=25.0),
        Goal(start=1200.0),
        checkpoints=(A, B),
        restricted=(R1,),
        order=("A", "B"),
        budget=Budget(time=70.0, fuel=2.5),
        rules=(
            RuleSpec("no_speeding", AlwaysP(Cmp("speed", "<=", 33.0))),
            RuleSpec("early_A", EventuallyP(AT_A, within=25.0)),
            RuleSpec("settle", WheneverP(AT_B, Cmp("lane", "==", 1.0), within=10.0)),
        ),
    )


def final(m: Mission, trace: list[Sample]) -> tuple[MissionAutomaton, MissionState]:
    automaton = MissionAutomaton.from_mission(m)
    return automaton, run(m, trace)


def rule(pattern: PatternSpec) -> Mission:
    return mission(rules=(RuleSpec("r", pattern),), goal=Goal(start=0.0))


def rule_verdict(pattern: PatternSpec, trace: list[Sample]) -> tuple[bool, bool]:
    """(accepting, rejecting) of the rule's component at the end of `trace`."""
    automaton, state = final(rule(pattern), trace)
    return automaton.is_accepting(state), "rule r" in automaton.violations(state)


# --- checkpoints ----------------------------------------------------------------


def test_checkpoint_is_visited_when_in_its_lane_inside_its_range() -> None:
    automaton, state = final(mission(checkpoints=(A,)), [at(0, 200, 0), at(5, 330, 0)])
    assert automaton.visited(state) == {"A"}
    assert not automaton.is_rejecting(state)


def test_checkpoint_is_missed_when_its_range_is_passed_in_another_lane() -> None:
    automaton, state = final(mission(checkpoints=(A,)), [at(5, 330, 1), at(8, 361, 0)])
    assert automaton.missed(state) == {"A"}
    assert automaton.violations(state) == ("checkpoint A",)


def test_checkpoint_is_missed_when_reached_after_its_deadline() -> None:
    automaton, state = final(mission(checkpoints=(B,)), [at(20, 400, 1), at(31, 520, 1)])
    assert automaton.violations(state) == ("checkpoint B",)


def test_checkpoint_visit_exactly_at_its_deadline_and_range_end_counts() -> None:
    automaton, state = final(mission(checkpoints=(B,)), [at(30, 560, 1)])
    assert automaton.visited(state) == {"B"}


def test_checkpoint_not_yet_reached_is_neither_visited_nor_rejecting() -> None:
    automaton, state = final(mission(checkpoints=(A,)), [at(0, 100, 0)])
    assert not automaton.visited(state) and not automaton.is_rejecting(state)
    assert not automaton.is_accepting(state)


def test_missed_checkpoint_stays_missed_after_driving_back_into_it() -> None:
    trace = [at(5, 370, 0), at(6, 330, 0)]
    automaton, state = final(mission(checkpoints=(A,)), trace)
    assert automaton.missed(state) == {"A"} and not automaton.visited(state)


# --- order ------------------------------------------------------------------------


def test_order_is_done_when_checkpoints_are_visited_in_order() -> None:
    m = mission(checkpoints=(A, B), order=("A", "B"), goal=Goal(0.0))
    automaton, state = final(m, [at(10, 330, 0), at(20, 530, 1)])
    assert automaton.is_accepting(state)
    assert automaton.awaited(state) is None


def test_order_awaits_the_next_checkpoint_after_each_visit() -> None:
    m = mission(checkpoints=(A, B), order=("A", "B"))
    automaton = MissionAutomaton.from_mission(m)
    state = automaton.step(automaton.initial(), at(10, 330, 0))
    assert automaton.awaited(automaton.initial()) == "A"
    assert automaton.awaited(state) == "B"


def test_order_is_violated_when_the_later_checkpoint_is_visited_first() -> None:
    early = Checkpoint("E", lane=1, start=100.0, end=150.0)
    m = mission(checkpoints=(A, early), order=("A", "E"))
    automaton, state = final(m, [at(5, 120, 1), at(15, 330, 0), at(20, 400, 0)])
    assert automaton.visited(state) == {"A", "E"}
    assert automaton.violations(state) == ("order",)


def test_order_counts_one_step_for_one_checkpoint_only() -> None:
    both = Checkpoint("C", lane=0, start=300.0, end=360.0)
    m = mission(checkpoints=(A, both), order=("A", "C"), goal=Goal(0.0))
    automaton, state = final(m, [at(10, 330, 0)])
    assert automaton.awaited(state) == "C" and not automaton.is_accepting(state)
    state = automaton.step(state, at(11, 340, 0))
    assert automaton.is_accepting(state)


def test_order_is_violated_when_the_awaited_checkpoint_deadline_passes() -> None:
    m = mission(checkpoints=(A, B), order=("B", "A"))
    automaton, state = final(m, [at(31, 250, 1)])
    assert set(automaton.violations(state)) == {"checkpoint B", "order"}


# --- restricted regions ----------------------------------------------------------


def test_restricted_region_is_entered_when_the_footprint_grazes_its_lanes() -> None:
    # Lane 1's centre is y = 4, R1's band starts at y = 6; the 2 m wide footprint
    # reaches 6.01 with dy = 1.01.
    automaton, state = final(mission(restricted=(R1,)), [at(10, 700, 1, dy=1.01)])
    assert automaton.violations(state) == ("restricted R1",)


def test_restricted_region_is_kept_when_the_footprint_only_touches_its_edge() -> None:
    automaton, state = final(mission(restricted=(R1,)), [at(10, 700, 1, dy=1.0)])
    assert automaton.violations(state) == ()


def test_restricted_lanes_are_free_outside_the_region_range() -> None:
    trace = [at(10, 599, 2), at(20, 801, 3)]
    automaton, state = final(mission(restricted=(R1,)), trace)
    assert automaton.violations(state) == ()


# --- goal and budget -------------------------------------------------------------


def test_goal_is_reached_on_any_lane_once_position_enters_it() -> None:
    automaton, state = final(mission(goal=Goal(1200.0)), [at(40, 1199, 3), at(41, 1200, 3)])
    assert automaton.goal_reached(state) and automaton.is_accepting(state)


def test_goal_with_lanes_is_not_reached_from_other_lanes() -> None:
    m = mission(goal=Goal(1200.0, 1300.0, lanes=(0, 1)))
    automaton, state = final(m, [at(40, 1250, 2), at(41, 1301, 1)])
    assert not automaton.goal_reached(state) and not automaton.is_accepting(state)


def test_budget_time_is_exceeded_after_its_limit_but_not_at_it() -> None:
    m = mission(budget=Budget(time=70.0), goal=Goal(0.0))
    automaton, state = final(m, [at(70, 10, 1)])
    assert automaton.is_accepting(state)
    assert automaton.violations(automaton.step(state, at(70.5, 20, 1))) == ("budget.time",)


def test_budget_fuel_is_exceeded_once_fuel_used_passes_its_limit() -> None:
    m = mission(budget=Budget(fuel=2.5), goal=Goal(0.0))
    automaton, state = final(m, [at(10, 10, 1, fuel=2.5), at(20, 20, 1, fuel=2.51)])
    assert automaton.violations(state) == ("budget.fuel",)


# --- rules --------------------------------------------------------------------------

FAST = Cmp("speed", ">", 30.0)


def test_always_holds_when_its_formula_holds_at_every_step() -> None:
    trace = [at(0, 0, 1), at(1, 20, 1, speed=30.0)]
    assert rule_verdict(AlwaysP(Neg(FAST)), trace) == (True, False)


def test_never_is_violated_at_the_first_step_its_formula_holds() -> None:
    trace = [at(0, 0, 1), at(1, 20, 1, speed=31.0), at(2, 40, 1)]
    assert rule_verdict(AlwaysP(Neg(FAST)), trace) == (False, True)


def test_eventually_holds_once_its_formula_held_and_not_before() -> None:
    assert rule_verdict(EventuallyP(FAST), [at(0, 0, 1)]) == (False, False)
    assert rule_verdict(EventuallyP(FAST), [at(0, 0, 1), at(1, 9, 1, speed=31)]) == (True, False)


def test_eventually_within_is_violated_once_time_passes_the_bound_without_it() -> None:
    pattern = EventuallyP(AT_A, within=25.0)
    assert rule_verdict(pattern, [at(25, 330, 0)]) == (True, False)
    assert rule_verdict(pattern, [at(20, 290, 0)]) == (False, False)
    assert rule_verdict(pattern, [at(20, 290, 0), at(26, 330, 0)]) == (False, True)


def test_before_holds_when_the_first_formula_comes_first_or_together() -> None:
    pattern = BeforeP(AT_A, AT_B)
    assert rule_verdict(pattern, [at(10, 330, 0), at(20, 530, 1)]) == (True, False)
    together = BeforeP(AT_A, Cmp("lane", "==", 0.0))
    assert rule_verdict(together, [at(10, 330, 0)]) == (True, False)


def test_before_holds_vacuously_when_neither_formula_held() -> None:
    assert rule_verdict(BeforeP(AT_A, AT_B), [at(10, 100, 1)]) == (True, False)


def test_before_is_violated_when_the_second_formula_comes_first() -> None:
    assert rule_verdict(BeforeP(AT_A, AT_B), [at(20, 530, 1), at(30, 330, 0)]) == (False, True)


SETTLE = WheneverP(AT_B, Cmp("lane", "==", 2.0), within=10.0)


def test_whenever_is_discharged_by_a_response_within_the_bound() -> None:
    trace = [at(20, 530, 1), at(25, 540, 1), at(30, 560, 2)]
    assert rule_verdict(SETTLE, trace) == (True, False)


def test_whenever_is_discharged_by_a_response_at_the_trigger_step() -> None:
    pattern = WheneverP(AT_B, Cmp("speed", "<", 25.0), within=0.0)
    assert rule_verdict(pattern, [at(20, 530, 1)]) == (True, False)


def test_whenever_is_violated_once_the_earliest_trigger_deadline_passes() -> None:
    # The second trigger (t = 25) would allow a response up to t = 35, but the
    # first (t = 20) expired at t = 30.
    trace = [at(20, 530, 1), at(25, 540, 1), at(30.5, 570, 2)]
    assert rule_verdict(SETTLE, trace) == (False, True)


def test_whenever_with_a_pending_trigger_at_the_end_is_not_accepted() -> None:
    assert rule_verdict(SETTLE, [at(20, 530, 1), at(25, 600, 1)]) == (False, False)


def test_whenever_rearms_after_a_discharge() -> None:
    trace = [at(20, 530, 1), at(21, 560, 2), at(40, 550, 1), at(51, 590, 2)]
    assert rule_verdict(SETTLE, trace) == (False, True)


def test_whenever_with_a_negative_bound_is_refused() -> None:
    with pytest.raises(ValueError, match="within"):
        MissionAutomaton.from_mission(rule(WheneverP(AT_B, AT_A, within=-1.0)))


# --- the product --------------------------------------------------------------------

TOUR = [
    at(0, 0, 1),
    at(12, 330, 0),
    at(20, 530, 1),
    at(30, 760, 1, dy=0.9),
    at(48, 1200, 1, fuel=1.2),
]


def test_example_mission_succeeds_on_a_tour_through_A_and_B() -> None:
    automaton, state = final(example(), TOUR)
    assert automaton.is_accepting(state)
    assert automaton.visited(state) == {"A", "B"} and automaton.goal_reached(state)


def test_example_mission_reports_every_violated_element_by_name() -> None:
    trace = [at(0, 0, 1), at(26, 530, 1), at(40, 700, 2, speed=34.0), at(71, 900, 2)]
    automaton, state = final(example(), trace)
    assert automaton.violations(state) == (
        "checkpoint A",
        "order",
        "restricted R1",
        "budget.time",
        "rule no_speeding",
        "rule early_A",
    )


def test_step_returns_the_same_state_when_no_component_moves() -> None:
    automaton = MissionAutomaton.from_mission(example())
    state = automaton.initial()
    assert automaton.step(state, at(1, 20, 1)) is state


def test_states_are_values_equal_for_equal_histories() -> None:
    automaton = MissionAutomaton.from_mission(example())
    first = run(example(), TOUR[:3])
    again = run(example(), TOUR[:3])
    assert first == again and hash(first) == hash(again)
    assert first != automaton.initial()
    assert len({first, again, automaton.initial()}) == 2


def test_size_counts_component_locations_and_edges() -> None:
    size = MissionAutomaton.from_mission(example()).size
    # A 3, B 3, order 4, R1 2, goal 2, budget 2 + 2, always 2, eventually-within 3, whenever 3
    assert size.locations_sum == 26
    assert size.locations_product == 3 * 3 * 4 * 2 * 2 * 2 * 2 * 2 * 3 * 3
    assert size.transitions == 18


def test_components_are_named_as_violations_name_them() -> None:
    names = [a.name for a in MissionAutomaton.from_mission(example()).components]
    assert names == [
        "checkpoint A",
        "checkpoint B",
        "order",
        "restricted R1",
        "goal",
        "budget.time",
        "budget.fuel",
        "rule no_speeding",
        "rule early_A",
        "rule settle",
    ]


# --- DOT ------------------------------------------------------------------------------


def test_describe_writes_formulas_in_the_mission_language() -> None:
    assert describe(Conj((AT_B, Cmp("time", "<=", 30.0)))) == "at B and time <= 30 s"
    assert describe(Cmp("lane", "==", 1.0)) == "lane == 1"
    assert describe(Cmp("fuel", ">", 2.5)) == "fuel > 2.5 L"
    assert describe(Cmp("speed", "<=", 33.0)) == "speed <= 33 m/s"
    assert describe(Overlaps("R1", 6.0, 14.0, 600.0, 800.0, 1.0)) == "in R1"
    assert describe(Const(False)) == "false"


def test_describe_parenthesises_only_where_precedence_needs_it() -> None:
    p, q, r = AT_A, AT_B, Cmp("gap", "<", 5.0)
    assert describe(Disj((Conj((p, q)), r))) == "at A and at B or gap < 5 m"
    assert describe(Conj((Disj((p, q)), r))) == "(at A or at B) and gap < 5 m"
    assert describe(Neg(Conj((p, q)))) == "not (at A and at B)"
    assert describe(Neg(Neg(p))) == "not not at A"


def test_dot_draws_one_cluster_per_component_with_marked_locations() -> None:
    automaton = MissionAutomaton.from_mission(example())
    dot = to_dot(automaton, "adjacent_early")
    assert dot.startswith('digraph "adjacent_early" {')
    clusters = re.findall(r'subgraph cluster_\d+ \{\n    label="([^"]+)"', dot)
    assert clusters == [a.name for a in automaton.components]
    accepting = sum(loc.accepting for a in automaton.components for loc in a.locations)
    rejecting = sum(loc.rejecting for a in automaton.components for loc in a.locations)
    assert dot.count("shape=doublecircle") == accepting
    assert dot.count('fillcolor="#f4cccc"') == rejecting


def test_dot_labels_edges_with_guards_clocks_and_register_updates() -> None:
    dot = to_dot(MissionAutomaton.from_mission(example()))
    assert '[label="at B and time <= 30 s"]' in dot
    assert '[label="position > 560 m or time > 30 s"]' in dot
    assert '[label="at B and not lane == 1 / r := time"]' in dot
    assert '[label="time - r > 10 s"]' in dot
    assert '[label="time - r <= 10 s and lane == 1 / r := 0"]' in dot


def test_dot_is_well_formed() -> None:
    automaton = MissionAutomaton.from_mission(example())
    dot = to_dot(automaton, 'quote " and \\ backslash')
    assert dot.count("{") == dot.count("}")
    declared = set(re.findall(r"^\s+(c\d+_\w+) \[", dot, re.MULTILINE))
    for source, target in re.findall(r"(c\d+_\w+) -> (c\d+_\w+)", dot):
        assert source in declared and target in declared
    assert dot.count("->") == automaton.size.transitions + len(automaton.components)
    assert 'digraph "quote \\" and \\\\ backslash"' in dot
