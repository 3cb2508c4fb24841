"""The platform-level baselines: no assurance and Simplex; what none of them can detect."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

import rtaa.monitor.orca
import rtaa.monitor.successor  # noqa: F401 (registers "platform-only")
from rtaa.assurance import AssuranceLoop
from rtaa.fallback import make_fallback
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import make_monitor
from rtaa.monitor.baselines import SimplexMonitor, SimplexThresholds, platform_margins
from rtaa.monitor.monitor_checker import same_decision
from rtaa.spec.mission import Goal, Mission, PlatformLimits, Road, StartState
from rtaa.testing import missions

pytestmark = pytest.mark.compile

MISSION = Mission(
    "baselines",
    Road(lanes=3, length=2000.0, speed_limit=30.0),
    StartState(lane=1, position=0.0, speed=25.0),
    Goal(1900.0),
    platform=PlatformLimits(gap=5.0, ttc=1.5, road_margin=0.5),
)
KEEP = Command(1, 25.0)


def _ego(headway: float | None = None, leader_speed: float = 25.0, speed: float = 25.0,
         y: float = 4.0, time: float = 3.0) -> MonitorInput:
    """The ego at x = 100 in lane 1; optionally a leader `headway` m ahead (bumper to bumper)."""
    rows = [] if headway is None else [(105.0 + headway, 4.0, leader_speed, leader_speed, 0.0, 1)]
    return MonitorInput(
        time=time, fuel=0.1, x=100.0, y=y, heading=0.0, speed=speed, lane=round(y / 4.0),
        target_lane=round(y / 4.0), target_speed=speed, others=OtherVehicles.from_rows(rows),
        visited=frozenset(), goal_reached=False,
    )


FREE = _ego()
CLOSING = _ego(headway=10.0, leader_speed=15.0)  # TTC 1 s < 1.5 s + 1 s
CLEAR = _ego(headway=100.0)  # every margin inside the recovery envelope


# --- no assurance ---------------------------------------------------------------


def test_no_assurance_accepts_even_a_command_into_a_slower_leader():
    decision = make_monitor("none", MISSION).decide(CLOSING, KEEP)
    assert decision.accepted and decision.replacement is None


def test_no_assurance_accepts_non_finite_input_being_exempt_from_fail_safe_by_definition():
    nan_input = dataclasses.replace(FREE, speed=math.nan)
    assert make_monitor("none", MISSION).decide(nan_input, Command(1, math.nan)).accepted


# --- Simplex ---------------------------------------------------------------------


def test_simplex_margins_are_the_current_states_distances_to_the_platform_limits():
    margins = platform_margins(CLOSING, MISSION)
    assert margins == pytest.approx({"gap": 10.0 - 5.0, "ttc": 1.0 - 1.5, "road_margin": 5.0 - 0.5})


def test_simplex_lets_the_planner_drive_while_the_state_is_far_from_the_limits():
    simplex = make_monitor("simplex", MISSION)
    assert simplex.decide(FREE, KEEP).accepted
    assert simplex.mode == "planner"


def test_simplex_switches_to_the_safety_controller_inside_the_switching_margin():
    simplex = make_monitor("simplex", MISSION)
    decision = simplex.decide(CLOSING, KEEP)
    assert not decision.accepted
    assert simplex.mode == "safety"
    assert decision.violation is not None
    assert (decision.violation.predicate, decision.violation.margin) == ("ttc", pytest.approx(-1.5))
    assert decision.replacement is None  # Simplex only judges


def test_simplex_safety_controller_is_the_loops_fallback_run_unverified():
    conservative = make_fallback("conservative", MISSION)
    loop = AssuranceLoop(make_monitor("simplex", MISSION), make_fallback("conservative", MISSION))
    step = loop.step(CLOSING, KEEP)
    assert not step.decision.accepted and step.source == "fallback" and not step.emergency
    assert step.command == conservative.command(CLOSING) != KEEP
    assert step.verified is None  # Simplex does not predict: nothing checks the plan


def test_simplex_switches_before_the_platform_limit_itself_is_reached():
    # TTC 2 s is inside S_p (≥ 1.5 s) but below the switching threshold 2.5 s.
    simplex = make_monitor("simplex", MISSION)
    assert not simplex.decide(_ego(headway=20.0, leader_speed=15.0), KEEP).accepted


def test_simplex_returns_to_the_planner_only_after_the_dwell_time_in_the_recovery_envelope():
    simplex = make_monitor("simplex", MISSION)  # dwell 2 s at 1 s periods: 3 decisions
    assert simplex.dwell_decisions == 3
    simplex.decide(CLOSING, KEEP)
    accepted = [simplex.decide(CLEAR, KEEP).accepted for _ in range(4)]
    assert accepted == [False, False, True, True]


def test_simplex_restarts_the_dwell_when_the_state_leaves_the_recovery_envelope():
    # Headway 8 m at equal speed: inside the switching envelope (gap ≥ 5 + 2 m) yet
    # short of the recovery envelope (gap ≥ 5 + 5 m).
    between = _ego(headway=8.0)
    simplex = make_monitor("simplex", MISSION)
    simplex.decide(CLOSING, KEEP)
    trail = [CLEAR, CLEAR, between, CLEAR, CLEAR, CLEAR]
    accepted = [simplex.decide(inp, KEEP).accepted for inp in trail]
    assert accepted == [False, False, False, False, False, True]


def test_simplex_stays_with_the_planner_between_the_two_envelopes():
    simplex = make_monitor("simplex", MISSION)
    assert simplex.decide(_ego(headway=8.0), KEEP).accepted


def test_simplex_reset_gives_control_back_to_the_planner():
    simplex = make_monitor("simplex", MISSION)
    simplex.decide(CLOSING, KEEP)
    simplex.reset()
    assert simplex.mode == "planner"
    assert simplex.decide(CLEAR, KEEP).accepted


def test_simplex_rejects_non_finite_input_and_the_loop_runs_the_emergency_law():
    simplex = make_monitor("simplex", MISSION)
    broken = dataclasses.replace(FREE, x=math.nan)
    decision = simplex.decide(broken, KEEP)
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "input"
    assert simplex.mode == "safety"
    step = AssuranceLoop(simplex, make_fallback("conservative", MISSION)).step(broken, KEEP)
    assert step.emergency and step.cause == "non-finite input"
    assert step.command == Command(1, 0.0)


def test_simplex_thresholds_refuse_a_recovery_envelope_looser_than_the_switching_one():
    with pytest.raises(ValueError, match="recover_gap"):
        SimplexThresholds(switch_gap=6.0, recover_gap=3.0)
    with pytest.raises(TypeError):
        SimplexMonitor(MISSION, switch_gab=1.0)


def test_simplex_dwell_counts_decisions_of_the_missions_decision_period():
    faster = dataclasses.replace(MISSION.monitor, step=0.4)
    shorter = dataclasses.replace(MISSION, monitor=faster)
    assert SimplexMonitor(shorter, dwell=2.0).dwell_decisions == 6  # 5 periods of 0.4 s
    assert SimplexMonitor(MISSION, dwell=0.0).dwell_decisions == 1


# --- (d) platform-level baselines cannot see mission faults --------------------------
# "platform-only" (rtaa.monitor.successor) is a platform-level baseline too.


@st.composite
def _physical_states(draw: st.DrawFn, mission: Mission) -> tuple[dict, Command]:
    """Ego and traffic near the ego (no mission progress), and a nominal command."""
    road = mission.road
    lane = draw(st.integers(0, road.lanes - 1))
    x = draw(st.floats(0.0, road.length))
    speed = draw(st.floats(0.0, road.speed_limit + 5))
    rows = draw(st.lists(st.tuples(
        st.floats(-40.0, 80.0), st.integers(0, road.lanes - 1), st.floats(-1.0, 1.0),
        st.floats(0.0, 35.0)), max_size=4))
    others = OtherVehicles.from_rows(
        [(x + dx, road.lane_center(k) + dy, v, v, 0.0, k) for dx, k, dy, v in rows]
    )
    physical = dict(
        x=x, y=road.lane_center(lane) + draw(st.floats(-1.0, 1.0)),
        heading=draw(st.floats(-0.1, 0.1)), speed=speed, lane=lane, target_lane=lane,
        target_speed=speed, others=others,
    )
    u_nom = Command(draw(st.integers(-1, road.lanes)), draw(st.floats(0.0, road.speed_limit + 5)))
    return physical, u_nom


@st.composite
def _progress(draw: st.DrawFn, mission: Mission) -> dict:
    """Mission progress z_t: time, fuel, visited checkpoints, goal, automaton state."""
    names = [c.name for c in mission.checkpoints]
    return dict(
        time=draw(st.floats(0.0, 200.0)),
        fuel=draw(st.floats(0.0, 5.0)),
        visited=frozenset(draw(st.lists(st.sampled_from(names), unique=True))),
        goal_reached=draw(st.booleans()),
        mission_state=draw(st.none() | st.tuples(st.integers(0, 5), st.integers(0, 5))),
    )


@st.composite
def _episodes_differing_only_in_progress(draw: st.DrawFn):
    mission = draw(missions())
    limits = PlatformLimits(draw(st.sampled_from([0.0, 5.0])), draw(st.sampled_from([0.0, 1.5])),
                            draw(st.sampled_from([0.0, 0.5])))
    mission = dataclasses.replace(mission, platform=limits)
    steps = draw(st.lists(_physical_states(mission), min_size=1, max_size=6))
    first = [(MonitorInput(**p, **draw(_progress(mission))), u) for p, u in steps]
    second = [(MonitorInput(**p, **draw(_progress(mission))), u) for p, u in steps]
    return mission, first, second


@pytest.mark.parametrize("name", ["none", "simplex", "orca", "platform-only"])
@given(case=_episodes_differing_only_in_progress())
def test_platform_baseline_decides_the_same_whatever_the_mission_progress(name, case):
    mission, first, second = case
    one, other = make_monitor(name, mission), make_monitor(name, mission)
    for (inp_a, u_a), (inp_b, u_b) in zip(first, second, strict=True):
        a, b = one.decide(inp_a, u_a), other.decide(inp_b, u_b)
        # Predicted successors carry the fuel used, which is progress: compare the verdicts.
        a, b = dataclasses.replace(a, successors=None), dataclasses.replace(b, successors=None)
        assert same_decision(a, b), f"{a.reason} → {a.replacement} vs {b.reason} → {b.replacement}"


@given(case=_episodes_differing_only_in_progress())
def test_no_assurance_never_rejects(case):
    mission, episode, _ = case
    monitor = make_monitor("none", mission)
    assert all(monitor.decide(inp, u).accepted for inp, u in episode)
