"""`Monitor.check_plan`: a fallback's plan judged with the monitor's own S_p ∩ S_m.

A held plan is judged exactly as `decide` judges the command; a plan of
different commands is judged as the numpy twin judges it (the world's
frame-by-frame execution, `tests/test_env_plan.py`), with the compiled S_m and
the Python automaton agreeing; monitors that do not predict return None.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from branches import ran, requires
from hypothesis import event, given
from hypothesis import strategies as st
from shared import SPECS
from twins import assert_judged_alike

from rtaa.model.command import Command, CommandPlan
from rtaa.monitor.base import Decision, make_monitor
from rtaa.monitor.monitor_checker import same_decision
from rtaa.monitor.numpy_reference import NumpyReferenceMonitor
from rtaa.monitor.successor import PlatformOnlyMonitor, SuccessorSafeMonitor
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission
from rtaa.testing.missions import missions
from rtaa.testing.monitor import command_plans, commands, monitor_inputs

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]
MISSIONS = st.sampled_from(SHIPPED) | missions()

_monitors: dict[tuple[int, str, bool], SuccessorSafeMonitor] = {}


def monitor(kind: type[SuccessorSafeMonitor], mission: Mission, compiled_sm: bool = True):
    """One monitor per (mission, kind, S_m path), on CasADi's virtual machine."""
    key = (id(mission), kind.__name__, compiled_sm)
    if key not in _monitors or _monitors[key].mission is not mission:
        _monitors[key] = kind(mission, jit=False, compiled_sm=compiled_sm, traffic="nominal")
    return _monitors[key]


def untimed(decision: Decision) -> Decision:
    return dataclasses.replace(decision, elapsed=0.0)


@requires("rejected")
@given(data=st.data())
def test_a_held_plan_is_judged_exactly_as_decide_judges_its_command(data):
    mission = data.draw(MISSIONS)
    inp, u = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    for kind in (SuccessorSafeMonitor, PlatformOnlyMonitor):
        judge = monitor(kind, mission)
        decided = judge.decide(inp, u)
        event(f"{kind.name}: {'accepted' if decided.accepted else 'rejected'}")
        ran("accepted" if decided.accepted else "rejected")
        checked = judge.check_plan(inp, CommandPlan.held(u))
        # A plan repeating u, in any step length, is the same held command.
        repeated = judge.check_plan(inp, CommandPlan((u, u, u), data.draw(st.integers(1, 20))))
        assert same_decision(untimed(decided), untimed(checked))
        assert same_decision(untimed(decided), untimed(repeated))


@requires("accepted", "rejected")
@given(data=st.data())
def test_a_plan_is_judged_as_the_numpy_twin_executes_and_judges_it(data):
    mission = data.draw(MISSIONS)
    inp, plan = data.draw(monitor_inputs(mission)), data.draw(command_plans(mission))
    compiled = monitor(SuccessorSafeMonitor, mission).check_plan(inp, plan)
    reference = NumpyReferenceMonitor(mission, traffic="nominal").check_plan(inp, plan)
    event(f"{'accepted' if compiled.accepted else 'rejected'}"
          f"{'' if compiled.violation is None else ' in ' + compiled.violation.region}")
    ran("accepted" if compiled.accepted else "rejected")
    # As for decide: near standstill the steering law (gain L/2v) magnifies rounding;
    # a plan's speed steps reach low speeds more often than a held command (1.3e-3 m
    # seen at 4 m/s after 4 s), hence 5e-3 here.
    assert_judged_alike(compiled, reference, atol=5e-3)


@requires("rejected in S_m")
@given(data=st.data())
def test_compiled_s_m_and_the_python_automaton_check_plans_alike(data):
    mission = data.draw(MISSIONS)
    inp, plan = data.draw(monitor_inputs(mission)), data.draw(command_plans(mission))
    fast = monitor(SuccessorSafeMonitor, mission).check_plan(inp, plan)
    slow = monitor(SuccessorSafeMonitor, mission, compiled_sm=False).check_plan(inp, plan)
    ran("rejected in S_m" if fast.violation and fast.violation.region == "S_m" else "other")
    assert same_decision(untimed(fast), untimed(slow))


def test_a_plan_is_judged_on_what_it_does_not_on_its_first_command():
    mission = SHIPPED[0]  # adjacent_early: checkpoint A on lane 0 from 200 m to 260 m
    judge = monitor(SuccessorSafeMonitor, mission)
    inp = _free_input(mission, x=210.0, lane=1)  # inside A's stretch, one lane off
    back, stay = Command(0, 22.0), Command(1, 22.0)
    assert judge.check_plan(inp, CommandPlan.held(back)).accepted
    assert not judge.check_plan(inp, CommandPlan.held(stay)).accepted
    # Head for A, then give up after 0.2 s: A is missed although the first command is back.
    gives_up = judge.check_plan(inp, CommandPlan((back, stay), 3))
    assert not gives_up.accepted and gives_up.nominal == back
    assert gives_up.violation is not None and gives_up.violation.predicate == "checkpoint A missed"
    # Hesitate 0.2 s, then head for A: admissible although the first command alone is not.
    assert judge.check_plan(inp, CommandPlan((stay, back), 3)).accepted


def test_a_plan_with_a_non_finite_speed_anywhere_is_rejected_as_input():
    mission = SHIPPED[0]
    judge = monitor(SuccessorSafeMonitor, mission)
    inp = _free_input(mission, x=100.0, lane=1)
    plan = CommandPlan((Command(1, 20.0), Command(1, 20.0), Command(1, math.nan)), 5)
    decision = judge.check_plan(inp, plan)
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "input"


def test_monitors_that_do_not_predict_do_not_check_plans():
    mission = SHIPPED[0]
    inp = _free_input(mission, x=100.0, lane=1)
    for name in ("none", "simplex", "orca", "current-state"):
        assert make_monitor(name, mission).check_plan(inp, CommandPlan.held(Command(1, 20.0))) \
            is None


def _free_input(mission: Mission, x: float, lane: int):
    """The ego alone on the road at x in `lane`, at 22 m/s, with the progress of a drive
    there in its lane (the automaton stepped from the start)."""
    from rtaa.model.state import MonitorInput, OtherVehicles
    from rtaa.spec.automaton import MissionAutomaton
    from rtaa.spec.formula import Sample

    automaton = MissionAutomaton.from_mission(mission)
    state = automaton.initial()
    y = mission.road.lane_center(lane)
    for position in np.linspace(mission.start.position, x, 8):
        sample = Sample(time=position / 22.0, position=float(position), lane=lane, y=y,
                        speed=22.0, fuel=position * 1e-4)
        state = automaton.step(state, sample)
    return MonitorInput(
        time=x / 22.0, fuel=x * 1e-4, x=x, y=y, heading=0.0, speed=22.0, lane=lane,
        target_lane=lane, target_speed=22.0, others=OtherVehicles.from_rows([]),
        visited=frozenset(automaton.visited(state)), goal_reached=False, mission_state=state,
    )
