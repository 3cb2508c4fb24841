"""The laws of the successor-safe monitor and its variants, on random missions and states.

(a) Table I: accept ⇔ every predicted successor is in S_p and in S_m — judged by
an independent evaluation of the successors the decision returns;
(b) monotone in H; (c) fail-safe on NaN/inf; (d) platform-only never rejects for
a mission predicate; (e) current-state never rejects a state in S_m; and the
compiled monitor decides as the plain numpy reference does.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest
from branches import ran, requires
from hypothesis import assume, event, given
from hypothesis import strategies as st
from shared import SPECS
from twins import assert_judged_alike

from rtaa.model.command import executable_lane
from rtaa.model.platform import lane_index
from rtaa.model.reachable import TRAFFIC_MODELS, ttc_sets
from rtaa.model.state import MonitorInput
from rtaa.monitor.admissible import (
    MissionAdmissibility,
    mission_violation,
    platform_values,
    predicted_sets,
    region_atoms,
)
from rtaa.monitor.base import Decision
from rtaa.monitor.numpy_reference import NumpyReferenceMonitor
from rtaa.monitor.successor import (
    CurrentStateMonitor,
    PlatformOnlyMonitor,
    SuccessorSafeMonitor,
)
from rtaa.spec.compile import load_mission
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission
from rtaa.testing.missions import missions
from rtaa.testing.monitor import commands, monitor_inputs

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]
MISSIONS = st.sampled_from(SHIPPED) | missions()

_monitors: dict[tuple[int, str, int, str | None], object] = {}


def monitor(kind: type, mission: Mission, horizon: int | None = None,
            traffic: str | None = None):
    """One monitor per (mission, kind, H, traffic model), on CasADi's virtual machine
    (no C build); `traffic` None is the default model."""
    key = (id(mission), kind.__name__, horizon or 0, traffic)
    if key not in _monitors or _monitors[key].mission is not mission:  # type: ignore[attr-defined]
        options = {} if kind is CurrentStateMonitor else {
            "horizon": horizon, "traffic": traffic, "jit": False}
        _monitors[key] = kind(mission, **options)
    return _monitors[key]


def verdicts(
    mission: Mission, judge: SuccessorSafeMonitor, inp: MonitorInput, decision: Decision
) -> tuple[list[tuple[bool, bool]], float]:
    """(x̂_k ∈ S_p, (x̂_k, ẑ_k) ∈ S_m) for k = 1..H, and the S_p margin nearest 0.

    Evaluated from the decision's successors and the monitor's predicted frames
    with the numpy definitions of rtaa.monitor.admissible/reachable, stepping
    the automaton on the entry frames as the spec of the monitor says — not with
    the compiled kernel that made the decision.
    """
    kernel, road, u_nom = judge.kernel, mission.road, decision.nominal
    f, dt, horizon = kernel.frames_per_step, kernel.config.frame_dt, judge.horizon
    frames, successors = kernel.frames.copy(), decision.successors
    assert successors is not None
    np.testing.assert_array_equal(successors, frames[f - 1 :: f])
    times = dt * np.arange(1, horizon * f + 1)
    sets = predicted_sets(mission, inp, times, judge.traffic, kernel.config.step_duration)
    speeds = np.concatenate([[inp.speed], frames[:, 3]])
    sets = sets.braked_by(-np.diff(speeds) / dt, judge.traffic)
    rss = judge.traffic.ego_response(kernel.config.gains.tau_acc)
    judged = ttc_sets(inp.others, times, road.speed_limit, judge.traffic,
                      kernel.config.step_duration)
    check = MissionAdmissibility(mission)
    state = check.state_of(inp)
    assert state is not None

    def lane(y: float) -> int:
        return int(lane_index(y, road.lane_width, road.lanes))

    previous = np.array([inp.x, inp.y, inp.heading, inp.speed, inp.fuel])
    out, nearest, ended = [], math.inf, False
    for k in range(1, horizon + 1):
        x, y, _, v, fuel = successors[k - 1]
        # The lane period k drives toward, as the world executes u_nom.
        current = int(np.clip(np.floor(previous[1] / road.lane_width + 0.5), 0, road.lanes - 1))
        held = executable_lane(u_nom.target_lane, current, road.lanes)
        # S_p at every frame of period k, all driving toward the same lane.
        period = frames[(k - 1) * f : k * f]
        in_period = sets.during((k - 1) * f, k * f)
        values = platform_values(
            mission, period[:, 0], period[:, 1], period[:, 3], held, in_period, rss,
            judged.during((k - 1) * f, k * f),
        )
        margins = values.margins(mission)
        # Margins exactly 0 (a gap of 0 against a limit of 0) are exact in both
        # evaluations; only tiny non-zero ones could fall either side by rounding.
        tiny = np.abs(margins[margins != 0])
        nearest = min(nearest, float(np.min(tiny, initial=math.inf)))
        gap, ttc = float(values.gap[-1]), float(values.ttc[-1])
        rows = [previous, *period]
        entries = set()
        for atom in region_atoms(mission):
            held = [atom.holds(Sample(0.0, r[0], lane(r[1]), r[1], r[3])) for r in rows]
            entries |= {next((j for j in range(f - 1) if held[j + 1] and not held[j]), f)}
        for j in sorted(entries - {f}):
            r = period[j]
            g = (k - 1) * f + j
            sample = Sample(inp.time + (g + 1) * dt, r[0], lane(r[1]), r[1], r[3], gap, ttc, r[4])
            state = check.automaton.step(state, sample)
            ended = ended or check.succeeded(state)
        sample = Sample(inp.time + k * f * dt, x, lane(y), y, v, gap, ttc, fuel)
        state = check.automaton.step(state, sample)
        # A predicted success ends the episode: S_m is not judged from there on.
        ended = ended or check.succeeded(state)
        feasible = ended or mission_violation(mission, state, sample) is None
        out.append((bool(np.all(margins >= 0)), feasible))
        previous = period[-1]
    return out, nearest


# --- (a) Table I ------------------------------------------------------------------


@requires("accepted", "rejected in S_p", "rejected in S_m")
@given(data=st.data())
def test_table_i_accepts_exactly_when_every_successor_is_platform_safe_and_feasible(data):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    judge = monitor(SuccessorSafeMonitor, mission)
    decision = judge.decide(inp, u_nom)
    per_k, nearest = verdicts(mission, judge, inp, decision)
    assume(nearest > 1e-7)  # a margin at 0 up to rounding is either side of it
    safe, feasible = all(sp for sp, _ in per_k), all(sm for _, sm in per_k)
    event(f"Table I: {'safe' if safe else 'unsafe'} & {'feasible' if feasible else 'infeasible'}")
    assert decision.accepted == (safe and feasible)
    if decision.accepted:
        ran("accepted")
        assert decision.violation is None
        return
    first = next(k for k, (sp, sm) in enumerate(per_k, start=1) if not (sp and sm))
    assert decision.violation is not None and decision.violation.step == first
    assert decision.violation.region == ("S_p" if not per_k[first - 1][0] else "S_m")
    ran(f"rejected in {decision.violation.region}")
    assert decision.replacement is None  # the monitor only judges


# --- (b) monotone in H ------------------------------------------------------------


HORIZONS = (1, 2, 4, 6, 8)


@pytest.mark.parametrize("traffic", sorted(TRAFFIC_MODELS))
def test_a_command_rejected_at_horizon_h_is_rejected_the_same_way_at_every_longer_one(traffic):
    """For every traffic model. The examples count the commands rejected short of the
    longest horizon, by region, so that the law cannot hold vacuously (every command
    accepted, or rejected only for one kind of reason)."""
    rejected: Counter[str] = Counter()

    @given(data=st.data())
    def rejected_at_h_stays_rejected(data):
        mission = data.draw(MISSIONS)
        inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
        decisions = [monitor(SuccessorSafeMonitor, mission, h, traffic).decide(inp, u_nom)
                     for h in HORIZONS]
        for shorter, longer in itertools.pairwise(decisions):
            if not shorter.accepted:
                assert not longer.accepted
                assert longer.violation == shorter.violation
        first = next((d for d in decisions[:-1] if not d.accepted), None)
        region = "none" if first is None or first.violation is None else first.violation.region
        event(f"{traffic}: first rejected in {region}")
        rejected[region] += 1

    rejected_at_h_stays_rejected()
    assert rejected["S_p"] > 0 and rejected["S_m"] > 0, dict(rejected)


# --- (c) fail-safe ------------------------------------------------------------------


@pytest.mark.parametrize("traffic", sorted(TRAFFIC_MODELS))
@given(data=st.data())
def test_every_variant_rejects_a_non_finite_number_anywhere_in_input_or_command(data, traffic):
    """Under every traffic model (the current-state variant sees no traffic)."""
    mission = data.draw(MISSIONS)
    if data.draw(st.booleans()):
        inp, u_nom = data.draw(monitor_inputs(mission, non_finite=True)), data.draw(
            commands(mission))
    else:
        inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(
            commands(mission, non_finite=True))
    for kind in (SuccessorSafeMonitor, PlatformOnlyMonitor, CurrentStateMonitor):
        decision = monitor(kind, mission, traffic=traffic).decide(inp, u_nom)
        assert not decision.accepted
        assert decision.violation is not None and decision.violation.region == "input"
        assert decision.replacement is None


# --- (d), (e) the diagnostic variants -------------------------------------------------


@requires("accepted", "rejected")
@given(data=st.data())
def test_platform_only_rejects_only_for_platform_predicates_and_exactly_when_unsafe(data):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    judge = monitor(PlatformOnlyMonitor, mission)
    decision = judge.decide(inp, u_nom)
    per_k, nearest = verdicts(mission, judge, inp, decision)
    assume(nearest > 1e-7)
    assert decision.accepted == all(sp for sp, _ in per_k)
    ran("accepted" if decision.accepted else "rejected")
    if not decision.accepted:
        assert decision.violation is not None and decision.violation.region == "S_p"


@requires("current state in S_m", "current state outside S_m")
@given(data=st.data())
def test_current_state_never_rejects_a_command_whose_current_state_is_in_s_m(data):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    decision = monitor(CurrentStateMonitor, mission).decide(inp, u_nom)
    road = mission.road
    now = Sample(inp.time, inp.x, int(lane_index(inp.y, road.lane_width, road.lanes)), inp.y,
                 inp.speed, fuel=inp.fuel)
    assert inp.mission_state is not None
    in_s_m = mission_violation(mission, inp.mission_state, now) is None  # type: ignore[arg-type]
    ran(f"current state {'in' if in_s_m else 'outside'} S_m")
    assert decision.accepted == in_s_m
    assert decision.successors is None


# --- the compiled monitor against its numpy twin ------------------------------------


@requires("accepted", "rejected")
@given(data=st.data())
def test_compiled_monitor_decides_as_the_numpy_reference(data):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    compiled = monitor(SuccessorSafeMonitor, mission).decide(inp, u_nom)
    reference = NumpyReferenceMonitor(mission).decide(inp, u_nom)
    ran("accepted" if compiled.accepted else "rejected")
    # Near standstill highway-env's steering law divides by a speed floored at
    # 0.01 m/s, which magnifies rounding; positions still agree to 2 mm (1.46 mm seen
    # braking through 0.9 m/s on a 2-lane road, on the tree before issue 13 too).
    assert_judged_alike(compiled, reference, atol=2e-3)


# --- (f) no collision between successors ------------------------------------------------

_by_model: dict[tuple[int, str], PlatformOnlyMonitor] = {}


@requires("accepted")
@given(data=st.data(), traffic=st.sampled_from(sorted(TRAFFIC_MODELS)))
def test_no_accepted_commands_predicted_frame_overlaps_a_vehicles_reachable_set(data, traffic):
    mission = data.draw(MISSIONS)
    inp, u_nom = data.draw(monitor_inputs(mission)), data.draw(commands(mission))
    key = (id(mission), traffic)
    if key not in _by_model or _by_model[key].mission is not mission:
        # S_p only (the prediction and check of "rtaa"), so that more commands pass.
        _by_model[key] = PlatformOnlyMonitor(mission, traffic=traffic, jit=False)
    judge = _by_model[key]
    decision = judge.decide(inp, u_nom)
    event(f"{traffic}: {'accepted' if decision.accepted else 'rejected'}")
    if not decision.accepted:
        return
    ran("accepted")
    kernel = judge.kernel
    frames = kernel.frames[: judge.horizon * kernel.frames_per_step]
    times = kernel.config.frame_dt * np.arange(1, len(frames) + 1)
    sets = predicted_sets(mission, inp, times, judge.traffic, kernel.config.step_duration)
    speeds = np.concatenate([[inp.speed], frames[:, 3]])
    sets = sets.braked_by(-np.diff(speeds) / kernel.config.frame_dt, judge.traffic)
    car = mission.vehicle
    # Footprints (length × width boxes) of the ego at each frame and of every position
    # each vehicle can hold then, compared directly: they must be apart on some axis.
    ex, ey = frames[:, :1], frames[:, 1:2]
    apart_x = (ex + car.length / 2 <= sets.x_low - car.length / 2) | (
        ex - car.length / 2 >= sets.x_high + car.length / 2)
    apart_y = (ey + car.width / 2 <= sets.y_low - car.width / 2) | (
        ey - car.width / 2 >= sets.y_high + car.width / 2)
    counted = ~(sets.exempt & (sets.x_high <= ex)) if sets.exempt is not None else True
    assert not np.any(counted & ~apart_x & ~apart_y)
