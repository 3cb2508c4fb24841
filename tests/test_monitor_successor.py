"""The successor-safe monitor on chosen situations: Table I row by row, entries between
successors, its options, its explanations, fail-safe, and the monitor checker."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from shared import SPECS

from rtaa.model.command import Command
from rtaa.model.compiled import model_config, shared_model
from rtaa.model.reachable import TRAFFIC_MODELS
from rtaa.model.reference import reference_frame, reference_successors
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import MONITORS, make_monitor
from rtaa.monitor.monitor_checker import check_monitor
from rtaa.monitor.numpy_reference import NumpyReferenceMonitor
from rtaa.monitor.successor import (
    CurrentStateMonitor,
    PlatformOnlyMonitor,
    SuccessorSafeMonitor,
)
from rtaa.spec.automaton import MissionAutomaton, MissionState
from rtaa.spec.compile import load_mission
from rtaa.spec.formula import Sample
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    PlatformLimits,
    RestrictedRegion,
    Road,
    StartState,
)

MISSION = Mission(
    name="rows",
    road=Road(lanes=4, length=1000.0, speed_limit=30.0),
    start=StartState(lane=1, position=0.0, speed=25.0),
    goal=Goal(900.0),
    checkpoints=(Checkpoint("A", 0, 300.0, 360.0),),
    budget=Budget(time=60.0, fuel=1.0),
    platform=PlatformLimits(gap=5.0, ttc=1.5, road_margin=0.5),
)

FREE = OtherVehicles.from_rows([])


def situation(mission: Mission, x: float, lane: int, others: OtherVehicles = FREE,
              speed: float = 25.0) -> MonitorInput:
    """The ego at x in `lane` after driving there in that lane at `speed`."""
    automaton = MissionAutomaton.from_mission(mission)
    y = mission.road.lane_center(lane)
    time = (x - mission.start.position) / speed
    fuel = mission.vehicle.fuel_per_distance(speed) * x
    state = automaton.step(automaton.initial(), Sample(time, x, lane, y, speed, fuel=fuel))
    return MonitorInput(
        time=time, fuel=fuel, x=x, y=y, heading=0.0, speed=speed, lane=lane, target_lane=lane,
        target_speed=speed, others=others, visited=automaton.visited(state),
        goal_reached=False, mission_state=state,
    )


def leader(x: float, lane: int, speed: float) -> OtherVehicles:
    return OtherVehicles.from_rows([(x, 4.0 * lane, speed, speed, 0.0, lane)])


@pytest.fixture(scope="module")
def rtaa() -> SuccessorSafeMonitor:
    return SuccessorSafeMonitor(MISSION, jit=False)


@pytest.fixture(scope="module")
def platform_only() -> PlatformOnlyMonitor:
    return PlatformOnlyMonitor(MISSION, jit=False)


# --- Table I, one row at a time -------------------------------------------------------


def rows_of(rtaa, inp, u_nom):
    """(all successors in S_p, all in S_m), judged by the numpy reference with one of
    the two checks switched off, and rtaa's decision."""
    only_sp = NumpyReferenceMonitor(MISSION, checks_mission=False)
    only_sm = NumpyReferenceMonitor(MISSION, checks_platform=False)
    safe = only_sp.judge(inp, u_nom)[0] is None
    feasible = only_sm.judge(inp, u_nom)[0] is None
    return safe, feasible, rtaa.decide(inp, u_nom)


def test_accepts_a_platform_safe_feasible_command(rtaa):
    inp = situation(MISSION, 200.0, 0)
    safe, feasible, decision = rows_of(rtaa, inp, Command(0, 25.0))
    assert (safe, feasible) == (True, True)
    assert decision.accepted and decision.nominal == Command(0, 25.0)


def test_rejects_a_platform_safe_command_that_skips_a_checkpoint(rtaa):
    inp = situation(MISSION, 330.0, 1)  # inside A's stretch, one lane off
    safe, feasible, decision = rows_of(rtaa, inp, Command(1, 25.0))
    assert (safe, feasible) == (True, False)
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "S_m"
    assert decision.violation.predicate == "checkpoint A missed"


def test_rejects_a_feasible_command_that_closes_on_a_slow_leader(rtaa):
    inp = situation(MISSION, 100.0, 0, others=leader(130.0, 0, 12.0))
    safe, feasible, decision = rows_of(rtaa, inp, Command(0, 25.0))
    assert (safe, feasible) == (False, True)
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "S_p"


def test_rejects_an_unsafe_command_that_also_skips_a_checkpoint(rtaa):
    inp = situation(MISSION, 330.0, 1, others=leader(345.0, 1, 10.0))
    safe, feasible, decision = rows_of(rtaa, inp, Command(1, 25.0))
    assert (safe, feasible) == (False, False)
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.step == 1


# --- what the decision says -----------------------------------------------------------


def test_rejection_names_predicate_step_margin_and_successors_and_replaces_nothing(rtaa):
    inp = situation(MISSION, 100.0, 0, others=leader(130.0, 0, 12.0))
    decision = rtaa.decide(inp, Command(0, 25.0))
    assert decision.violation is not None
    assert decision.violation.predicate in ("gap", "ttc")
    assert 1 <= decision.violation.step <= rtaa.horizon and decision.violation.margin < 0
    assert decision.successors is not None and decision.successors.shape == (rtaa.horizon, 5)
    assert decision.replacement is None  # the monitor only judges; the loop falls back
    assert decision.reason.startswith("rejected: ")


def test_successors_are_the_world_model_holding_the_command():
    monitor = SuccessorSafeMonitor(MISSION, horizon=3, jit=False)
    inp = situation(MISSION, 100.0, 1)
    decision = monitor.decide(inp, Command(2, 28.0))
    state = [inp.x, inp.y, inp.heading, inp.speed, inp.fuel]
    expected = reference_successors(state, [2, 28.0], 3, model_config(MISSION))[0]
    assert decision.successors is not None
    np.testing.assert_allclose(decision.successors, expected, rtol=0, atol=1e-9)


def test_a_far_lane_command_is_predicted_one_lane_per_period_as_the_model_steps():
    monitor = SuccessorSafeMonitor(MISSION, horizon=4, jit=False)
    inp = situation(MISSION, 100.0, 0)
    decision = monitor.decide(inp, Command(3, 25.0))
    model = shared_model(model_config(MISSION))
    state = np.array([inp.x, inp.y, inp.heading, inp.speed, inp.fuel])
    expected = np.array(model.successors(4)(state, np.array([3.0, 25.0]))).T
    assert decision.successors is not None
    np.testing.assert_allclose(decision.successors, expected, rtol=0, atol=1e-9)
    assert list(np.floor(decision.successors[:, 1] / 4.0 + 0.5)) == [1, 2, 3, 3]


def test_horizon_option_overrides_the_spec_and_make_monitor_builds_it():
    monitor = make_monitor("rtaa", MISSION, horizon=2, jit=False)
    assert isinstance(monitor, SuccessorSafeMonitor) and monitor.horizon == 2
    decision = monitor.decide(situation(MISSION, 100.0, 1), Command(1, 25.0))
    assert decision.successors is not None and decision.successors.shape == (2, 5)


def test_rejects_a_horizon_below_one():
    with pytest.raises(ValueError, match="horizon"):
        SuccessorSafeMonitor(MISSION, horizon=0, jit=False)


def test_the_successors_of_each_decision_are_the_reference_models(rtaa):
    inp = situation(MISSION, 100.0, 1)
    candidates = np.array([[1, 25.0], [0, 20.0], [2, 10.0]])
    state = [inp.x, inp.y, inp.heading, inp.speed, inp.fuel]
    expected = reference_successors(np.tile(state, (3, 1)), candidates, rtaa.horizon,
                                    model_config(MISSION))
    for (lane, speed), successors in zip(candidates, expected, strict=True):
        decision = rtaa.decide(inp, Command(int(lane), float(speed)))
        assert decision.successors is not None
        np.testing.assert_allclose(decision.successors, successors, rtol=0, atol=1e-9)


def test_grows_its_kernel_when_more_vehicles_appear_than_the_mission_declares(rtaa):
    rows = [(400.0 + 40.0 * i, 12.0, 30.0, 30.0, 0.0, 3) for i in range(30)]
    decision = rtaa.decide(situation(MISSION, 100.0, 0, OtherVehicles.from_rows(rows)),
                           Command(0, 25.0))
    assert rtaa.kernel.slots >= 30
    assert decision.accepted


# --- entries between two successors -------------------------------------------------------

SHORT = Mission(
    name="short",
    road=Road(lanes=3, length=1000.0, speed_limit=30.0),
    start=StartState(lane=1, position=0.0, speed=25.0),
    goal=Goal(900.0),
    checkpoints=(Checkpoint("A", 1, 110.0, 115.0),),
    restricted=(RestrictedRegion("R1", (2, 2), 160.0, 165.0),),
)


def all_frames_state(mission: Mission, inp: MonitorInput, command: Command, periods: int):
    """The automaton after reading every simulated frame, as the world steps it."""
    config, automaton = model_config(mission), MissionAutomaton.from_mission(mission)
    state = inp.mission_state
    row = np.array([[inp.x, inp.y, inp.heading, inp.speed, inp.fuel]])
    for f in range(periods * config.frames_per_step):
        row, _ = reference_frame(row, [[command.target_lane, command.target_speed]], config)
        x, y, _, v, fuel = row[0]
        lane = int(np.clip(np.ceil(y / 4.0 - 0.5), 0, mission.road.lanes - 1))
        state = automaton.step(state, Sample(inp.time + (f + 1) * config.frame_dt, x, lane, y, v,
                                             fuel=fuel))
    return automaton, state


def test_accepts_a_visit_of_a_checkpoint_shorter_than_one_period_of_travel():
    # A spans 5 m; at 25 m/s the successors are 25 m apart (x = 125, 150, ...).
    monitor = SuccessorSafeMonitor(SHORT, horizon=2, jit=False)
    inp = situation(SHORT, 100.0, 1)
    decision = monitor.decide(inp, Command(1, 25.0))
    automaton, world = all_frames_state(SHORT, inp, Command(1, 25.0), 2)
    assert automaton.visited(world) == frozenset({"A"})
    assert decision.accepted, decision.reason


def test_rejects_cutting_through_a_restricted_corner_between_two_successors():
    # Moving into lane 2 while passing R1 (5 m long) between x = 150 and 175.
    monitor = SuccessorSafeMonitor(SHORT, horizon=3, jit=False)
    inp = situation(SHORT, 150.0, 1)
    inp = dataclasses.replace(inp, mission_state=_visited_a(inp), visited=frozenset({"A"}))
    decision = monitor.decide(inp, Command(2, 25.0))
    automaton, world = all_frames_state(SHORT, inp, Command(2, 25.0), 3)
    assert automaton.violations(world) == ("restricted R1",)
    assert decision.violation is not None
    assert decision.violation.predicate == "restricted R1" and decision.violation.step == 1


def _visited_a(inp: MonitorInput) -> MissionState:
    automaton = MissionAutomaton.from_mission(SHORT)
    state = automaton.step(automaton.initial(), Sample(4.5, 112.0, 1, 4.0, 25.0))
    return automaton.step(state, Sample(inp.time, inp.x, 1, inp.y, inp.speed, fuel=inp.fuel))


# --- fail-safe ----------------------------------------------------------------------------


def test_rejects_as_input_when_the_other_vehicles_arrays_disagree_in_length(rtaa):
    broken = OtherVehicles(
        x=np.array([150.0, 170.0]), y=np.array([0.0]), vx=np.array([20.0, 20.0]),
        speed=np.array([20.0, 20.0]), heading=np.zeros(2), lane=np.zeros(2, dtype=int),
    )
    decision = rtaa.decide(situation(MISSION, 100.0, 0, broken), Command(0, 25.0))
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "input"


def test_rejects_as_input_a_mission_state_of_another_mission(rtaa):
    foreign = MissionState((0,), (0.0,))
    inp = dataclasses.replace(situation(MISSION, 100.0, 0), mission_state=foreign)
    decision = rtaa.decide(inp, Command(0, 25.0))
    assert decision.violation is not None and decision.violation.region == "input"


def test_rejects_infinite_fuel_even_when_only_checking_the_platform(platform_only):
    inp = dataclasses.replace(situation(MISSION, 100.0, 0), fuel=math.inf)
    decision = platform_only.decide(inp, Command(0, 25.0))
    assert decision.violation is not None and decision.violation.region == "input"


def test_current_state_monitor_rejects_once_the_checkpoint_is_already_missed():
    monitor = CurrentStateMonitor(MISSION)
    decision = monitor.decide(situation(MISSION, 380.0, 1), Command(0, 25.0))
    assert decision.violation is not None
    assert (decision.violation.predicate, decision.violation.step) == ("checkpoint A missed", 0)


# --- the monitor contract ---------------------------------------------------------------


@pytest.mark.parametrize("spec", sorted(p.name for p in SPECS.glob("*.mission")))
@pytest.mark.parametrize("name", ["rtaa", "platform-only", "current-state"])
def test_monitor_passes_the_monitor_checker_on_every_shipped_spec(name, spec):
    check_monitor(MONITORS[name], load_mission(SPECS / spec))


def test_compiled_kernel_decides_as_casadis_virtual_machine():
    mission = load_mission(SPECS / "adjacent_early.mission")
    compiled, interpreted = SuccessorSafeMonitor(mission), SuccessorSafeMonitor(mission, jit=False)
    for x, lane, others in [(150.0, 0, FREE), (100.0, 1, leader(125.0, 1, 12.0)),
                            (230.0, 1, FREE), (480.0, 1, leader(400.0, 2, 30.0))]:
        inp = situation(mission, x, lane, others, speed=22.0)
        for command in (Command(lane, 22.0), Command(min(lane + 1, 3), 25.0)):
            a, b = compiled.decide(inp, command), interpreted.decide(inp, command)
            assert (a.accepted, a.violation) == (b.accepted, b.violation)
            assert a.successors is not None and b.successors is not None
            np.testing.assert_allclose(a.successors, b.successors, rtol=0, atol=1e-9)


@pytest.mark.parametrize("traffic", ["nominal", "rss"])
def test_following_a_leader_that_worst_case_braking_rejects_is_accepted(traffic):
    inp = situation(MISSION, 100.0, 0, others=leader(140.0, 0, 25.0))
    command = Command(0, 25.0)
    worst = SuccessorSafeMonitor(MISSION, traffic="highway-env", jit=False).decide(inp, command)
    assert not worst.accepted and worst.violation is not None
    assert worst.violation.region == "S_p"
    assert SuccessorSafeMonitor(MISSION, traffic=traffic, jit=False).decide(inp, command).accepted
    assert NumpyReferenceMonitor(MISSION, traffic=traffic).decide(inp, command).accepted


# --- S_p between successors (issue 10's stopped car) ---------------------------------


@pytest.mark.parametrize("traffic", ["rss", "highway-env", "nominal"])
@pytest.mark.parametrize("ahead", [8.0, 10.0, 12.0])
def test_rejects_a_lane_change_into_a_stopped_car_between_two_successors(traffic, ahead):
    # Ego in lane 1 at 22 m/s, a car standing in lane 0 `ahead` m ahead (bumper to
    # bumper): the lane change overlaps it about 0.4 s later, long before successor 1.
    mission = load_mission(SPECS / "adjacent_early.mission")
    car = mission.vehicle.length
    stopped = OtherVehicles.from_rows([(100.0 + car + ahead, 0.0, 0.0, 0.0, 0.0, 0)])
    inp = situation(mission, 100.0, 1, others=stopped, speed=22.0)
    for judge in (SuccessorSafeMonitor(mission, traffic=traffic, jit=False),
                  NumpyReferenceMonitor(mission, traffic=traffic)):
        change = judge.decide(inp, Command(0, 22.0))
        assert not change.accepted and change.violation is not None
        assert change.violation.region == "S_p" and change.violation.step == 1
        if traffic != "highway-env":  # worst-case sets let the car drift into lane 1 too
            assert judge.decide(inp, Command(1, 22.0)).accepted


WITHOUT_REAR_RULE = dataclasses.replace(TRAFFIC_MODELS["rss"], follower_distance=False)
"""rss as it was before RSS's rear-vehicle rule (`TrafficBounds.follower_distance`)."""


@pytest.mark.parametrize("horizon", [1, 2, 4])
def test_rejects_a_cut_in_that_leaves_the_new_follower_no_room_to_stop(horizon):
    # bench/monitor_soundness.py --first-seed 1000 found it: the ego in lane 1 at 18 m/s
    # brakes to 0 into lane 0, 16.6 m ahead of a car at 16.6 m/s. The cut-in survives the
    # period it commits to, but the car, ≈ 10 m behind an ego at ≈ 3 m/s, needs ≈ 22 m to
    # stop at highway-env's 6 m/s²: at the next decision it is a follower in the ego's
    # lane, and it passed within 1.40 m of the ego (gap limit 1.5 m). Without the rear
    # rule the cut-in was accepted at H = 1.
    mission = load_mission(SPECS / "adjacent_early.mission")
    follower = OtherVehicles.from_rows([(100.0 - 16.6, 0.0, 16.57, 16.57, 0.0, 0)])
    inp = situation(mission, 100.0, 1, others=follower, speed=18.17)
    for judge in (SuccessorSafeMonitor(mission, horizon=horizon, jit=False),
                  NumpyReferenceMonitor(mission, horizon=horizon)):
        assert not judge.decide(inp, Command(0, 0.0)).accepted
        assert judge.decide(inp, Command(1, 18.17)).accepted  # staying in lane is fine
    before = SuccessorSafeMonitor(mission, horizon=horizon, traffic=WITHOUT_REAR_RULE,
                                  jit=False).decide(inp, Command(0, 0.0))
    assert before.accepted is (horizon == 1)


def test_a_follower_without_its_rss_distance_is_not_exempt():
    # The state after that cut-in (bench/monitor_soundness.py --first-seed 1000, step 13):
    # the ego at 3.1 m/s in lane 0, a car 10.2 m behind it at 11.8 m/s. Exempt (a
    # follower in the ego's lane), going on at 5.1 m/s was accepted; the car passed within
    # 1.40 m. It lacks its RSS distance (≈ 12 m), so rss bounds it.
    mission = load_mission(SPECS / "adjacent_early.mission")
    follower = OtherVehicles.from_rows([(100.0 - 10.2, 0.0, 11.76, 11.76, 0.0, 0)])
    slow = {"speed": 3.11, "target_speed": 3.11}  # just braked: the mission is on time
    inp = dataclasses.replace(situation(mission, 100.0, 0, others=follower), **slow)
    for traffic, accepted in ((WITHOUT_REAR_RULE, True), (TRAFFIC_MODELS["rss"], False)):
        for judge in (SuccessorSafeMonitor(mission, horizon=1, traffic=traffic, jit=False),
                      NumpyReferenceMonitor(mission, horizon=1, traffic=traffic)):
            assert judge.decide(inp, Command(0, 5.1)).accepted is accepted
    # A follower that keeps its distance stays exempt: the same car 40 m behind.
    far = OtherVehicles.from_rows([(100.0 - 40.0, 0.0, 11.76, 11.76, 0.0, 0)])
    inp = dataclasses.replace(situation(mission, 100.0, 0, others=far), **slow)
    assert SuccessorSafeMonitor(mission, horizon=1, jit=False).decide(
        inp, Command(0, 5.1)).accepted


# --- a predicted success ends the check ----------------------------------------------


def test_accepts_reaching_the_goal_in_time_although_later_successors_pass_the_budget():
    # 2 s from the goal with 3 s of the time budget left: successors 3 and 4 lie past
    # the budget, but the episode ends in success at the goal, before them.
    automaton = MissionAutomaton.from_mission(MISSION)
    y, visited = MISSION.road.lane_center(0), Sample(10.0, 330.0, 0, 0.0, 25.0)
    state = automaton.step(automaton.initial(), visited)
    x, time = 850.0, MISSION.budget.time - 3.0
    state = automaton.step(state, Sample(time, x, 0, y, 25.0, fuel=0.1))
    inp = MonitorInput(
        time=time, fuel=0.1, x=x, y=y, heading=0.0, speed=25.0, lane=0, target_lane=0,
        target_speed=25.0, others=FREE, visited=automaton.visited(state),
        goal_reached=False, mission_state=state,
    )
    assert inp.visited == {"A"}
    command = Command(0, 25.0)
    for judge in (SuccessorSafeMonitor(MISSION, jit=False),
                  SuccessorSafeMonitor(MISSION, jit=False, compiled_sm=False),
                  NumpyReferenceMonitor(MISSION)):
        assert judge.decide(inp, command).accepted
    # Crawling instead misses the goal and the budget: rejected.
    crawl = SuccessorSafeMonitor(MISSION, jit=False).decide(inp, Command(0, 2.0))
    assert not crawl.accepted and crawl.violation is not None
    assert crawl.violation.region == "S_m"
