"""The static warnings: each fires on a mission made to trigger it, and stays quiet on a
clean one; W-VACUOUS verdicts agree with the reference evaluator on every trace."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.spec.dot import describe
from rtaa.spec.formula import (
    AlwaysP,
    AtRegion,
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
from rtaa.spec.lint import Finding, lint
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    MonitorSettings,
    RestrictedRegion,
    Road,
    RuleSpec,
    StartState,
)
from rtaa.spec.predicates import at_checkpoint, in_restricted
from rtaa.spec.reference import evaluate
from rtaa.testing.missions import missions, patterns, traces

A = Checkpoint("A", 0, 300.0, 360.0)
R1 = RestrictedRegion("R1", (2, 3), 600.0, 800.0)


def make_mission(**changes: Any) -> Mission:
    """The adjacent-early layout, 4 lanes of 4 m at 30 m/s, with a monitor that
    looks 5 s ahead (braking from 30 m/s at 7 m/s² takes 4.3 s)."""
    base = Mission(
        name="m",
        road=Road(lanes=4, length=1500.0, speed_limit=30.0),
        start=StartState(lane=1, position=0.0, speed=25.0),
        goal=Goal(1200.0),
        checkpoints=(A, Checkpoint("B", 1, 500.0, 560.0, 30.0)),
        restricted=(R1,),
        order=("A", "B"),
        budget=Budget(time=70.0, fuel=2.5),
        monitor=MonitorSettings(horizon=5, step=1.0),
    )
    return dataclasses.replace(base, **changes)


def codes(mission: Mission) -> list[str]:
    return [f.code for f in lint(mission)]


def with_rule(pattern: PatternSpec, **changes: Any) -> Mission:
    return make_mission(rules=(RuleSpec("r", pattern),), **changes)


def vacuous(pattern: PatternSpec, **changes: Any) -> list[Finding]:
    return [f for f in lint(with_rule(pattern, **changes)) if f.code == "W-VACUOUS"]


def test_clean_mission_has_no_warnings() -> None:
    rules = (
        RuleSpec("no_speeding", AlwaysP(Cmp("speed", "<=", 33.0))),
        RuleSpec("early_A", EventuallyP(at_checkpoint(A), 25.0)),
        RuleSpec("settle", WheneverP(AtRegion("B", 1, 1, 500.0, 560.0), Cmp("lane", "==", 1), 10)),
    )
    assert lint(make_mission(rules=rules)) == ()


# --- W-VACUOUS -------------------------------------------------------------------


def test_warns_always_rule_whose_formula_is_never_true() -> None:
    [f] = vacuous(AlwaysP(Cmp("speed", "<", 0.0)))
    assert f.subject == "rule r"
    assert f.message == "rule r can never hold: `speed < 0 m/s` is false in every state"


def test_warns_always_rule_whose_formula_is_always_true() -> None:
    [f] = vacuous(AlwaysP(Cmp("ttc", ">=", 0.0)))
    assert f.message == "rule r always holds: `ttc >= 0 s` is true in every state"


def test_warns_never_rule_about_a_lane_the_road_does_not_have() -> None:
    [f] = vacuous(AlwaysP(Neg(Cmp("lane", "==", 7.0))))
    assert "always holds" in f.message


def test_warns_at_checkpoint_on_another_lane_is_never_true() -> None:
    [f] = vacuous(EventuallyP(Conj((at_checkpoint(A), Cmp("lane", "==", 2.0)))))
    assert f.message.startswith("rule r can never hold: `at A and lane == 2`")


def test_does_not_warn_at_checkpoint_on_its_own_lane() -> None:
    assert vacuous(EventuallyP(Conj((at_checkpoint(A), Cmp("lane", "==", 0.0))))) == []


def test_warns_in_restricted_region_from_a_lane_its_footprint_cannot_reach() -> None:
    m = make_mission()
    inside = in_restricted(R1, m.road, m.vehicle)  # lanes 2..3: y > 5 m with a 2 m wide car
    assert vacuous(EventuallyP(Conj((inside, Cmp("lane", "==", 0.0))))) != []
    # From lane 1 the footprint can overlap lane 2 (y ∈ (5, 6] m): no certainty.
    assert vacuous(EventuallyP(Conj((inside, Cmp("lane", "==", 1.0))))) == []


def test_warns_eventually_within_a_negative_time() -> None:
    [f] = vacuous(EventuallyP(Cmp("speed", ">", 1.0), within=-1.0))
    assert "window (within -1 s) closes before the mission starts" in f.message


def test_warns_eventually_beyond_the_time_budget() -> None:
    [f] = vacuous(EventuallyP(Cmp("time", ">", 80.0)))
    assert f.message == "rule r can never hold: `time > 80 s` is false in every state"
    assert f.hint is not None and "time ≤ 70 s" in f.hint


def test_warns_eventually_within_a_window_that_ends_before_its_formula_can_hold() -> None:
    [f] = vacuous(EventuallyP(Cmp("time", ">=", 20.0), within=10.0))
    assert "false in every state up to 10 s" in f.message


def test_does_not_warn_about_a_fuel_bound_without_a_fuel_budget() -> None:
    assert vacuous(EventuallyP(Cmp("fuel", ">", 5.0)), budget=Budget(time=70.0)) == []
    assert vacuous(EventuallyP(Cmp("fuel", ">", 5.0))) != []


def test_warns_before_rule_whose_second_formula_never_holds() -> None:
    [f] = vacuous(BeforeP(at_checkpoint(A), Cmp("lane", "==", 9.0)))
    assert "always holds: `lane == 9` is false in every state" in f.message


def test_warns_whenever_rule_whose_trigger_never_holds() -> None:
    [f] = vacuous(WheneverP(Cmp("speed", "<", 0.0), Cmp("lane", "==", 1.0), 5.0))
    assert "always holds: its trigger `speed < 0 m/s`" in f.message


def test_warns_whenever_rule_that_always_triggers_and_can_never_respond() -> None:
    [f] = vacuous(WheneverP(Cmp("speed", ">=", 0.0), Cmp("lane", "==", 9.0), 5.0))
    assert "can never hold" in f.message


def test_vacuity_messages_write_formulas_as_the_language_does() -> None:
    f = Neg(Conj((at_checkpoint(A), Cmp("position", "<=", 10.0))))
    assert describe(f) == "not (at A and position <= 10 m)"


def vacuous_in(mission: Mission) -> list[Finding | None]:
    """The one W-VACUOUS finding of a one-rule mission, or [None]."""
    return [f for f in lint(mission) if f.code == "W-VACUOUS"] or [None]


def in_domain(mission: Mission, s: Sample) -> bool:
    """Whether a sample lies in the domains the vacuity check reasons over."""
    budget = mission.budget
    return (
        0.0 <= s.position <= mission.road.length
        and s.speed >= 0.0
        and (budget.time is None or s.time <= budget.time)
        and (budget.fuel is None or s.fuel <= budget.fuel)
    )


@st.composite
def ruled_traces(draw: st.DrawFn) -> tuple[Mission, list[Sample]]:
    m = draw(missions())
    m = dataclasses.replace(m, rules=(RuleSpec("r", draw(patterns(m))),))
    trace = [s for s in draw(traces(m)) if in_domain(m, s)]
    # A mission's trace starts at time 0 with its start state.
    start = Sample(0.0, 0.0, m.start.lane, m.road.lane_center(m.start.lane), m.start.speed)
    return m, [start, *trace]


@requires("verdict")
@given(case=ruled_traces())
def test_vacuity_verdicts_agree_with_the_reference_evaluator(
    case: tuple[Mission, list[Sample]],
) -> None:
    m, trace = case
    [verdict] = vacuous_in(m)
    ran("verdict" if verdict else "no verdict")
    if verdict is None:
        return
    holds = evaluate(m, trace).results["rule r"]
    assert holds == ("always holds" in verdict.message), verdict.message


# A small world where every constant is a boundary of something: formulas over it
# are often decidable, and samples sit exactly on, and one bit beside, each boundary.
TINY = Mission(
    name="tiny",
    road=Road(lanes=2, length=4.0, speed_limit=2.0),
    start=StartState(lane=0, position=0.0, speed=1.0),
    goal=Goal(3.0),
    checkpoints=(Checkpoint("C", 0, 1.0, 2.0),),
    restricted=(RestrictedRegion("R", (1, 1), 2.0, 3.0),),
    budget=Budget(time=2.0, fuel=1.0),
)
_POOL = (0.0, 1.0, 2.0, 3.0)
_ATOMS = st.one_of(
    st.builds(Cmp, st.sampled_from(["lane", "speed", "position", "time", "fuel"]),
              st.sampled_from(["<", "<=", ">", ">=", "==", "!="]), st.sampled_from(_POOL)),
    st.just(at_checkpoint(TINY.checkpoints[0])),
    st.just(in_restricted(TINY.restricted[0], TINY.road, TINY.vehicle)),
)
tiny_formulas = st.recursive(
    _ATOMS,
    lambda inner: st.one_of(
        st.builds(Neg, inner),
        st.lists(inner, min_size=2, max_size=3).map(lambda fs: Conj(tuple(fs))),
        st.lists(inner, min_size=2, max_size=3).map(lambda fs: Disj(tuple(fs))),
    ),
    max_leaves=5,
)


def _near(values: tuple[float, ...]) -> st.SearchStrategy[float]:
    exact = st.sampled_from(values)
    return exact | exact.map(lambda v: math.nextafter(v, math.inf)) | exact.map(
        lambda v: math.nextafter(v, -math.inf))


@st.composite
def tiny_samples(draw: st.DrawFn) -> Sample:
    lane = draw(st.integers(0, 1))
    w, half = TINY.road.lane_width, TINY.vehicle.width / 2
    # Lane centre, the band edges, and where the footprint's edge meets the next band.
    offset = draw(_near((0.0, w / 2, -w / 2, w / 2 - half, half - w / 2)))
    y = lane * w + max(-w / 2, min(w / 2, offset))
    clip = {"position": (0.0, 4.0), "speed": (0.0, math.inf), "time": (0.0, 2.0),
            "fuel": (0.0, 1.0)}
    values = {var: min(max(draw(_near(_POOL)), low), high) for var, (low, high) in clip.items()}
    return Sample(lane=lane, y=y, **values)


@requires("verdict")
@given(formula=tiny_formulas, states=st.lists(tiny_samples(), min_size=20, max_size=20))
def test_always_verdicts_agree_with_the_formula_on_every_state(
    formula: StateFormula, states: list[Sample]
) -> None:
    [verdict] = vacuous_in(dataclasses.replace(TINY, rules=(RuleSpec("r", AlwaysP(formula)),)))
    ran("verdict" if verdict else "no verdict")
    if verdict is not None:
        holds = "always holds" in verdict.message
        for s in states:
            assert formula.holds(s) == holds, (verdict.message, s)


# --- W-BLOCKED -----------------------------------------------------------------------


def test_warns_restricted_regions_that_close_every_lane_together() -> None:
    left = RestrictedRegion("L", (0, 1), 600.0, 800.0)
    right = RestrictedRegion("R", (2, 3), 700.0, 900.0)
    [f] = [f for f in lint(make_mission(restricted=(left, right))) if f.code == "W-BLOCKED"]
    assert f.subject == "restricted L"
    assert f.message == ("restricted L, R close every lane from 700 m to 800 m, which the "
                         "mission must cross between the start (0 m) and the goal (1200 m)")


def test_warns_regions_that_meet_at_a_single_position() -> None:
    left = RestrictedRegion("L", (0, 1), 600.0, 700.0)
    right = RestrictedRegion("R", (2, 3), 700.0, 900.0)
    [f] = [f for f in lint(make_mission(restricted=(left, right))) if f.code == "W-BLOCKED"]
    assert "close every lane at 700 m" in f.message


def test_does_not_warn_when_one_lane_stays_open() -> None:
    left = RestrictedRegion("L", (0, 1), 600.0, 800.0)
    right = RestrictedRegion("R", (3, 3), 600.0, 800.0)
    assert "W-BLOCKED" not in codes(make_mission(restricted=(left, right)))


def test_does_not_warn_about_a_closed_stretch_beyond_the_goal() -> None:
    wall = RestrictedRegion("W", (0, 3), 1300.0, 1400.0)
    assert "W-BLOCKED" not in codes(make_mission(restricted=(wall,)))


# --- W-GOAL-RESTRICTED ---------------------------------------------------------------


def test_warns_goal_overlapping_a_restricted_region() -> None:
    r = RestrictedRegion("R2", (3, 3), 1100.0, 1300.0)
    [f] = [f for f in lint(make_mission(restricted=(r,))) if f.code == "W-GOAL-RESTRICTED"]
    assert f.subject == "goal"
    assert f.message == "goal (from 1200 m) overlaps restricted R2 (lanes 3..3, 1100–1300 m)"


def test_does_not_warn_when_the_goal_admits_only_other_lanes() -> None:
    r = RestrictedRegion("R2", (3, 3), 1100.0, 1300.0)
    m = make_mission(restricted=(r,), goal=Goal(1200.0, lanes=(0, 2)))
    assert "W-GOAL-RESTRICTED" not in codes(m)


def test_does_not_warn_when_the_region_ends_before_the_goal() -> None:
    r = RestrictedRegion("R2", (0, 3), 1000.0, 1199.0)
    assert "W-GOAL-RESTRICTED" not in codes(make_mission(restricted=(r,)))


# --- W-HORIZON -----------------------------------------------------------------------


def test_warns_monitor_looking_ahead_less_than_braking_takes() -> None:
    [f] = lint(make_mission(monitor=MonitorSettings(horizon=4, step=1.0)))
    assert (f.code, f.subject) == ("W-HORIZON", "monitor")
    assert "looks ahead 4 s" in f.message and "the 4.3 s it takes to brake" in f.message
    assert f.hint == "use horizon ≥ 5 at this step"


def test_does_not_warn_when_the_horizon_covers_braking() -> None:
    assert lint(make_mission(monitor=MonitorSettings(horizon=9, step=0.5))) == ()


def test_finding_rejects_an_unregistered_code() -> None:
    with pytest.raises(ValueError, match="unregistered"):
        Finding("W-NOPE", "goal", "x")


def contradictions(variables: tuple[str, ...]) -> Disj:
    """``(v < k and v > k + 1) or ...``: false everywhere, but only cell by cell."""
    return Disj(tuple(Conj((Cmp(v, "<", float(k)), Cmp(v, ">", k + 1.0)))
                      for v in variables for k in range(0, 20, 4)))


def test_proves_a_contradiction_that_needs_splitting_the_domain() -> None:
    assert vacuous(EventuallyP(contradictions(("speed", "time"))))


def test_gives_up_quietly_on_a_formula_too_large_to_decide() -> None:
    # Five variables with ten thresholds each: 21⁵ sub-domains, far beyond MAX_CASES.
    assert vacuous(EventuallyP(contradictions(("speed", "time", "fuel", "gap", "ttc")))) == []
