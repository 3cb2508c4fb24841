"""Hypothesis strategies for monitor inputs and commands.

`monitor_inputs(mission)` draws (x_t, z_t) a monitor can be asked about: the
ego near the mission's landmarks (checkpoint, restricted and goal stretches,
within a few periods' travel, so successors cross them), on or between lane
centres, with a plausible heading and speed; 0–8 other vehicles around it,
some close enough to matter; and mission progress z_t that is *consistent*:
the mission automaton is stepped along a drawn history from the start to the
ego's position (lanes, times and fuel along the way; each checkpoint passed is
mostly visited), so visited checkpoints, missed ones, elapsed time and fuel
used agree with each other. With
``non_finite=True`` exactly one number of the input (an ego field, time, fuel,
or one entry of one of the other vehicles' arrays) is NaN, +inf or −inf.

`commands(mission)` draws commands on the road, biased to the lanes the
mission names and to the speeds that matter (0, the speed limit);
`command_plans(mission)` draws what a planning fallback returns: a few such
commands, each held for a few frames (a lane change and a speed profile within
one decision period, or plans longer than the horizon).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import strategies as st

from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission

__all__ = ["command_plans", "commands", "monitor_inputs"]

_NON_FINITE = (math.nan, math.inf, -math.inf)
_EGO_FIELDS = ("x", "y", "heading", "speed", "target_speed", "time", "fuel")
_OTHER_FIELDS = ("x", "y", "vx", "speed", "heading")


def _landmarks(mission: Mission) -> list[float]:
    marks = [mission.start.position, mission.goal.start]
    for c in mission.checkpoints:
        marks += [c.start, c.end]
    for r in mission.restricted:
        marks += [r.start, r.end]
    return sorted(m for m in marks if math.isfinite(m))


def _lanes_named(mission: Mission) -> list[int]:
    lanes = {mission.start.lane}
    lanes |= {c.lane for c in mission.checkpoints}
    lanes |= {lane for r in mission.restricted for lane in r.lanes}
    return sorted(lane for lane in lanes if 0 <= lane < mission.road.lanes)


@st.composite
def _ego(draw: st.DrawFn, mission: Mission) -> dict[str, float | int]:
    road = mission.road
    # A few periods of travel before a landmark, so that successors cross it.
    mark = draw(st.sampled_from(_landmarks(mission)))
    x = mark + draw(st.floats(-120.0, 20.0, allow_nan=False))
    x = min(max(x, mission.start.position), road.length)
    lane = draw(st.sampled_from(_lanes_named(mission)) | st.integers(0, road.lanes - 1))
    share = st.sampled_from([0.0]) | st.floats(-0.45, 0.45)
    offset = draw(share) * road.lane_width
    target = draw(st.sampled_from([lane, max(lane - 1, 0), min(lane + 1, road.lanes - 1)]))
    speed = draw(st.sampled_from([0.0, road.speed_limit]) | st.floats(0.0, road.speed_limit + 5))
    return {
        "x": x,
        "y": road.lane_center(lane) + offset,
        "heading": draw(st.sampled_from([0.0]) | st.floats(-0.15, 0.15)),
        "speed": speed,
        "lane": lane,
        "target_lane": target,
        "target_speed": draw(st.floats(0.0, road.speed_limit)),
    }


@st.composite
def _others(draw: st.DrawFn, mission: Mission, x: float, max_vehicles: int) -> OtherVehicles:
    road = mission.road
    rows = []
    for _ in range(draw(st.integers(0, max_vehicles))):
        lane = draw(st.integers(0, road.lanes - 1))
        # Mostly within the horizon's reach, a few bumper to bumper.
        dx = draw(st.sampled_from([-8.0, 8.0, 12.0]) | st.floats(-80.0, 150.0))
        vx = draw(st.floats(0.0, road.speed_limit + 3))
        offset = draw(st.sampled_from([0.0]) | st.floats(-1.0, 1.0))
        rows.append((x + dx, road.lane_center(lane) + offset, vx, vx, 0.0, lane))
    return OtherVehicles.from_rows(rows)


@st.composite
def _progress(draw: st.DrawFn, mission: Mission, x: float, lane: int, y: float, speed: float
              ) -> dict[str, object]:
    """Time, fuel and the automaton state after a drawn history from the start to x."""
    road = mission.road
    automaton = MissionAutomaton.from_mission(mission)
    budget_time = mission.budget.time if mission.budget.time is not None else 60.0
    budget_fuel = mission.budget.fuel if mission.budget.fuel is not None else 0.2
    distance = max(x - mission.start.position, 0.0)
    # Mostly a plausible drive there (a little slower than the limit, a little more
    # fuel than cruising needs), sometimes anything up to beyond the budget.
    cruise = max(0.8 * road.speed_limit, 1.0)
    time = draw(
        st.floats(1.0, 1.3).map(lambda f: f * distance / cruise)
        | st.floats(0.0, 1.2 * budget_time)
    )
    fuel = draw(
        st.floats(0.9, 1.5).map(lambda f: f * distance * mission.vehicle.fuel_per_distance(cruise))
        | st.floats(0.0, 1.2 * budget_fuel)
    )
    # The history: a few points along the way, plus a visit of each checkpoint
    # passed so far, which is mostly made (as a planner would) and sometimes not.
    start = mission.start.position
    points: list[tuple[float, int | None]] = [
        (start + i / 4 * distance, None) for i in range(1, 4)
    ]
    for c in mission.checkpoints:
        if c.start <= x and draw(st.integers(0, 3)) > 0:
            points.append(((c.start + min(c.end, x)) / 2, c.lane))
    points.sort(key=lambda point: point[0])
    state = automaton.initial()
    history_lane = mission.start.lane
    for position, visit_lane in [*points, (x, lane)]:
        if visit_lane is not None:
            history_lane = visit_lane
        else:
            history_lane = draw(st.sampled_from([history_lane, *_lanes_named(mission)]))
        share = (position - start) / distance if distance > 0 else 1.0
        hy = y if position == x else road.lane_center(history_lane)
        sample = Sample(
            time=share * time,
            position=position,
            lane=lane if position == x else history_lane,
            y=hy,
            speed=speed,
            fuel=share * fuel,
        )
        state = automaton.step(state, sample)
    return {
        "time": time,
        "fuel": fuel,
        "visited": automaton.visited(state),
        "goal_reached": automaton.goal_reached(state),
        "mission_state": state,
    }


def _poisoned(others: OtherVehicles, field: str, index: int, value: float) -> OtherVehicles:
    arrays = {f: np.array(getattr(others, f), dtype=float) for f in _OTHER_FIELDS}
    arrays[field][index] = value
    rows = list(zip(*(arrays[f] for f in _OTHER_FIELDS), others.lane.tolist(), strict=True))
    return OtherVehicles.from_rows(rows)


@st.composite
def monitor_inputs(
    draw: st.DrawFn, mission: Mission, non_finite: bool = False, max_vehicles: int = 8
) -> MonitorInput:
    """(x_t, z_t) for `mission`: ego, up to `max_vehicles` others, consistent progress;
    with `non_finite`, one number of it is NaN or ±inf."""
    ego = draw(_ego(mission))
    others = draw(_others(mission, float(ego["x"]), max_vehicles))
    progress = draw(_progress(
        mission, float(ego["x"]), int(ego["lane"]), float(ego["y"]), float(ego["speed"])
    ))
    inp = MonitorInput(others=others, **ego, **progress)  # type: ignore[arg-type]
    if not non_finite:
        return inp
    value = draw(st.sampled_from(_NON_FINITE))
    if len(others) and draw(st.booleans()):
        field = draw(st.sampled_from(_OTHER_FIELDS))
        index = draw(st.integers(0, len(others) - 1))
        return dataclasses.replace(inp, others=_poisoned(others, field, index, value))
    changes: dict[str, float] = {draw(st.sampled_from(_EGO_FIELDS)): value}
    return dataclasses.replace(inp, **changes)  # type: ignore[arg-type]


def commands(mission: Mission, non_finite: bool = False) -> st.SearchStrategy[Command]:
    """Commands with a lane on the road and a target speed in [0, limit + 5 m/s]
    (with `non_finite`, the target speed is NaN or ±inf)."""
    road = mission.road
    lanes = st.sampled_from(_lanes_named(mission)) | st.integers(0, road.lanes - 1)
    if non_finite:
        return st.builds(Command, lanes, st.sampled_from(_NON_FINITE))
    speeds = st.sampled_from([0.0, road.speed_limit]) | st.floats(0.0, road.speed_limit + 5)
    return st.builds(Command, lanes, speeds)


def command_plans(mission: Mission, max_commands: int = 12) -> st.SearchStrategy[CommandPlan]:
    """Plans of 1..`max_commands` commands of `commands(mission)`, each held for 1, 3, 5
    or 15 frames (or any count up to 30)."""
    frames = st.sampled_from([1, 3, 5, 15]) | st.integers(1, 30)
    steps = st.lists(commands(mission), min_size=1, max_size=max_commands).map(tuple)
    return st.builds(CommandPlan, steps, frames)
