"""The MPC fallback: its plans keep the constraints it states, and it fails safe."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from branches import ran, requires
from hypothesis import event, given, settings
from hypothesis import strategies as st
from shared import SPEC_FILES

from rtaa.fallback import FALLBACKS, MPCFallback, make_fallback
from rtaa.fallback.lane_plans import LanePlan, MissionLanes
from rtaa.model.compiled import model_config
from rtaa.model.platform import lane_index
from rtaa.model.reference import reference_frame
from rtaa.spec.compile import load_mission
from rtaa.testing import monitor_inputs

pytestmark = pytest.mark.compile

LAYOUTS = [p for p in SPEC_FILES if p.stem != "tour"]


@functools.cache
def _mission(path: Path):
    return load_mission(path)


@functools.cache
def _mpc(path: Path, **options) -> MPCFallback:
    fallback = make_fallback("mpc", _mission(path), traffic="nominal", deadline=10.0, **options)
    assert isinstance(fallback, MPCFallback)
    return fallback


def test_mpc_is_registered_and_reads_the_spec_block():
    mission = _mission(LAYOUTS[0])
    fallback = _mpc(LAYOUTS[0])
    assert FALLBACKS["mpc"] is MPCFallback
    assert fallback.settings.horizon == mission.fallback.horizon
    assert fallback.settings.step == mission.fallback.step
    assert fallback.frames_per_step == round(mission.fallback.step * mission.simulation.frequency)


def _rollout(mission, inp, plan, frames: int) -> np.ndarray:
    """The plan's frames by the numpy reference model (highway-env's law, not CasADi's)."""
    config = model_config(mission)
    state = np.array([inp.x, inp.y, inp.heading, inp.speed, inp.fuel])
    out = []
    for f in range(frames):
        command = plan.command_at(f)
        after, _controls = reference_frame(
            state, (command.target_lane, command.target_speed), config
        )
        state = after[0]
        out.append(state.copy())
    return np.array(out)


def _stated_violations(fallback: MPCFallback, inp, result) -> list[str]:
    """Every constraint the MPC's docstring states, checked independently on the numpy
    reference rollout of the plan, nominal traffic (constant velocity in lane)."""
    mission, s = fallback.mission, fallback.settings
    road, car, limits = mission.road, mission.vehicle, mission.platform
    m, n = fallback.frames_per_step, fallback.checked_steps
    frames = _rollout(mission, inp, result.plan, n * m)
    ends = frames[m - 1 :: m]
    problems = []
    others = inp.others
    band = road.lane_width / 2 + car.width / 2
    for i in range(len(others)):
        side = 1 if others.x[i] > inp.x else -1
        for k, (x, y, _h, v, _f) in enumerate(ends):
            t = (k + 1) * s.step
            ox = others.x[i] + max(others.vx[i], 0.0) * t  # nominal: constant velocity
            ego_lane = int(lane_index(y, road.lane_width, road.lanes))
            held = result.plan.commands[min(k, len(result.plan.commands) - 1)].target_lane
            in_band = min(abs(others.y[i] - ego_lane * road.lane_width),
                          abs(others.y[i] - held * road.lane_width)) < band
            headway = side * (ox - x) - car.length
            if abs(others.y[i] - y) - car.width < limits.gap and headway < limits.gap - 1e-6:
                problems.append(f"gap to vehicle {i} at step {k}")
            closing = v - others.vx[i]
            if side > 0 and in_band and headway - limits.ttc * closing < -1e-6:
                problems.append(f"ttc to vehicle {i} at step {k}")
    previous = inp.speed
    for k, command in enumerate(result.plan.commands):
        acceleration = (command.target_speed - previous) / fallback.config.gains.tau_acc
        if not -s.max_braking - 1e-6 <= acceleration <= s.max_acceleration + 1e-6:
            problems.append(f"acceleration {acceleration:.2f} at step {k}")
        previous = ends[k, 3]
    for region in mission.restricted:
        top = region.lanes[0] * road.lane_width - road.lane_width / 2
        bottom = region.lanes[1] * road.lane_width + road.lane_width / 2

        def inside(x, y, top=top, bottom=bottom, region=region):
            lateral = y + car.width / 2 > top and y - car.width / 2 < bottom
            return lateral and region.start <= x <= region.end

        if inside(inp.x, inp.y):
            continue  # already inside: not the plan's doing
        if any(inside(x, y) for x, y, *_ in frames):
            problems.append(f"restricted {region.name} entered")
    def margin(y):
        edge = road.lane_width / 2 - car.width / 2
        return np.minimum(y + edge, (road.lanes - 1) * road.lane_width + edge - y)

    if margin(inp.y) >= 0 and np.min(margin(frames[:, 1])) < -1e-9:
        problems.append(f"off the road by {-np.min(margin(frames[:, 1])):.2f} m")
    return problems


@pytest.mark.parametrize("path", LAYOUTS, ids=lambda p: p.stem)
@requires("status ok")
@given(data=st.data())
def test_a_plan_with_status_ok_keeps_its_constraints_on_the_reference_rollout(path, data):
    fallback = _mpc(path)
    inp = data.draw(monitor_inputs(fallback.mission, max_vehicles=10))
    result = fallback.solve(inp)
    ran(f"status {result.status}")
    if result.status != "ok":
        assert result.cause
        return
    assert result.plan is not None and result.plan.first == result.command
    assert _stated_violations(fallback, inp, result) == []
    for alternative in result.alternatives:
        # The optimised alternatives meet the constraints; the held commands behind
        # them are offered unoptimised, for the loop's check alone.
        assert alternative.status in ("ok", "held")
        if alternative.status == "ok":
            assert _stated_violations(fallback, inp, alternative) == []


def test_the_property_above_sees_plans():
    """Guard against the property passing on emergencies alone: most drawn states give a
    plan (the mission's start, traffic far away)."""
    fallback = _mpc(LAYOUTS[0])
    inp = _start(fallback.mission)
    result = fallback.solve(inp)
    assert result.status == "ok", result.cause
    assert _stated_violations(fallback, inp, result) == []


def _start(mission):
    from rtaa.model.state import MonitorInput, OtherVehicles

    s = mission.start
    return MonitorInput(
        time=0.0, fuel=0.0, x=s.position, y=mission.road.lane_center(s.lane), heading=0.0,
        speed=s.speed, lane=s.lane, target_lane=s.lane, target_speed=s.speed,
        others=OtherVehicles.from_rows([]), visited=frozenset(), goal_reached=False,
    )  # fmt: skip


@pytest.mark.parametrize("field", ["x", "y", "speed", "heading", "time"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_the_emergency_law_with_its_cause(field, value):
    fallback = _mpc(LAYOUTS[0])
    inp = dataclasses.replace(_start(fallback.mission), **{field: value})
    result = fallback.solve(inp)
    assert result.status == "emergency"
    assert result.cause == "non-finite input"
    assert result.plan is None
    assert math.isfinite(result.command.target_speed)
    assert 0 <= result.command.target_lane < fallback.mission.road.lanes


def test_a_deadline_of_zero_gives_the_emergency_law():
    fallback = make_fallback("mpc", _mission(LAYOUTS[0]), traffic="nominal", deadline=0.0)
    result = fallback.solve(_start(fallback.mission))
    assert result.status == "emergency"
    assert result.cause is not None and result.cause.startswith("deadline 0 ms overrun")


def test_a_solver_made_to_fail_gives_the_emergency_law():
    """No SQP iteration allowed: sqpmethod reports failure for every lane plan."""
    fallback = make_fallback(
        "mpc", _mission(LAYOUTS[0]), traffic="nominal", deadline=10.0, max_iterations=0
    )
    result = fallback.solve(_start(fallback.mission))
    assert result.status == "emergency"
    assert result.cause is not None and result.cause.startswith("solver failed")


def test_a_rejected_checkpoint_bypass_is_planned_back_toward_the_checkpoint_lane():
    """In lane 1 short of checkpoint A (lane 0, 200–260 m), the best plan turns left now."""
    mission = _mission(next(p for p in LAYOUTS if p.stem == "adjacent_early"))
    fallback = make_fallback("mpc", mission, traffic="nominal", deadline=10.0)
    inp = dataclasses.replace(_start(mission), x=190.0, time=9.0, fuel=0.01)
    result = fallback.solve(inp)
    assert result.status == "ok", result.cause
    assert result.command.target_lane == 0
    assert result.predicted is not None and result.predicted.shape == (fallback.settings.horizon, 5)


def test_lane_plans_change_one_lane_at_most_and_start_in_the_ego_lane():
    mission = _mission(LAYOUTS[0])
    lanes = MissionLanes(mission, lookahead=3.0)
    for lane in range(mission.road.lanes):
        for desired in range(mission.road.lanes):
            for plan in lanes.candidates(lane, desired, later=5):
                assert isinstance(plan, LanePlan)
                assert plan.start == lane
                assert abs(plan.target - lane) <= 1
                commanded = [plan.lane_at(k) for k in range(15)]
                assert all(0 <= c < mission.road.lanes for c in commanded)
                # at most one lane further per decision period (5 steps), as the world moves
                periods = [lane, *commanded[::5]]
                assert all(abs(b - a) <= 1 for a, b in itertools.pairwise(periods))
                if desired != lane and abs(desired - lane) > 1:
                    assert any(p.final == desired for p in lanes.candidates(lane, desired, 5))


@pytest.mark.sim
def test_the_world_executes_an_mpc_plan_as_the_fallback_predicted_it():
    """Real highway-env with traffic: the ego's state at the end of each planned step
    of the first decision period equals the plan's `predicted` row within 1e-9."""
    from rtaa.sim import MissionEnv

    mission = _mission(next(p for p in LAYOUTS if p.stem == "adjacent_early"))
    env = MissionEnv(mission, seed=3)
    for _ in range(8):  # into traffic, toward checkpoint A
        env.step(env.action_type.to_command((1, 22.0)))
    inp = env.world_state()
    fallback = make_fallback("mpc", mission, traffic="nominal", deadline=10.0)
    result = fallback.solve(inp)
    assert result.status == "ok", result.cause
    road, step, frames = env.road, env.road.step, []

    def recording(dt: float) -> None:
        step(dt)
        ego = env.vehicle
        frames.append([*ego.position, ego.heading, ego.speed])

    road.step = recording  # type: ignore[method-assign]
    env.step(result.plan)
    m = fallback.frames_per_step
    ends = frames[m - 1 :: m]
    assert len(ends) == fallback.steps_per_period
    np.testing.assert_allclose(
        np.array(ends), result.predicted[: len(ends), :4], rtol=0, atol=1e-9
    )


def test_no_plan_turns_into_a_restricted_region_the_ego_is_already_beside():
    """adjacent_early's R1 covers lanes 2..3 from 500 m to 700 m; beside it in lane 1 at
    510 m, no returned plan (best or alternative) may turn into lane 2."""
    mission = _mission(next(p for p in LAYOUTS if p.stem == "adjacent_early"))
    fallback = make_fallback("mpc", mission, traffic="nominal", deadline=10.0, plans=3)
    inp = dataclasses.replace(
        _start(mission), x=510.0, time=25.0, fuel=0.05, visited=frozenset({"A", "B"})
    )
    result = fallback.solve(inp)
    assert result.status == "ok", result.cause
    for plan in (result, *result.alternatives):
        if plan.status == "ok":  # the held commands are the loop's to check
            assert all(c.target_lane < 2 for c in plan.plan.commands), plan.diagnostics


def test_a_plan_shorter_than_a_period_has_no_delayed_change_and_runs_what_it_rolled_out():
    """With N·δ = 1 s = Δ there is no step at which to delay a lane change; what the
    fallback predicted is what its commands (held past their end) drive."""
    mission = _mission(next(p for p in LAYOUTS if p.stem == "adjacent_early"))
    fallback = make_fallback("mpc", mission, traffic="nominal", deadline=10.0, horizon=5)
    inp = dataclasses.replace(_start(mission), x=150.0, time=7.0, fuel=0.01)
    result = fallback.solve(inp)
    assert result.status == "ok", result.cause
    for plan in (result, *result.alternatives):
        if plan.status != "ok":
            continue  # the held commands predict nothing; the loop checks them
        assert plan.diagnostics["change_at"] == 0.0
        frames = _rollout(mission, inp, plan.plan, fallback.frames_per_step * 5)
        m = fallback.frames_per_step
        np.testing.assert_allclose(frames[m - 1 :: m][:, :2],
                                   plan.predicted[:, :2], atol=1e-9)


@pytest.mark.parametrize("path", LAYOUTS, ids=lambda p: p.stem)
@settings(max_examples=25)
@requires("rejected")
@given(data=st.data())
def test_with_the_mpc_what_runs_after_a_rejection_passes_the_monitor_or_is_the_emergency_law(
    path, data
):
    """The assurance loop around the successor-safe monitor and the MPC fallback: it
    never raises, runs a finite command on the road, and after a rejection runs either
    a plan the monitor's own check accepts or the emergency law."""
    from rtaa.assurance import AssuranceLoop
    from rtaa.fallback import EmergencyLaw
    from rtaa.model.command import CommandPlan
    from rtaa.monitor.successor import SuccessorSafeMonitor
    from rtaa.testing import commands

    fallback = _mpc(path)
    judge = _judge(path)
    inp = data.draw(monitor_inputs(fallback.mission, max_vehicles=10))
    u_nom = data.draw(commands(fallback.mission))
    step = AssuranceLoop(judge, fallback, deadline=10.0).step(inp, u_nom)
    command = step.command
    assert math.isfinite(command.target_speed)
    assert 0 <= command.target_lane < fallback.mission.road.lanes
    if step.decision.accepted:
        event("accepted")
        return
    ran("rejected")
    if step.emergency:
        event(f"emergency: {(step.cause or '').split(':')[0].split(' (')[0]}")
        assert step.executed == EmergencyLaw(fallback.mission).command(inp)
        return
    event("plan verified")
    executed = step.executed
    plan = executed if isinstance(executed, CommandPlan) else CommandPlan.held(executed)
    check = judge.check_plan(inp, plan)
    assert isinstance(judge, SuccessorSafeMonitor) and check is not None and check.accepted


@functools.cache
def _judge(path: Path):
    from rtaa.monitor.successor import SuccessorSafeMonitor

    return SuccessorSafeMonitor(_mission(path), traffic="nominal")


def test_behind_its_plans_the_mpc_offers_held_commands_for_the_loop_to_check():
    fallback = _mpc(LAYOUTS[0])
    inp = _start(fallback.mission)
    result = fallback.solve(inp)
    assert result.status == "ok"
    held = [a for a in result.alternatives if a.status == "held"]
    road = fallback.mission.road
    assert held and all(a.plan is not None and len(a.plan.commands) == 1 for a in held)
    assert {a.command.target_lane for a in held} == set(range(road.lanes))
    assert held[0].command.target_speed == road.speed_limit and held[-1].command.target_speed == 0
    off = _mpc(LAYOUTS[0], held_commands=False).solve(inp)
    assert all(a.status == "ok" for a in off.alternatives)


# --- the run's deadline reaches the fallback's search ------------------------------


@pytest.mark.parametrize("deadline", [math.inf, 0.5])
def test_the_runs_deadline_is_the_mpc_fallbacks_so_a_campaign_does_not_depend_on_load(deadline):
    # The MPC stops searching (emergency) at its own deadline; a campaign runs with
    # deadline = inf so that its records do not depend on the machine's load, which
    # holds only if the run's deadline reaches the fallback as well as the loop.
    from rtaa.sim.runner import Episode, RunSettings

    settings = RunSettings(monitor="rtaa", fallback="mpc", traffic="nominal", deadline=deadline)
    episode = Episode(_mission(LAYOUTS[0]), settings)
    assert episode.loop.deadline == deadline
    assert episode.loop.fallback.settings.deadline == deadline


def test_without_a_run_deadline_the_mpc_keeps_the_missions():
    from rtaa.sim.runner import Episode, RunSettings

    mission = _mission(LAYOUTS[0])
    episode = Episode(mission, RunSettings(monitor="rtaa", fallback="mpc", traffic="nominal"))
    assert episode.loop.fallback.settings.deadline == mission.fallback.deadline


def test_the_conservative_fallback_takes_no_deadline_and_make_fallback_gives_it_none():
    fallback = make_fallback("conservative", _mission(LAYOUTS[0]), deadline=0.0)
    assert not fallback.takes_deadline and MPCFallback.takes_deadline
