"""Every registered monitor rejects malformed input with an "input" violation
and never raises (`rtaa.monitor.validate`, strategies of `rtaa.testing`)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtaa.assurance import AssuranceLoop
from rtaa.fallback import make_fallback
from rtaa.model.command import Command
from rtaa.monitor.base import make_monitor, registered
from rtaa.monitor.validate import input_problem
from rtaa.spec.compile import load_mission
from rtaa.testing import MALFORMED_KINDS, commands, malformed_decisions, monitor_inputs
from rtaa.testing.malformed import malformed

pytestmark = pytest.mark.compile

MISSION = load_mission(Path(__file__).resolve().parent.parent / "specs" / "adjacent_early.mission")
GUARDING = sorted(name for name in registered() if name != "none")


@pytest.fixture(scope="module", params=GUARDING)
def monitor(request: pytest.FixtureRequest):
    return make_monitor(request.param, MISSION)


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=malformed_decisions(MISSION))
def test_malformed_input_is_rejected_as_input_never_raised(monitor, case) -> None:
    inp, u, kind = case
    monitor.reset()
    decision = monitor.decide(inp, u)
    assert not decision.accepted, kind
    assert decision.violation is not None and decision.violation.region == "input", kind
    assert decision.replacement is None, kind  # a monitor only judges
    # ... and the assurance loop around it runs a finite command on the road.
    step = AssuranceLoop(monitor, make_fallback("conservative", MISSION), 10.0).step(inp, u)
    assert isinstance(step.command, Command) and isinstance(step.command.target_lane, int)
    assert 0 <= step.command.target_lane < MISSION.road.lanes, kind
    assert step.command.is_finite(), kind


@settings(max_examples=3, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(inp=monitor_inputs(MISSION, max_vehicles=3), u=commands(MISSION))
def test_every_kind_of_malformed_input_is_rejected_by_every_monitor(inp, u) -> None:
    # Every kind on the same drawn decision: the class, not one example of it.
    for kind in MALFORMED_KINDS:
        bad_inp, bad_u = malformed(kind, inp, u, MISSION)
        assert input_problem(bad_inp, bad_u, MISSION) is not None, kind
        for name in GUARDING:
            decision = make_monitor(name, MISSION).decide(bad_inp, bad_u)
            assert not decision.accepted and decision.violation is not None, (name, kind)
            assert decision.violation.region == "input", (name, kind)


@given(inp=monitor_inputs(MISSION), u=commands(MISSION))
def test_well_formed_input_passes_the_validation(inp, u) -> None:
    assert input_problem(inp, u, MISSION) is None


def test_decide_none_rejects_in_every_monitor() -> None:
    for name in GUARDING:
        decision = make_monitor(name, MISSION).decide(None, Command(1, 20.0))  # type: ignore[arg-type]
        assert not decision.accepted and decision.violation is not None
        assert decision.violation.region == "input"


@settings(max_examples=20)
@given(case=malformed_decisions(MISSION))
def test_no_assurance_accepts_anything_without_raising(case) -> None:
    inp, u, kind = case
    assert make_monitor("none", MISSION).decide(inp, u).accepted, kind


def test_commands_one_past_the_last_lane_are_malformed() -> None:
    assert input_problem(None, Command(MISSION.road.lanes, 20.0), MISSION) is not None
    assert st  # the strategies module is the one users get
