"""The fallback interface, its registry, and the paper's conservative fallback."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.fallback import (
    FALLBACKS,
    ConservativeFallback,
    Fallback,
    FallbackResult,
    make_fallback,
    register_fallback,
)
from rtaa.model.command import Command
from rtaa.model.reference import reference_step
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.model.vehicle import ModelConfig
from rtaa.spec.mission import Goal, Mission, PlatformLimits, Road, StartState

MISSION = Mission(
    "fallback",
    Road(lanes=3, length=2000.0, speed_limit=30.0),
    StartState(lane=1, position=0.0, speed=25.0),
    Goal(1900.0),
    platform=PlatformLimits(gap=5.0, ttc=1.5, road_margin=0.5),
)
CONFIG = ModelConfig.from_simulation(
    MISSION.simulation.frequency, MISSION.monitor.step, lane_width=MISSION.road.lane_width
)


def _ego(
    x: float = 100.0,
    y: float = 4.0,
    speed: float = 25.0,
    others: Sequence[tuple[float, float, float]] = (),
    lane: int | None = None,
    target_lane: int | None = None,
) -> MonitorInput:
    """The ego at (x, y) driving straight; others as (x, y, longitudinal speed), heading 0."""
    rows = [(ox, oy, ov, ov, 0.0, round(oy / 4.0)) for ox, oy, ov in others]
    own_lane = (round(y / 4.0) if math.isfinite(y) else 1) if lane is None else lane
    return MonitorInput(
        time=3.0,
        fuel=0.05,
        x=x,
        y=y,
        heading=0.0,
        speed=speed,
        lane=own_lane,
        target_lane=own_lane if target_lane is None else target_lane,
        target_speed=speed,
        others=OtherVehicles.from_rows(rows),
        visited=frozenset(),
        goal_reached=False,
    )


FALLBACK = make_fallback("conservative", MISSION)


# --- the registry ---------------------------------------------------------------


def test_make_fallback_builds_the_registered_conservative_fallback():
    assert FALLBACKS["conservative"] is ConservativeFallback
    assert isinstance(FALLBACK, ConservativeFallback)
    assert FALLBACK.name == "conservative"


def test_make_fallback_names_the_registered_fallbacks_when_the_name_is_unknown():
    with pytest.raises(KeyError, match="conservative"):
        make_fallback("mcp", MISSION)


def test_register_fallback_refuses_a_second_fallback_under_a_taken_name():
    with pytest.raises(ValueError, match="already registered"):

        @register_fallback("conservative")
        class Again(Fallback):
            def solve(self, inp: MonitorInput) -> FallbackResult:
                return FallbackResult(Command(0, 0.0))


def test_make_fallback_rejects_an_unknown_option_instead_of_ignoring_it():
    with pytest.raises(TypeError):
        make_fallback("conservative", MISSION, min_time_gab=2.0)


def test_command_is_the_command_of_solve():
    inp = _ego(others=[(120.0, 4.0, 10.0)])
    assert FALLBACK.command(inp) == FALLBACK.solve(inp).command


# --- lane following ---------------------------------------------------------------


def test_keeps_lane_and_speed_on_a_free_road():
    result = FALLBACK.solve(_ego(speed=25.0))
    assert result.status == "ok"
    assert result.command == Command(1, 25.0)


def test_finishes_a_lane_change_that_has_crossed_the_lane_boundary():
    # Moving from lane 1 (y = 4) to lane 2 (y = 8); the boundary is at y = 6.
    assert FALLBACK.command(_ego(y=6.5, lane=2, target_lane=2)).target_lane == 2


def test_abandons_a_lane_change_that_has_not_crossed_the_lane_boundary():
    assert FALLBACK.command(_ego(y=5.5, lane=1, target_lane=2)).target_lane == 1


# --- speed reduction ---------------------------------------------------------------


def test_reduces_speed_to_the_speed_limit_when_above_it():
    assert FALLBACK.command(_ego(speed=34.0)).target_speed == 30.0


def test_reduces_speed_behind_a_close_slower_leader():
    command = FALLBACK.command(_ego(speed=25.0, others=[(125.0, 4.0, 15.0)]))
    assert command.target_speed < 15.0


def test_ignores_vehicles_behind_and_vehicles_alongside_in_the_next_lane():
    others = [(80.0, 4.0, 35.0), (102.0, 8.0, 10.0), (104.0, 0.0, 10.0)]
    assert FALLBACK.command(_ego(speed=25.0, others=others)).target_speed == 25.0


def test_counts_a_leader_in_the_lane_being_entered_during_a_lane_change():
    inp = _ego(y=6.5, lane=2, target_lane=2, speed=25.0, others=[(120.0, 8.0, 10.0)])
    assert FALLBACK.command(inp).target_speed < 10.0


def test_never_accelerates_even_when_the_gap_would_allow_it():
    assert FALLBACK.command(_ego(speed=12.0, others=[(400.0, 4.0, 30.0)])).target_speed == 12.0


def _one_period(state: np.ndarray, command: Command) -> np.ndarray:
    return reference_step(state, [command.target_lane, command.target_speed], CONFIG)[0]


@requires("restored")
@given(
    headway=st.floats(0.5, 150.0),
    ego_speed=st.floats(0.0, 30.0),
    leader_speed=st.floats(0.0, 30.0),
)
def test_ends_the_period_at_the_time_gap_whenever_the_law_can_restore_it(
    headway, ego_speed, leader_speed
):
    length = MISSION.vehicle.length
    inp = _ego(speed=ego_speed, others=[(100.0 + length + headway, 4.0, leader_speed)])
    result = FALLBACK.solve(inp)
    if result.diagnostics["gap_speed"] < 0:
        assert result.command.target_speed == 0.0
        return
    ran("restored")
    after = _one_period(np.array([100.0, 4.0, 0.0, ego_speed, 0.0]), result.command)
    leader_x = 100.0 + length + headway + leader_speed * FALLBACK.period
    end_headway = leader_x - after[0] - length
    required = FALLBACK.standstill_gap + FALLBACK.time_gap * after[3]
    assert end_headway >= required - 1e-6


def test_repeated_application_restores_and_keeps_the_time_gap_behind_a_steady_leader():
    length = MISSION.vehicle.length
    state = np.array([100.0, 4.0, 0.0, 30.0, 0.0])
    leader_x, leader_speed = 100.0 + length + 20.0, 20.0
    speeds = []
    for _ in range(12):
        inp = _ego(x=state[0], y=state[1], speed=state[3], others=[(leader_x, 4.0, leader_speed)])
        state = _one_period(state, FALLBACK.command(inp))
        leader_x += leader_speed * FALLBACK.period
        speeds.append(state[3])
        headway = leader_x - state[0] - length
        assert headway >= FALLBACK.standstill_gap + FALLBACK.time_gap * state[3] - 1e-6
    assert all(later <= earlier + 1e-9 for earlier, later in itertools.pairwise(speeds))


@given(
    y=st.floats(-3.0, 11.0),
    speed=st.floats(-5.0, 45.0),
    others=st.lists(
        st.tuples(st.floats(0.0, 300.0), st.floats(-2.0, 10.0), st.floats(-5.0, 40.0)),
        max_size=6,
    ),
)
def test_target_speed_stays_within_zero_and_the_speed_limit_and_the_lane_on_the_road(
    y, speed, others
):
    command = FALLBACK.command(_ego(y=y, speed=speed, others=others, lane=1))
    assert 0.0 <= command.target_speed <= MISSION.road.speed_limit
    assert 0 <= command.target_lane < MISSION.road.lanes


# --- fail-safe ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "inp",
    [
        _ego(speed=math.nan),
        _ego(y=math.inf),
        _ego(others=[(math.nan, 4.0, 10.0)]),
        _ego(others=[(120.0, 4.0, -math.inf)]),
    ],
    ids=["nan speed", "inf y", "nan other x", "inf other speed"],
)
def test_returns_the_emergency_command_on_non_finite_input(inp):
    result = FALLBACK.solve(inp)
    assert result.status == "emergency"
    assert result.command == Command(1, 0.0)
