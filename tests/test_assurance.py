"""The assurance loop (`rtaa.assurance`): judge → fallback → verify → or the emergency law.

Properties on random missions and states (`rtaa.testing`): the loop always gives
a finite command on the road and never raises; NaN/inf input, a deadline of 0
and a fallback that raises each give the emergency law with that cause; what
runs after a rejection passes the monitor's own `check_plan` or is the emergency
law. Then the loop's order of business, on hand-made situations.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import pytest
from branches import ran, requires
from hypothesis import event, given
from hypothesis import strategies as st
from shared import SPECS

from rtaa.assurance import AssuranceLoop, AssuredStep
from rtaa.fallback import (
    FALLBACKS,
    EmergencyLaw,
    Fallback,
    FallbackResult,
    make_fallback,
    register_fallback,
)
from rtaa.model.command import Command, CommandPlan
from rtaa.model.platform import lane_index
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Monitor, make_monitor
from rtaa.monitor.successor import PlatformOnlyMonitor, SuccessorSafeMonitor
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import load_mission
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission
from rtaa.testing.missions import missions
from rtaa.testing.monitor import commands, monitor_inputs

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]
MISSIONS = st.sampled_from(SHIPPED) | missions()
MONITOR_NAMES = ("rtaa", "platform-only", "current-state", "simplex", "orca", "none")


class RaisingFallback(Fallback):
    """A fallback whose solver blows up."""

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """Raise."""
        raise RuntimeError("solver exploded")


class FailingFallback(Fallback):
    """A fallback whose solver reports failure (status emergency) with its own cause."""

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """The stop command, as a failed solve returns it."""
        return FallbackResult(Command(0, 0.0), status="emergency", cause="solver failed: test")


class OffRoadFallback(Fallback):
    """A fallback that plans into a lane the road does not have."""

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """Lane −1, then lane 9."""
        plan = CommandPlan((Command(-1, 20.0), Command(9, 20.0)), 3)
        return FallbackResult(plan.first, plan=plan)


class LaneOptionsFallback(Fallback):
    """A planning fallback: hold the current lane (primary), then plans into each
    neighbouring lane (alternatives), each 5 commands of 0.2 s easing to 0.8 of the
    current speed."""

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """The three lane plans, the current lane first."""
        road = self.mission.road
        here = int(lane_index(inp.y, road.lane_width, road.lanes))
        options = [here] + [lane for lane in (here - 1, here + 1) if 0 <= lane < road.lanes]
        results = []
        for lane in options:
            speeds = [inp.speed * (1 - 0.04 * (j + 1)) for j in range(5)]
            plan = CommandPlan(tuple(Command(lane, s) for s in speeds), 3)
            results.append(FallbackResult(plan.first, plan=plan, cost=float(lane != here)))
        return dataclasses.replace(results[0], alternatives=tuple(results[1:]))


@pytest.fixture(scope="module")
def test_fallbacks() -> Iterator[None]:
    """The test fallbacks, registered for this module's tests and removed after them."""
    before = dict(FALLBACKS)
    register_fallback("test-raising")(RaisingFallback)
    register_fallback("test-failing")(FailingFallback)
    register_fallback("test-lanes")(LaneOptionsFallback)
    register_fallback("test-off-road")(OffRoadFallback)
    yield
    FALLBACKS.clear()
    FALLBACKS.update(before)


_monitors: dict[tuple[int, str], Monitor] = {}


def monitor(name: str, mission: Mission) -> Monitor:
    """One monitor per (mission, name); predicting ones on CasADi's virtual machine
    with the nominal traffic model (which accepts often enough to verify plans)."""
    key = (id(mission), name)
    if key not in _monitors or _monitors[key].mission is not mission:
        if name in ("rtaa", "platform-only"):
            kind = SuccessorSafeMonitor if name == "rtaa" else PlatformOnlyMonitor
            _monitors[key] = kind(mission, jit=False, traffic="nominal")
        else:
            _monitors[key] = make_monitor(name, mission)
        _monitors[key].reset()
    return _monitors[key]


def on_the_road(step: AssuredStep, mission: Mission) -> bool:
    commands = step.executed.commands if isinstance(step.executed, CommandPlan) else (
        step.executed,)
    return all(c.is_finite() and 0 <= c.target_lane < mission.road.lanes for c in commands)


# --- properties --------------------------------------------------------------------


@requires("emergency", "no emergency")
@given(data=st.data())
def test_on_any_input_the_loop_gives_a_finite_command_on_the_road_and_never_raises(data):
    mission = data.draw(MISSIONS)
    broken = data.draw(st.booleans())
    inp = data.draw(monitor_inputs(mission, non_finite=broken))
    u_nom = data.draw(commands(mission, non_finite=data.draw(st.booleans())))
    name = data.draw(st.sampled_from(MONITOR_NAMES))
    loop = AssuranceLoop(monitor(name, mission), make_fallback("conservative", mission))
    step = loop.step(inp, u_nom)
    event(f"{name}: {step.source}")
    ran("emergency" if step.emergency else "no emergency")
    assert isinstance(step, AssuredStep)
    assert on_the_road(step, mission)
    assert step.emergency == (step.source == "emergency") == (step.cause is not None)


@given(data=st.data())
def test_non_finite_input_gives_the_emergency_law_with_that_cause(data):
    mission = data.draw(MISSIONS)
    inp = data.draw(monitor_inputs(mission, non_finite=True))
    name = data.draw(st.sampled_from(MONITOR_NAMES))
    loop = AssuranceLoop(monitor(name, mission), make_fallback("conservative", mission))
    step = loop.step(inp, data.draw(commands(mission)))
    assert step.emergency and step.cause == "non-finite input"
    assert step.executed == EmergencyLaw(mission).command(inp)


@requires("rejected")
@given(data=st.data())
def test_a_deadline_of_zero_gives_the_emergency_law_on_every_rejection(data):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    loop = AssuranceLoop(monitor("rtaa", mission), make_fallback("conservative", mission), 0.0)
    step = loop.step(inp, u_nom)
    ran("rejected" if not step.decision.accepted else "accepted")
    if step.decision.accepted:
        assert step.executed == u_nom and not step.emergency
        return
    assert step.emergency and step.cause is not None
    assert step.cause.startswith("deadline 0 ms overrun (took ") and step.cause.endswith(" ms)")
    assert step.executed == EmergencyLaw(mission).command(inp)
    assert step.fallback is not None and step.solve_time > 0


@requires("rejected")
@given(data=st.data())
def test_a_fallback_that_raises_gives_the_emergency_law_with_the_exception_as_cause(
    data, test_fallbacks
):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    name = data.draw(st.sampled_from(("rtaa", "simplex", "current-state")))
    loop = AssuranceLoop(monitor(name, mission), make_fallback("test-raising", mission))
    step = loop.step(inp, u_nom)
    event(f"{name}: {'accepted' if step.decision.accepted else 'rejected'}")
    if step.decision.accepted:
        assert not step.emergency
        return
    ran("rejected")
    assert step.emergency and step.cause == "fallback raised: RuntimeError: solver exploded"
    assert step.executed == EmergencyLaw(mission).command(inp)
    assert step.kind == "test-raising" and step.fallback is None


@requires("rejected")
@given(data=st.data())
def test_what_runs_after_a_rejection_passes_the_monitors_check_or_is_the_emergency_law(
    data, test_fallbacks
):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    judge = monitor(data.draw(st.sampled_from(("rtaa", "platform-only"))), mission)
    kind = data.draw(st.sampled_from(("conservative", "test-lanes")))
    fallback = make_fallback(kind, mission, traffic="nominal")
    # A generous deadline: overruns are their own test, not a load-dependent outcome here.
    step = AssuranceLoop(judge, fallback, deadline=10.0).step(inp, u_nom)
    if step.decision.accepted:
        event("accepted")
        return
    ran("rejected")
    if step.emergency:
        event(f"{kind}: emergency")
        assert step.executed == EmergencyLaw(mission).command(inp)
        assert step.verified is False and step.verification is not None
        assert not step.verification.accepted
        return
    alternative = step.fallback is not None and step.fallback.cost > 0
    event(f"{kind}: verified {'alternative' if alternative else 'primary'}")
    executed = step.executed
    plan = executed if isinstance(executed, CommandPlan) else CommandPlan.held(executed)
    check = judge.check_plan(inp, plan)
    assert check is not None and check.accepted
    assert step.verified is True and step.verification is not None and step.verification.accepted


# --- the loop's order of business -------------------------------------------------------

MISSION = SHIPPED[0]  # adjacent_early: checkpoint A on lane 0 from 200 m to 260 m


def _drive_to(x: float, lane: int, others: OtherVehicles | None = None) -> MonitorInput:
    """The ego at x in `lane` at 22 m/s after a drive there in that lane."""
    automaton = MissionAutomaton.from_mission(MISSION)
    state = automaton.initial()
    y = MISSION.road.lane_center(lane)
    for position in (0.0, x / 4, x / 2, 3 * x / 4, x):
        state = automaton.step(state, Sample(time=position / 22.0, position=position, lane=lane,
                                             y=y, speed=22.0, fuel=position * 1e-4))
    return MonitorInput(
        time=x / 22.0, fuel=x * 1e-4, x=x, y=y, heading=0.0, speed=22.0, lane=lane,
        target_lane=lane, target_speed=22.0,
        others=others if others is not None else OtherVehicles.from_rows([]),
        visited=frozenset(automaton.visited(state)), goal_reached=False, mission_state=state,
    )


def test_an_accepted_command_runs_as_is():
    loop = AssuranceLoop(monitor("rtaa", MISSION), make_fallback("conservative", MISSION))
    step = loop.step(_drive_to(100.0, 0), Command(0, 22.0))
    assert step.decision.accepted and step.executed == Command(0, 22.0)
    assert (step.source, step.fallback, step.verification, step.verified) == (
        "nominal", None, None, None)


def test_the_first_plan_that_passes_runs_the_alternatives_in_order(test_fallbacks):
    # Inside A's stretch one lane off: staying in lane 1 (the primary plan) misses A;
    # the first alternative, into lane 0, passes.
    inp = _drive_to(210.0, 1)
    loop = AssuranceLoop(monitor("rtaa", MISSION), make_fallback("test-lanes", MISSION))
    step = loop.step(inp, Command(1, 22.0))
    assert not step.decision.accepted and not step.emergency
    assert step.source == "fallback" and step.verified is True
    assert isinstance(step.executed, CommandPlan)
    assert {c.target_lane for c in step.executed.commands} == {0}
    assert step.fallback is not None and step.fallback.plan is step.executed
    assert step.command == step.executed.first


def test_no_plan_passing_gives_the_emergency_law_with_the_primary_plans_violation():
    # 7 m (bumper to bumper) behind a leader at 5 m/s, at 22 m/s: the conservative law
    # brakes, but not enough for the gap at k = 1; no plan passes.
    leader = OtherVehicles.from_rows([(112.0, 4.0, 5.0, 5.0, 0.0, 1)])
    inp = _drive_to(100.0, 1, leader)
    loop = AssuranceLoop(monitor("rtaa", MISSION), make_fallback("conservative", MISSION))
    step = loop.step(inp, Command(1, 22.0))
    assert not step.decision.accepted and step.emergency and step.verified is False
    assert step.verification is not None and step.verification.violation is not None
    assert step.cause == f"plan rejected: {step.verification.violation}"
    assert step.executed == EmergencyLaw(MISSION).command(inp)


def test_a_fallback_reporting_failure_gives_the_emergency_law_with_its_cause(test_fallbacks):
    loop = AssuranceLoop(monitor("rtaa", MISSION), make_fallback("test-failing", MISSION))
    inp = _drive_to(210.0, 1)
    step = loop.step(inp, Command(1, 22.0))
    assert step.emergency and step.cause == "solver failed: test"
    assert step.fallback is not None and step.fallback.status == "emergency"
    assert step.executed == EmergencyLaw(MISSION).command(inp)


def test_a_fallback_planning_off_the_road_gives_the_emergency_law(test_fallbacks):
    # Rejected by rtaa (A would be missed) and by Simplex (a leader too close), which
    # checks no plan: the loop refuses the plan either way.
    leader = OtherVehicles.from_rows([(225.0, 4.0, 15.0, 15.0, 0.0, 1)])
    inp = _drive_to(210.0, 1, leader)
    for name in ("rtaa", "simplex"):
        loop = AssuranceLoop(monitor(name, MISSION), make_fallback("test-off-road", MISSION))
        loop.reset()
        step = loop.step(inp, Command(1, 22.0))
        assert not step.decision.accepted
        assert step.emergency and step.cause == "fallback returned no finite command on the road"
        assert step.executed == EmergencyLaw(MISSION).command(inp)


def test_a_monitor_that_does_not_predict_runs_the_fallback_unverified():
    leader = OtherVehicles.from_rows([(110.0, 4.0, 15.0, 15.0, 0.0, 1)])
    inp = _drive_to(100.0, 1, leader)
    fallback = make_fallback("conservative", MISSION)
    step = AssuranceLoop(make_monitor("simplex", MISSION), fallback).step(inp, Command(1, 22.0))
    assert not step.decision.accepted and not step.emergency
    assert step.verified is None and step.verification is None
    assert step.executed == fallback.command(inp)


def test_the_loop_takes_its_deadline_from_the_mission_and_resets_both_parts():
    class Counting(LaneOptionsFallback):
        resets = 0

        def reset(self) -> None:
            type(self).resets += 1

    judge = make_monitor("simplex", MISSION)
    loop = AssuranceLoop(judge, Counting(MISSION))
    assert loop.deadline == MISSION.fallback.deadline == 0.02
    leader = OtherVehicles.from_rows([(110.0, 4.0, 15.0, 15.0, 0.0, 1)])
    loop.step(_drive_to(100.0, 1, leader), Command(1, 22.0))
    assert judge.mode == "safety"
    loop.reset()
    assert judge.mode == "planner" and Counting.resets == 1


def test_a_monitor_that_raises_is_a_rejection_and_the_loop_still_answers():
    class Broken(Monitor):
        """A monitor that cannot judge."""

        def decide(self, inp, u_nom):
            raise ZeroDivisionError("no judge")

    inp = _drive_to(100.0, 1)
    step = AssuranceLoop(Broken(MISSION), make_fallback("conservative", MISSION)).step(
        inp, Command(1, 22.0))
    assert not step.decision.accepted and step.decision.violation is not None
    assert "ZeroDivisionError: no judge" in step.decision.violation.predicate
    assert step.source == "fallback" and step.verified is None  # Broken does not predict
    assert math.isfinite(step.command.target_speed)


def test_a_plan_check_that_raises_gives_the_emergency_law_with_the_error_as_cause():
    class Jumpy(SuccessorSafeMonitor):
        """A predicting monitor whose plan check blows up."""

        def check_plan(self, inp, plan):
            raise IndexError("no plans today")

    judge = Jumpy(MISSION, jit=False, traffic="nominal")
    inp = _drive_to(210.0, 1)
    step = AssuranceLoop(judge, make_fallback("conservative", MISSION)).step(inp, Command(1, 22.0))
    assert not step.decision.accepted and step.emergency
    assert step.cause == "assurance loop raised: IndexError: no plans today"
    assert step.executed == EmergencyLaw(MISSION).command(inp)
