"""S_p and S_m one state at a time: exact states, worst cases over boxes, mission checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from branches import ran, requires
from hypothesis import assume, given
from hypothesis import strategies as st

from rtaa.model.platform import gap, lane_index, road_margin, ttc
from rtaa.model.reachable import ReachableSets
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.admissible import (
    MissionAdmissibility,
    current_sample,
    mission_violation,
    platform_values,
    platform_violation,
)
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.formula import AlwaysP, Cmp, Sample
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    PlatformLimits,
    RestrictedRegion,
    Road,
    RuleSpec,
    StartState,
)

MISSION = Mission(
    name="straight",
    road=Road(lanes=4, length=1000.0, speed_limit=30.0),
    start=StartState(lane=1, position=0.0, speed=25.0),
    goal=Goal(900.0),
    checkpoints=(Checkpoint("A", 0, 300.0, 360.0), Checkpoint("B", 2, 500.0, 560.0, 40.0)),
    restricted=(RestrictedRegion("R1", (3, 3), 600.0, 700.0),),
    order=("A", "B"),
    budget=Budget(time=60.0, fuel=1.0),
    platform=PlatformLimits(gap=5.0, ttc=1.5, road_margin=0.5),
)
CAR, ROAD = MISSION.vehicle, MISSION.road

lanes = st.integers(0, ROAD.lanes - 1)
vehicle_rows = st.lists(
    st.tuples(st.floats(-60, 60), lanes, st.floats(-1.5, 1.5), st.floats(0, 35)),
    max_size=6,
)


def others_from(ex: float, rows: list[tuple[float, int, float, float]]) -> OtherVehicles:
    return OtherVehicles.from_rows(
        [(ex + dx, lane * ROAD.lane_width + dy, v, v, 0.0, lane) for dx, lane, dy, v in rows]
    )


# --- S_p on exact states --------------------------------------------------------


@requires("closing on a vehicle ahead")
@given(lane=lanes, dy=st.floats(-1.9, 1.9), speed=st.floats(0, 35), target=lanes, rows=vehicle_rows)
def test_exact_state_values_are_the_platform_definitions(lane, dy, speed, target, rows):
    ex, ey = 100.0, lane * ROAD.lane_width + dy
    others = others_from(ex, rows)
    # An exact tie between two nearest vehicles ahead is the one case the definitions part.
    ahead = [round(dx, 9) for dx, *_ in rows if dx > 0]
    assume(len(ahead) == len(set(ahead)))
    values = platform_values(MISSION, ex, ey, speed, target, ReachableSets.exact(others))
    own_lane = int(lane_index(ey, ROAD.lane_width, ROAD.lanes))
    expected_ttc = ttc(ex, speed, own_lane, others.x, others.y, others.vx, CAR.length, CAR.width,
                       ROAD.lane_width, target_lane=target)
    if np.isfinite(expected_ttc):
        ran("closing on a vehicle ahead")
    assert values.gap[0] == gap(ex, ey, others.x, others.y, CAR.length, CAR.width)
    assert values.ttc[0] == expected_ttc
    assert values.road_margin[0] == road_margin(ey, CAR.width, ROAD.lane_width, ROAD.lanes)


@st.composite
def boxes_and_points(draw: st.DrawFn) -> tuple[ReachableSets, OtherVehicles]:
    """Random boxes and one configuration of vehicles inside them."""
    n = draw(st.integers(1, 5))
    lows, highs, points = [], [], []
    for _ in range(n):
        x0, y0, v0 = draw(st.floats(60, 180)), draw(st.floats(-2, 14)), draw(st.floats(0, 30))
        wx, wy, wv = draw(st.floats(0, 30)), draw(st.floats(0, 6)), draw(st.floats(0, 10))
        fx, fy, fv = (draw(st.floats(0, 1)) for _ in range(3))
        lows.append((x0, y0, v0))
        highs.append((x0 + wx, y0 + wy, v0 + wv))
        points.append((x0 + fx * wx, y0 + fy * wy, v0 + fv * wv))
    low, high, point = (np.array(a).T for a in (lows, highs, points))
    sets = ReachableSets(low[0][None], high[0][None], low[1][None], high[1][None],
                         low[2][None], high[2][None])
    rows = [(x, y, v, v, 0.0, 0) for x, y, v in point.T]
    return sets, OtherVehicles.from_rows(rows)


@given(case=boxes_and_points(), ey=st.floats(-1, 13), speed=st.floats(0, 35), target=lanes)
def test_worst_case_over_boxes_bounds_every_configuration_inside_them(case, ey, speed, target):
    sets, inside = case
    worst = platform_values(MISSION, 100.0, ey, speed, target, sets)
    actual = platform_values(MISSION, 100.0, ey, speed, target, ReachableSets.exact(inside))
    assert worst.gap[0] <= actual.gap[0] + 1e-9
    assert worst.ttc[0] <= actual.ttc[0] + 1e-9


def test_platform_violation_names_the_first_violated_predicate_with_its_margin():
    leader = OtherVehicles.from_rows([(108.0, 4.0, 10.0, 10.0, 0.0, 1)])
    found = platform_violation(MISSION, 100.0, 4.0, 25.0, 1, leader, step=3)
    assert found is not None
    assert (found.predicate, found.region, found.step) == ("gap", "S_p", 3)
    assert found.margin == 8.0 - CAR.length - MISSION.platform.gap


def test_platform_violation_of_a_closing_leader_beyond_the_gap_limit_is_ttc():
    leader = OtherVehicles.from_rows([(125.0, 4.0, 10.0, 10.0, 0.0, 1)])
    found = platform_violation(MISSION, 100.0, 4.0, 25.0, 1, leader)
    assert found is not None and found.predicate == "ttc"
    assert found.margin == (25.0 - CAR.length) / 15.0 - MISSION.platform.ttc


def test_platform_violation_counts_a_nan_as_violated():
    found = platform_violation(MISSION, 100.0, math.nan, 25.0, 1, OtherVehicles.from_rows([]))
    assert found is not None and found.region == "S_p"


def test_no_platform_violation_on_an_empty_road_in_lane():
    assert platform_violation(MISSION, 100.0, 4.0, 25.0, 1, OtherVehicles.from_rows([])) is None


# --- S_m ------------------------------------------------------------------------


def drive(mission: Mission, samples: list[Sample]):
    automaton = MissionAutomaton.from_mission(mission)
    state = automaton.initial()
    for s in samples:
        state = automaton.step(state, s)
    return state


def test_mission_violation_names_a_missed_checkpoint():
    passed_a = drive(MISSION, [Sample(10.0, 380.0, 1, 4.0, 25.0, fuel=0.05)])
    found = mission_violation(MISSION, passed_a, Sample(10.0, 380.0, 1, 4.0, 25.0, fuel=0.05), 2)
    assert found is not None
    assert (found.predicate, found.region, found.step) == ("checkpoint A missed", "S_m", 2)
    assert found.margin == -math.inf


def test_mission_violation_names_the_broken_obligation_of_the_feasibility_bound():
    # At 200 m after 35 s, B (from 500 m, by 40 s) is 300 m away at ≤ 30 m/s: 45 s at best.
    sample = Sample(35.0, 200.0, 1, 4.0, 25.0, fuel=0.05)
    found = mission_violation(MISSION, drive(MISSION, [sample]), sample)
    assert found is not None and found.region == "S_m"
    assert found.predicate == "feasibility checkpoint B"
    assert found.margin < 0


def test_no_mission_violation_early_on_schedule():
    sample = Sample(4.0, 100.0, 1, 4.0, 25.0, fuel=0.01)
    assert mission_violation(MISSION, drive(MISSION, [sample]), sample) is None


def test_restored_state_without_rules_records_visits_and_order_progress():
    check = MissionAdmissibility(MISSION)
    restored = check.restored(frozenset({"A"}), goal_reached=False)
    assert restored is not None
    assert check.automaton.visited(restored) == frozenset({"A"})
    assert check.automaton.awaited(restored) == "B"
    assert check.remaining(restored) == ("B",)


def test_restored_state_is_refused_when_rules_have_a_history():
    rule = RuleSpec("slow", AlwaysP(Cmp("speed", "<=", 40.0)))
    ruled = dataclasses.replace(MISSION, rules=(rule,))
    assert MissionAdmissibility(ruled).restored(frozenset(), goal_reached=False) is None


def test_current_sample_reads_the_lane_from_y_and_exact_gap():
    inp = MonitorInput(
        time=3.0, fuel=0.01, x=100.0, y=5.5, heading=0.0, speed=20.0, lane=1, target_lane=1,
        target_speed=20.0, others=OtherVehicles.from_rows([(130.0, 4.0, 20.0, 20.0, 0.0, 1)]),
        visited=frozenset(), goal_reached=False,
    )
    sample = current_sample(MISSION, inp)
    assert (sample.lane, sample.position, sample.time, sample.fuel) == (1, 100.0, 3.0, 0.01)
    assert sample.gap == 30.0 - CAR.length
