"""Static feasibility: the lower bound, its messages, and that it is a true lower bound."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import pytest
from branches import ran, requires
from hypothesis import assume, given
from hypothesis import strategies as st

from rtaa.spec import feasibility
from rtaa.spec.feasibility import (
    FeasibilityBound,
    Obligation,
    Progress,
    analyse,
    is_feasible,
    lower_bound,
)
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    MonitorSettings,
    Road,
    StartState,
    VehicleParams,
)


def make_mission(**changes: Any) -> Mission:
    """4 lanes of 4 m, 1500 m at 30 m/s, start lane 1 at 0 m and 25 m/s, goal from 1200 m;
    lane changes of ≥ 1 s (4 m/s laterally); a monitor that looks far enough ahead."""
    base = Mission(
        name="m",
        road=Road(lanes=4, length=1500.0, speed_limit=30.0),
        start=StartState(lane=1, position=0.0, speed=25.0),
        goal=Goal(1200.0),
        monitor=MonitorSettings(horizon=5, step=1.0),
        vehicle=VehicleParams(lane_change_time=1.0),
    )
    return replace(base, **changes)


def needed(mission: Mission, subject: str, progress: Progress | None = None) -> float:
    found = lower_bound(mission, progress or Progress.at_start(mission))
    return next(o.needed for o in found if o.subject == subject)


def errors(mission: Mission) -> list[feasibility.Finding]:
    return [f for f in analyse(mission) if f.code == "E-INFEASIBLE"]


# --- time ------------------------------------------------------------------


def test_goal_time_is_distance_over_speed_limit_on_a_clear_road() -> None:
    m = make_mission(budget=Budget(time=70.0))
    assert needed(m, "budget.time") == pytest.approx(1200.0 / 30.0)


def test_uses_current_speed_when_it_exceeds_the_limit() -> None:
    m = make_mission(budget=Budget(time=70.0), start=StartState(lane=1, position=0.0, speed=40.0))
    assert needed(m, "budget.time") == pytest.approx(1200.0 / 40.0)


def test_reports_deadline_no_vehicle_can_meet_with_needed_and_deadline() -> None:
    m = make_mission(checkpoints=(Checkpoint("B", 1, 500.0, 560.0, deadline=15.0),))
    [finding] = errors(m)
    assert finding.subject == "checkpoint B"
    assert finding.message == "checkpoint B needs ≥ 16.6 s, deadline is 15 s"


def test_reports_time_budget_shorter_than_the_drive_to_the_goal() -> None:
    [finding] = errors(make_mission(budget=Budget(time=35.0)))
    assert finding.subject == "budget.time"
    assert finding.message == "goal needs ≥ 40.0 s, time budget is 35 s"


def test_accepts_the_adjacent_early_layout() -> None:
    m = make_mission(
        checkpoints=(Checkpoint("A", 0, 300.0, 360.0), Checkpoint("B", 1, 500.0, 560.0, 30.0)),
        order=("A", "B"),
        budget=Budget(time=70.0, fuel=2.5),
    )
    assert errors(m) == []
    assert is_feasible(m, Progress.at_start(m))


def test_lane_change_time_counts_lateral_travel_to_the_lane_edge() -> None:
    # From the centre of lane 0 (y = 0) the index reads 3 once y reaches 10 m:
    # 10 m at 4 m / 1 s takes 2.5 s, though the checkpoint's range is at hand.
    m = make_mission(
        start=StartState(lane=0, position=0.0, speed=25.0),
        checkpoints=(Checkpoint("C", 3, 0.0, 100.0, deadline=60.0),),
    )
    assert needed(m, "checkpoint C") == pytest.approx(2.5)


def test_unknown_lateral_position_makes_the_lane_bound_looser_not_wrong() -> None:
    m = make_mission(
        start=StartState(lane=0, position=0.0, speed=25.0),
        checkpoints=(Checkpoint("C", 3, 0.0, 100.0, deadline=60.0),),
    )
    anywhere_in_lane_0 = replace(Progress.at_start(m), y=None)
    # The vehicle may already be at the lane's right edge, y = 2 m: 8 m left.
    assert needed(m, "checkpoint C", anywhere_in_lane_0) == pytest.approx(2.0)


def test_counts_lateral_travel_back_for_checkpoints_visited_in_order() -> None:
    near = {"start": 0.0, "end": 100.0, "deadline": 60.0}
    m = make_mission(
        start=StartState(lane=0, position=0.0, speed=25.0),
        checkpoints=(Checkpoint("L", 0, **near), Checkpoint("R", 3, **near)),
        order=("R", "L"),
    )
    # Out to y = 10 m (2.5 s), then back to the edge of lane 0 at y = 2 m (2 s).
    assert needed(m, "checkpoint R") == pytest.approx(2.5)
    assert needed(m, "checkpoint L") == pytest.approx(4.5)


def test_unordered_checkpoints_take_the_best_order() -> None:
    # From lane 3 to a goal on lane 0: B (lane 3) first costs nothing extra.
    a, b = Checkpoint("A", 0, 0.0, 900.0), Checkpoint("B", 3, 0.0, 900.0)
    goal = Goal(10.0, lanes=(0, 0))
    start = StartState(lane=3, position=0.0, speed=30.0)
    times = {
        order: needed(
            make_mission(checkpoints=(a, b), order=order, goal=goal, start=start,
                         budget=Budget(time=500.0)),
            "budget.time",
        )
        for order in [(), ("A", "B"), ("B", "A")]
    }
    assert times[("B", "A")] == pytest.approx(2.5)
    assert times[("A", "B")] == pytest.approx(6.5)
    assert times[()] == times[("B", "A")]


# --- fuel --------------------------------------------------------------------


def test_fuel_bound_cruises_at_the_most_economical_speed_without_a_time_budget() -> None:
    v = VehicleParams()
    m = make_mission(budget=Budget(fuel=0.01))
    economical = (v.fuel_idle / (2 * v.fuel_drag)) ** (1 / 3)
    assert needed(m, "budget.fuel") == pytest.approx(1200.0 * v.fuel_per_distance(economical))


def test_fuel_bound_drives_faster_when_the_time_budget_demands_it() -> None:
    v = VehicleParams()
    m = make_mission(budget=Budget(time=50.0, fuel=2.0))
    assert needed(m, "budget.fuel") == pytest.approx(1200.0 * v.fuel_per_distance(24.0))


def test_reports_fuel_budget_too_small_with_three_decimals() -> None:
    m = make_mission(budget=Budget(fuel=0.01))
    lowest = needed(m, "budget.fuel")
    [finding] = errors(m)
    assert finding.subject == "budget.fuel"
    assert finding.message == f"goal needs ≥ {math.floor(lowest * 1000) / 1000:.3f} L of fuel, " \
        "budget is 0.010 L"


def test_fuel_already_used_counts_against_the_budget() -> None:
    m = make_mission(budget=Budget(fuel=1.0))
    start = Progress.at_start(m)
    assert needed(m, "budget.fuel", replace(start, fuel=0.5)) == pytest.approx(
        0.5 + needed(m, "budget.fuel", start)
    )


# --- structural impossibility -------------------------------------------------


def test_rejects_checkpoint_already_passed_without_a_visit() -> None:
    m = make_mission(start=StartState(lane=1, position=400.0, speed=25.0),
                     checkpoints=(Checkpoint("A", 0, 300.0, 360.0),))
    [finding] = errors(m)
    assert finding.subject == "checkpoint A"
    assert "already passed at 400.0 m" in finding.message
    [o] = lower_bound(m, Progress.at_start(m))
    assert o.margin == -math.inf


def test_rejects_ordered_checkpoint_lying_behind_its_predecessor() -> None:
    a, b = Checkpoint("A", 0, 500.0, 560.0), Checkpoint("B", 1, 300.0, 360.0)
    m = make_mission(checkpoints=(a, b), order=("A", "B"))
    [finding] = errors(m)
    assert finding.subject == "order"
    assert "checkpoint B (300–360 m) lies behind checkpoint A" in finding.message


def test_accepts_the_same_checkpoints_in_the_other_order() -> None:
    a, b = Checkpoint("A", 0, 500.0, 560.0), Checkpoint("B", 1, 300.0, 360.0)
    m = make_mission(checkpoints=(a, b), order=("B", "A"))
    assert errors(m) == []


def test_rejects_checkpoint_beyond_the_goal_start() -> None:
    [finding] = errors(make_mission(checkpoints=(Checkpoint("C", 2, 1300.0, 1400.0),)))
    assert finding.subject == "checkpoint C"
    assert "lies beyond the goal's start (1200 m)" in finding.message


def test_allows_checkpoint_past_goal_start_when_the_goal_has_lanes() -> None:
    # The vehicle may pass 1200 m on lane 2 and reach the goal on lane 0 later.
    c = Checkpoint("C", 2, 1300.0, 1400.0)
    m = make_mission(checkpoints=(c,), goal=Goal(1200.0, lanes=(0, 0)))
    assert errors(m) == []


def test_rejects_remaining_checkpoint_whose_deadline_has_passed() -> None:
    m = make_mission(checkpoints=(Checkpoint("B", 1, 500.0, 560.0, deadline=30.0),))
    late = replace(Progress.at_start(m), time=31.0)
    [o] = lower_bound(m, late)
    assert o.margin < 0
    assert o.message == "checkpoint B needs ≥ 47.6 s, deadline is 30 s"


def test_rejects_progress_that_visited_checkpoints_out_of_order() -> None:
    a, b = Checkpoint("A", 0, 300.0, 360.0), Checkpoint("B", 1, 500.0, 560.0)
    m = make_mission(checkpoints=(a, b), order=("A", "B"))
    b_visited_first = replace(Progress.at_start(m), remaining=("A",))
    [o] = lower_bound(m, b_visited_first)
    assert (o.subject, o.margin) == ("order", -math.inf)
    assert not is_feasible(m, b_visited_first)


@pytest.mark.parametrize("field", ["position", "time", "fuel", "speed", "y"])
def test_never_judges_a_state_that_is_not_a_number_feasible(field: str) -> None:
    m = make_mission(budget=Budget(time=70.0))
    nan: dict[str, Any] = {field: math.nan}
    assert not is_feasible(m, replace(Progress.at_start(m), **nan))


def test_analyse_also_reports_the_static_warnings() -> None:
    m = make_mission(monitor=MonitorSettings(horizon=1, step=1.0))
    assert [f.code for f in analyse(m)] == ["W-HORIZON"]


def test_obligation_margin_is_available_minus_needed() -> None:
    assert Obligation("budget.time", 40.0, 70.0, "s").margin == 30.0


# --- the bound is a lower bound: random missions, random physical drives -----

DT = 0.2


@st.composite
def missions(draw: st.DrawFn) -> Mission:
    lanes = draw(st.integers(1, 4))
    road = Road(lanes=lanes, length=600.0, speed_limit=draw(st.floats(10.0, 40.0)),
                lane_width=draw(st.floats(3.0, 5.0)))
    lane = st.integers(0, lanes - 1)
    x0 = draw(st.floats(0.0, 50.0))
    start = StartState(draw(lane), x0, draw(st.floats(0.0, 1.2 * road.speed_limit)))
    checkpoints = []
    for i in range(draw(st.integers(0, 3))):
        begin = draw(st.floats(x0, x0 + 300.0))
        checkpoints.append(Checkpoint(f"C{i}", draw(lane), begin,
                                      begin + draw(st.floats(0.0, 200.0)), deadline=1e9))
    names = [c.name for c in checkpoints]
    order = tuple(draw(st.permutations(names))[: draw(st.integers(0, len(names)))])
    goal_start = draw(st.floats(x0 + 50.0, 550.0))
    goal_lanes = draw(st.none() | st.tuples(lane, lane).map(lambda ab: (min(ab), max(ab))))
    goal_end = draw(st.sampled_from([math.inf, goal_start + 100.0]))
    vehicle = VehicleParams(lane_change_time=draw(st.floats(0.3, 2.0)))
    goal = Goal(goal_start, goal_end, goal_lanes)
    return Mission(name="random", road=road, start=start, goal=goal, order=order,
                   checkpoints=tuple(checkpoints), vehicle=vehicle, budget=Budget(1e9, 1e9))


@dataclass(frozen=True)
class Drive:
    """A physically consistent drive: its states every DT s, visit and goal times."""

    states: tuple[Progress, ...]
    visits: dict[str, float]
    goal_time: float | None
    fuel: float


def lane_of(y: float, road: Road) -> int:
    """The lane whose centre is closest, as highway-env reads it."""
    return min(max(round(y / road.lane_width), 0), road.lanes - 1)


def drive(m: Mission, targets: list[str], controls: list[tuple[float, float]],
          hug: bool = False) -> Drive:
    """Drive towards `targets` then the goal: speed ≤ max(limit, current speed),
    lateral speed ≤ lane_width / lane_change_time; `controls` scale both. With
    `hug`, wait in a target's lane at its edge nearest the next lane (a drive that
    is as fast as the bound allows)."""
    road, vehicle, goal = m.road, m.vehicle, m.goal
    lateral_step = road.lane_width / vehicle.lane_change_time * DT
    x, y, v, fuel = m.start.position, road.lane_center(m.start.lane), m.start.speed, 0.0
    goal_lanes = goal.lanes or (0, road.lanes - 1)
    # A checkpoint counts as visited once every checkpoint the order puts first is.
    first = {c.name: set(m.order[: m.order.index(c.name)]) if c.name in m.order else set()
             for c in m.checkpoints}
    remaining = [m.checkpoint(n) for n in targets]
    visits: dict[str, float] = {}
    states = [Progress.at_start(m)]
    for i in range(1, 2000):
        speed_scale, lateral_scale = controls[(i // 10) % len(controls)]
        target = remaining[0] if remaining else None
        target_y = aim(road, [r.lane for r in remaining], goal_lanes, hug)
        most = lateral_scale * lateral_step
        dy = max(-most, min(most, target_y - y))
        new_v = speed_scale * max(road.speed_limit, v)
        # Do not pass the target's range off its lane, nor the goal before the last target.
        stop_at = math.inf
        if target is not None:
            stop_at = min(target.end, goal.start - 1e-6)
            if lane_of(y + dy, road) != target.lane:
                stop_at = min(stop_at, target.start)
        if x + new_v * DT > stop_at:
            new_v = max(0.0, (stop_at - x) / DT)
        fuel += vehicle.fuel_rate(new_v, (new_v - v) / DT) * DT
        x, y, v = x + new_v * DT, y + dy, new_v
        t, lane = i * DT, lane_of(y, road)
        for c in m.checkpoints:
            if c.lane == lane and c.start <= x <= c.end and c.name not in visits \
                    and first[c.name] <= visits.keys():
                visits[c.name] = t
                remaining = [r for r in remaining if r.name != c.name]
        left = tuple(c.name for c in m.checkpoints if c.name not in visits)
        states.append(Progress(x, lane, v, t, fuel, left, y))
        if goal.start <= x <= goal.end and goal_lanes[0] <= lane <= goal_lanes[1]:
            return Drive(tuple(states), visits, None if left else t, fuel)
    return Drive(tuple(states), visits, None, fuel)


def aim(road: Road, lanes: list[int], goal_lanes: tuple[int, int], hug: bool) -> float:
    """Lateral position to steer to: the next target lane's centre, or with `hug`
    the point of that lane nearest the lane after it."""
    nearest_goal = min(max(lanes[-1] if lanes else 0, goal_lanes[0]), goal_lanes[1])
    lane, after = [*lanes, nearest_goal, nearest_goal][:2]
    centre = road.lane_center(lane)
    if not hug or after == lane:
        return centre
    return centre + math.copysign(0.499 * road.lane_width, after - lane)


@st.composite
def drives(draw: st.DrawFn) -> tuple[Mission, Drive]:
    m = draw(missions())
    # A visiting sequence that respects the order: a permutation whose ordered
    # checkpoints are put back in the order's order.
    names = list(draw(st.permutations([c.name for c in m.checkpoints])))
    slots = [i for i, n in enumerate(names) if n in m.order]
    for i, n in zip(slots, [n for n in m.order if n in names], strict=True):
        names[i] = n
    full = st.just(1.0)
    controls = draw(st.lists(st.tuples(full | st.floats(0.3, 1.0), full | st.floats(0.2, 1.0)),
                             min_size=1, max_size=6))
    d = drive(m, names, controls, draw(st.booleans()))
    assume(d.goal_time is not None)
    return m, d


ROUNDING = 1e-9
"""Seconds (and litres) of slack for the binary rounding of the drive's own integration:
an optimal drive meets the bound exactly, up to the last bit."""


# Every visiting order tried, and the looser one-by-one bound of long missions.
ENUMERATED = pytest.mark.parametrize("enumerated", [feasibility.MAX_ENUMERATED, 0])


@ENUMERATED
@given(case=drives())
def test_no_successful_drive_is_faster_or_more_frugal_than_the_bound(
    enumerated: int, case: tuple[Mission, Drive]
) -> None:
    m, d = case
    bound = FeasibilityBound.from_mission(m, enumerated)
    found = {o.subject: o.needed for o in bound.obligations(Progress.at_start(m))}
    assert d.goal_time is not None
    assert found["budget.time"] <= d.goal_time + ROUNDING
    assert found["budget.fuel"] <= d.fuel + ROUNDING
    for name, t in d.visits.items():
        assert found[f"checkpoint {name}"] <= t + ROUNDING


@ENUMERATED
@given(case=drives(), slack=st.floats(ROUNDING, 5.0), know_y=st.booleans())
def test_bound_never_calls_a_state_of_a_successful_drive_infeasible(
    enumerated: int, case: tuple[Mission, Drive], slack: float, know_y: bool
) -> None:
    m, d = case
    assert d.goal_time is not None
    # The tightest mission this drive still completes (slack absorbs the drive's
    # own binary rounding): deadlines at its visits, budgets at what it used.
    tight = replace(
        m,
        checkpoints=tuple(replace(c, deadline=d.visits[c.name] + slack) for c in m.checkpoints),
        budget=Budget(time=d.goal_time + slack, fuel=d.fuel + slack * 1e-3 + ROUNDING),
    )
    bound = FeasibilityBound.from_mission(tight, enumerated)
    for state in d.states:
        state = state if know_y else replace(state, y=None)
        assert bound.is_feasible(state), bound.obligations(state)


@requires("feasible", "infeasible")
@given(case=drives(), step=st.integers(0, 10_000))
def test_is_feasible_agrees_with_the_margins_of_the_obligations(
    case: tuple[Mission, Drive], step: int
) -> None:
    m, d = case
    tight = replace(m, budget=Budget(time=d.goal_time, fuel=d.fuel * 0.9))
    bound = FeasibilityBound.from_mission(tight)
    state = d.states[step % len(d.states)]
    ran("feasible" if bound.is_feasible(state) else "infeasible")
    assert bound.is_feasible(state) == all(o.margin >= 0 for o in bound.obligations(state))
