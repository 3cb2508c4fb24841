"""The reference evaluator pins the meaning of every element on hand-built traces."""

from __future__ import annotations

from hand_traces import AT_A, AT_B, R1, ROAD, A, B, at, mission

from rtaa.spec.formula import (
    AlwaysP,
    BeforeP,
    Cmp,
    EventuallyP,
    Neg,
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
    VehicleParams,
)
from rtaa.spec.reference import evaluate

EARLY = Checkpoint("E", lane=1, start=100.0, end=150.0)


def judged(m: Mission, trace: list[Sample], element: str) -> bool:
    return evaluate(m, trace).results[element]


def rule_holds(pattern: PatternSpec, trace: list[Sample]) -> bool:
    return judged(mission(rules=(RuleSpec("r", pattern),)), trace, "rule r")


def test_verdict_names_every_element_and_succeeds_only_if_all_hold() -> None:
    m = mission(
        checkpoints=(A, B),
        order=("A", "B"),
        restricted=(R1,),
        goal=Goal(1200.0),
        budget=Budget(time=70.0, fuel=2.5),
        rules=(RuleSpec("slow", AlwaysP(Cmp("speed", "<=", 33.0))),),
    )
    tour = [at(0, 0, 1), at(12, 330, 0), at(20, 530, 1), at(48, 1200, 1, fuel=1.2)]
    verdict = evaluate(m, tour)
    assert list(verdict.results) == [
        "checkpoint A",
        "checkpoint B",
        "order",
        "restricted R1",
        "goal",
        "budget.time",
        "budget.fuel",
        "rule slow",
    ]
    assert verdict.success and verdict.failures == ()
    speeding = evaluate(m, [*tour[:3], at(30, 700, 1, speed=34.0), tour[3]])
    assert not speeding.success and speeding.failures == ("rule slow",)


def test_empty_trace_fails_every_obligation_and_keeps_every_prohibition() -> None:
    m = mission(checkpoints=(A,), restricted=(R1,), budget=Budget(time=1.0))
    assert evaluate(m, []).results == {
        "checkpoint A": False,
        "restricted R1": True,
        "goal": False,
        "budget.time": True,
    }


def test_checkpoint_counts_a_visit_in_lane_and_range_by_the_deadline() -> None:
    assert judged(mission(checkpoints=(A,)), [at(0, 200, 0), at(5, 330, 0)], "checkpoint A")
    assert judged(mission(checkpoints=(B,)), [at(30, 560, 1)], "checkpoint B")
    assert not judged(mission(checkpoints=(A,)), [at(5, 330, 1), at(8, 361, 0)], "checkpoint A")
    assert not judged(mission(checkpoints=(B,)), [at(31, 520, 1)], "checkpoint B")


def test_checkpoint_passed_once_is_missed_even_if_visited_later() -> None:
    assert not judged(mission(checkpoints=(A,)), [at(5, 370, 0), at(6, 330, 0)], "checkpoint A")


def test_order_requires_visits_in_order_without_passing_the_awaited_one() -> None:
    m = mission(checkpoints=(A, EARLY), order=("E", "A"))
    assert judged(m, [at(5, 120, 1), at(15, 330, 0)], "order")
    backwards = mission(checkpoints=(A, EARLY), order=("A", "E"))
    assert not judged(backwards, [at(5, 120, 1), at(15, 330, 0), at(20, 400, 0)], "order")


def test_order_needs_distinct_steps_for_distinct_checkpoints() -> None:
    twin = Checkpoint("C", lane=0, start=300.0, end=360.0)
    m = mission(checkpoints=(A, twin), order=("A", "C"))
    assert not judged(m, [at(10, 330, 0)], "order")
    assert judged(m, [at(10, 330, 0), at(11, 340, 0)], "order")


def test_order_fails_when_the_awaited_checkpoint_deadline_passes() -> None:
    m = mission(checkpoints=(A, B), order=("B", "A"))
    assert not judged(m, [at(31, 250, 1), at(32, 330, 0)], "order")


def test_restricted_region_is_entered_when_the_footprint_overlaps_its_band() -> None:
    m = mission(restricted=(R1,))
    assert not judged(m, [at(10, 700, 1, dy=1.01)], "restricted R1")
    assert judged(m, [at(10, 700, 1, dy=1.0)], "restricted R1")
    assert judged(m, [at(10, 599, 2), at(20, 801, 3)], "restricted R1")


def test_restricted_band_follows_the_vehicle_width() -> None:
    narrow = Mission(
        "m",
        ROAD,
        StartState(1, 0.0, 20.0),
        Goal(1400.0),
        restricted=(R1,),
        vehicle=VehicleParams(width=1.0),
    )
    assert judged(narrow, [at(10, 700, 1, dy=1.4)], "restricted R1")
    assert not judged(narrow, [at(10, 700, 1, dy=1.6)], "restricted R1")


def test_goal_is_reached_inside_its_range_and_lanes() -> None:
    assert judged(mission(goal=Goal(1200.0)), [at(40, 1200, 3)], "goal")
    ranged = mission(goal=Goal(1200.0, 1300.0, lanes=(0, 1)))
    assert not judged(ranged, [at(40, 1250, 2), at(41, 1301, 1)], "goal")
    assert judged(ranged, [at(40, 1250, 1)], "goal")


def test_budget_fails_only_beyond_its_limits() -> None:
    m = mission(budget=Budget(time=70.0, fuel=2.5))
    within = evaluate(m, [at(70, 10, 1, fuel=2.5)]).results
    assert within["budget.time"] and within["budget.fuel"]
    beyond = evaluate(m, [at(70.5, 10, 1, fuel=2.51)]).results
    assert not beyond["budget.time"] and not beyond["budget.fuel"]


FAST = Cmp("speed", ">", 30.0)


def test_always_and_never_judge_every_step() -> None:
    assert rule_holds(AlwaysP(Neg(FAST)), [at(0, 0, 1), at(1, 20, 1, speed=30.0)])
    assert not rule_holds(AlwaysP(Neg(FAST)), [at(0, 0, 1), at(1, 20, 1, speed=31.0)])


def test_eventually_within_needs_the_formula_by_the_bound() -> None:
    assert rule_holds(EventuallyP(FAST), [at(0, 0, 1), at(99, 9, 1, speed=31.0)])
    assert not rule_holds(EventuallyP(FAST), [at(0, 0, 1)])
    assert rule_holds(EventuallyP(AT_A, 25.0), [at(25, 330, 0)])
    assert not rule_holds(EventuallyP(AT_A, 25.0), [at(20, 290, 0), at(26, 330, 0)])


def test_before_requires_the_first_formula_at_or_before_each_second() -> None:
    assert rule_holds(BeforeP(AT_A, AT_B), [at(10, 330, 0), at(20, 530, 1)])
    assert rule_holds(BeforeP(AT_A, AT_B), [at(10, 100, 1)])
    assert rule_holds(BeforeP(AT_A, Cmp("lane", "==", 0.0)), [at(10, 330, 0)])
    assert not rule_holds(BeforeP(AT_A, AT_B), [at(20, 530, 1), at(30, 330, 0)])


SETTLE = WheneverP(AT_B, Cmp("lane", "==", 2.0), within=10.0)


def test_whenever_needs_a_response_within_the_bound_of_every_trigger() -> None:
    assert rule_holds(SETTLE, [at(20, 530, 1), at(25, 540, 1), at(30, 560, 2)])
    assert not rule_holds(SETTLE, [at(20, 530, 1), at(25, 540, 1), at(30.5, 570, 2)])
    assert not rule_holds(SETTLE, [at(20, 530, 1), at(25, 600, 1)])
    assert rule_holds(SETTLE, [at(20, 100, 1)])


def test_whenever_response_at_the_trigger_step_counts() -> None:
    assert rule_holds(WheneverP(AT_B, Cmp("speed", "<", 25.0), within=0.0), [at(20, 530, 1)])
