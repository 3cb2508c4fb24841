"""Every registered monitor passes `check_monitor` on every shipped mission."""

from __future__ import annotations

import dataclasses
import math

import pytest
from shared import SPEC_FILES

import rtaa.monitor.baselines
import rtaa.monitor.orca
import rtaa.monitor.successor
from rtaa.errors import MonitorCheckError
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import MONITORS, Decision, Monitor, Violation, register_monitor
from rtaa.monitor.monitor_checker import check_monitor
from rtaa.spec.compile import load_mission

MISSIONS = {path.stem: load_mission(path) for path in SPEC_FILES}
# Importing the modules registers their monitors.
SHIPPED = (rtaa.monitor.baselines, rtaa.monitor.orca, rtaa.monitor.successor)


def test_the_shipped_missions_and_baselines_are_found():
    assert len(MISSIONS) >= 3
    assert {"none", "simplex", "orca", "rtaa", "platform-only", "current-state"} <= set(MONITORS)


@pytest.mark.parametrize("mission", sorted(MISSIONS))
@pytest.mark.parametrize("name", sorted(MONITORS))
def test_registered_monitor_passes_the_monitor_checker(name, mission):
    check_monitor(MONITORS[name], MISSIONS[mission])


# --- the checker catches what it promises to catch ------------------------------------

MISSION = next(iter(MISSIONS.values()))


def _registered(name: str, decide) -> type[Monitor]:
    cls = type(name, (Monitor,), {"__doc__": "A broken monitor.", "decide": decide})
    register_monitor(name)(cls)
    return cls


@pytest.fixture
def unregister():
    before = dict(MONITORS)
    yield
    MONITORS.clear()
    MONITORS.update(before)


def test_checker_rejects_a_monitor_that_accepts_non_finite_input(unregister):
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        return Decision(True, u_nom)

    with pytest.raises(MonitorCheckError, match="accepted a non-finite input"):
        check_monitor(_registered("credulous", decide), MISSION)


def test_checker_rejects_a_monitor_whose_decisions_depend_on_its_past(unregister):
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        self.calls = getattr(self, "calls", 0) + 1  # never cleared by reset()
        if self.calls > 10:
            return Decision(False, u_nom, violation=Violation("gap", "S_p", 0, -1.0))
        return Decision(True, u_nom)

    with pytest.raises(MonitorCheckError, match="after reset"):
        check_monitor(_registered("forgetful", decide), MISSION)


def test_checker_rejects_a_monitor_that_proposes_an_off_road_replacement(unregister):
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        violation = Violation("gap", "S_p", 0, -1.0)
        return Decision(False, u_nom, violation=violation, replacement=Command(-1, 0.0))

    with pytest.raises(MonitorCheckError, match="lane in 0"):
        check_monitor(_registered("ditch", decide), MISSION)


def test_checker_rejects_a_monitor_that_accepts_yet_replaces_the_command(unregister):
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        if not (math.isfinite(inp.x) and u_nom.is_finite()):
            violation = Violation("input", "input", 0, -math.inf)
            return Decision(False, u_nom, violation=violation)
        return Decision(True, u_nom, replacement=dataclasses.replace(u_nom, target_speed=0.0))

    with pytest.raises(MonitorCheckError, match="accepted, but replaces it"):
        check_monitor(_registered("sneaky", decide), MISSION)


def test_checker_rejects_a_monitor_whose_plan_check_disagrees_with_its_decision(unregister):
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        if not (math.isfinite(inp.x) and u_nom.is_finite()):
            return Decision(False, u_nom, violation=Violation("input", "input", 0, -math.inf))
        return Decision(True, u_nom)

    cls = _registered("two-faced", decide)
    cls.check_plan = lambda self, inp, plan: Decision(  # type: ignore[method-assign]
        False, plan.first, violation=Violation("gap", "S_p", 1, -1.0))
    with pytest.raises(MonitorCheckError, match=r"check_plan of .* held gave rejected"):
        check_monitor(cls, MISSION)
