"""The admissibility kernel on its own: S_p at its successors is the numpy definition,
`load` fills and clears its vehicle slots, and its compiled C computes what CasADi's
virtual machine computes, NaN included."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st
from shared import SPECS

from rtaa.model.command import executable_lane
from rtaa.model.compiled import compiled
from rtaa.model.platform import lane_index
from rtaa.model.reachable import TRAFFIC_MODELS, TrafficBounds, ttc_sets
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.admissible import gap_limit, platform_values, predicted_sets, reads_traffic
from rtaa.monitor.kernel import (
    STEP_GAP,
    STEP_LANE,
    STEP_ROAD_MARGIN,
    STEP_TTC,
    AdmissibilityKernel,
)
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission
from rtaa.testing.missions import missions
from rtaa.testing.monitor import commands, monitor_inputs

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]
BOUNDS = [*TRAFFIC_MODELS.values(), TrafficBounds(1.5, 8.0, 0.5, 0.2)]

_kernels: dict[tuple[int, int, bool], AdmissibilityKernel] = {}


def kernel(mission: Mission, bounds: int, *, exact_values: bool = True) -> AdmissibilityKernel:
    """One kernel per (mission, traffic bounds, `exact_values`), on CasADi's virtual
    machine; without `exact_values`, the successors' gap and TTC are against the relevant
    vehicles only."""
    key = (id(mission), bounds, exact_values)
    if key not in _kernels or _kernels[key].mission is not mission:
        _kernels[key] = AdmissibilityKernel(mission, 4, 8, BOUNDS[bounds], jit=False,
                                            exact_values=exact_values)
    return _kernels[key]


@requires("lane change")
@given(data=st.data())
def test_platform_values_at_each_successor_are_those_of_the_numpy_definitions(data):
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    bounds = data.draw(st.integers(0, len(BOUNDS) - 1))
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    if len(inp.others) and data.draw(st.booleans()):
        # Some vehicles reversing: negative longitudinal speeds.
        o, n = inp.others, len(inp.others)
        signs = np.array(data.draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n)))
        reversed_ = OtherVehicles(o.x, o.y, o.vx * signs, o.speed * signs, o.heading, o.lane)
        inp = dataclasses.replace(inp, others=reversed_)
    k = kernel(mission, bounds)
    k.load(inp, u_nom.target_lane, u_nom.target_speed)
    k.evaluate()
    road, period = mission.road, k.frames_per_step * k.config.frame_dt
    # The vehicles as loaded, the parked ones of the empty slots included.
    slots = OtherVehicles.from_rows([(*column, 0) for column in k._others.T])
    loaded = dataclasses.replace(inp, others=slots)
    sets = predicted_sets(mission, loaded, period * np.arange(1, k.horizon + 1), BOUNDS[bounds],
                          period)
    speeds = np.concatenate([[inp.speed], k.frames[:, 3]])
    decel = -np.diff(speeds) / k.config.frame_dt  # per frame; the successors' are every F-th
    sets = sets.braked_by(decel[k.frames_per_step - 1 :: k.frames_per_step], BOUNDS[bounds])
    judged = ttc_sets(slots, period * np.arange(1, k.horizon + 1), road.speed_limit,
                      BOUNDS[bounds], period)
    previous_y = inp.y
    for step, (x, y, _heading, speed, _fuel) in enumerate(k.successors):
        current = int(lane_index(previous_y, road.lane_width, road.lanes))
        held = executable_lane(u_nom.target_lane, current, road.lanes)
        if held != current:
            ran("lane change")
        values = platform_values(mission, x, y, speed, held, sets.at(step), None,
                                 judged.at(step))
        row = k.steps[step]
        expected = [values.gap[0], values.ttc[0], values.road_margin[0]]
        found = [row[STEP_GAP], row[STEP_TTC], row[STEP_ROAD_MARGIN]]
        np.testing.assert_allclose(found, expected, rtol=1e-12, atol=1e-12)
        assert row[STEP_LANE] == lane_index(y, road.lane_width, road.lanes)
        previous_y = y




@requires("some successor below the limit")
@given(data=st.data())
def test_successor_values_of_the_relevant_vehicles_are_exact_wherever_they_break_a_limit(data):
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    bounds = data.draw(st.integers(0, len(BOUNDS) - 1))
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    exact, relevant = kernel(mission, bounds), kernel(mission, bounds, exact_values=False)
    for k in (exact, relevant):
        k.load(inp, u_nom.target_lane, u_nom.target_speed)
        k.evaluate()
    np.testing.assert_array_equal(relevant.summary, exact.summary)
    np.testing.assert_array_equal(relevant.events, exact.events)
    for column, limit in ((STEP_GAP, gap_limit(mission)), (STEP_TTC, mission.platform.ttc)):
        found, expected = relevant.steps[:, column], exact.steps[:, column]
        broken = ~(expected >= limit)
        ran(f"{'some' if broken.any() else 'no'} successor below the limit")
        np.testing.assert_array_equal(found[broken], expected[broken])
        assert np.all(found[~broken] >= limit)


@requires("violated", "kept")
@given(data=st.data())
def test_least_work_judges_one_vehicle_as_the_kernel_does(data):
    # The floor bench/monitor_cost.py --floor times must be a decision's own work: with
    # one other vehicle, its verdict is the kernel's (first violated k plus its value).
    mission = data.draw(st.sampled_from(SHIPPED) | missions())
    bounds = data.draw(st.integers(0, len(BOUNDS) - 1))
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    o = inp.others
    one = OtherVehicles(o.x[:1], o.y[:1], o.vx[:1], o.speed[:1], o.heading[:1], o.lane[:1])
    inp = dataclasses.replace(inp, others=one)
    k = kernel(mission, bounds)
    k.load(inp, u_nom.target_lane, u_nom.target_speed)
    k.evaluate()
    least = k.least_work()(k._head, k._others.T)
    ran("violated" if k.summary[0] else "kept")
    assert float(least) == k.summary[0] + k.summary[3]


def test_a_rule_on_gap_or_ttc_makes_the_monitor_compute_them_against_every_vehicle():
    by_name = {m.name: m for m in SHIPPED}
    tour, plain = by_name["tour"], by_name["adjacent_early"]
    assert reads_traffic(MissionAutomaton.from_mission(tour))  # never in R2 or gap < 2 m
    assert not reads_traffic(MissionAutomaton.from_mission(plain))
    assert SuccessorSafeMonitor(tour, jit=False).kernel.exact_values
    assert not SuccessorSafeMonitor(plain, jit=False).kernel.exact_values


def test_load_copies_the_vehicles_and_parks_the_slots_no_longer_used():
    mission = SHIPPED[0]
    k = AdmissibilityKernel(mission, 2, 6, jit=False)
    rows = [(100.0 + i, 4.0 * (i % 3), 20.0 + i, 21.0 + i, 0.01 * i, i % 3) for i in range(6)]
    k.load(_input(OtherVehicles.from_rows(rows)), 1, 25.0)
    np.testing.assert_array_equal(k._others[:, :6], np.array(rows)[:, :5].T)
    k.load(_input(OtherVehicles.from_rows(rows[:2])), 1, 25.0)
    np.testing.assert_array_equal(k._others[:, :2], np.array(rows[:2])[:, :5].T)
    assert np.all(k._others[0, 2:] == 1e9) and not np.any(k._others[1:, 2:])


def test_load_refuses_arrays_of_different_lengths_and_more_vehicles_than_slots():
    k = AdmissibilityKernel(SHIPPED[0], 1, 4, jit=False)
    broken = OtherVehicles(
        x=np.array([150.0, 170.0]), y=np.array([0.0]), vx=np.ones(2), speed=np.ones(2),
        heading=np.zeros(2), lane=np.zeros(2, dtype=int),
    )
    with pytest.raises(ValueError, match="differ in length"):
        k.load(_input(broken), 0, 25.0)
    crowd = OtherVehicles.from_rows([(100.0 + 10 * i, 0.0, 20.0, 20.0, 0.0, 0) for i in range(5)])
    with pytest.raises(ValueError, match="4 slots"):
        k.load(_input(crowd), 0, 25.0)


def test_compiled_min_and_max_drop_a_nan_operand_as_the_virtual_machine_does():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    pairs = ca.Function("min_max", [x, y], [ca.vertcat(ca.fmin(x, y), ca.fmax(x, y))])
    built = compiled(("test min max",), lambda: pairs, jit=True)
    values = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -2.5]
    for a in values:
        for b in values:
            expected = np.array(pairs(a, b)).ravel()
            found = np.array(built(a, b)).ravel()
            np.testing.assert_array_equal(found, expected)  # NaN where NaN


def _input(others: OtherVehicles) -> MonitorInput:
    return MonitorInput(
        time=0.0, fuel=0.0, x=100.0, y=4.0, heading=0.0, speed=25.0, lane=1, target_lane=1,
        target_speed=25.0, others=others, visited=frozenset(), goal_reached=False,
    )
