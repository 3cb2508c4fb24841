"""`check_monitor`: the checker every registered monitor must pass.

Like Gymnasium's `env_checker`, it drives a monitor through a short scripted
episode on a mission and states the value it found when something is off:

* interface — registered under its `name`, buildable from the mission alone
  and by `make_monitor`, documented; every decision a `Decision` that judges
  u_nom, names its violation iff it rejects, proposes no replacement when it
  accepts, and a finite command on the road when it proposes one;
* plans — `check_plan` of u_nom held (`CommandPlan.held`) is None (the
  monitor does not predict) or judges it as `decide` just did;
* determinism — the same episode gives the same decisions on a second
  instance (timings aside);
* reset — after `reset()` the episode gives the decisions of a fresh instance;
* fail-safe — with any non-finite number in the input (ego, other vehicles,
  time, fuel, the command) the monitor rejects (the assurance loop then runs
  the emergency law). Monitors in `FAIL_SAFE_EXEMPT` are exempt by definition.

The episode (`scripted_episode`) exercises stateful monitors: a free road,
a slower leader closing in, the leader pulling away, a lane change.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np

from rtaa.errors import MonitorCheckError
from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import MONITORS, Decision, Monitor, make_monitor
from rtaa.spec.mission import Mission

__all__ = [
    "FAIL_SAFE_EXEMPT",
    "check_monitor",
    "same_decision",
    "scripted_episode",
]

FAIL_SAFE_EXEMPT = frozenset({"none"})
"""Monitors that run every command by definition: no assurance has no fail-safe."""


def scripted_episode(mission: Mission) -> list[tuple[MonitorInput, Command]]:
    """(input, u_nom) pairs of a short episode on `mission`, one decision period apart.

    The ego starts at the mission's start; a vehicle ahead in its lane is far
    (steps 0–1), then 8 m ahead and 10 m/s slower (steps 2–3), then far again
    (steps 4–9); the planner asks to change to a neighbouring lane at step 6.
    """
    road, start, step = mission.road, mission.start, mission.monitor.step
    speed = min(start.speed, road.speed_limit)
    lane = min(max(start.lane, 0), road.lanes - 1)
    neighbour = lane + 1 if lane + 1 < road.lanes else max(lane - 1, 0)
    y = road.lane_center(lane)
    episode = []
    for k in range(10):
        x = start.position + k * step * speed
        headway = 8.0 if k in (2, 3) else 150.0
        leader_speed = max(speed - 10.0, 0.0) if k in (2, 3) else speed
        leader = (x + mission.vehicle.length + headway, y, leader_speed, leader_speed, 0.0, lane)
        inp = MonitorInput(
            time=k * step,
            fuel=1e-3 * k,
            x=x,
            y=y,
            heading=0.0,
            speed=speed,
            lane=lane,
            target_lane=lane,
            target_speed=speed,
            others=OtherVehicles.from_rows([leader]),
            visited=frozenset(),
            goal_reached=False,
        )
        episode.append((inp, Command(neighbour if k == 6 else lane, speed)))
    return episode


def _corrupted(inp: MonitorInput, u_nom: Command) -> Iterator[tuple[str, MonitorInput, Command]]:
    """The input and command with one number made non-finite, named."""
    for name, value in (("x", math.nan), ("y", math.inf), ("speed", math.nan),
                        ("heading", -math.inf), ("time", math.nan), ("fuel", math.inf)):
        changes: dict[str, object] = {name: value}
        yield f"{name}={value}", dataclasses.replace(inp, **changes), u_nom  # type: ignore[arg-type]
    rows = [(math.nan, inp.y, inp.speed, inp.speed, 0.0, inp.lane)]
    yield "other x=nan", dataclasses.replace(inp, others=OtherVehicles.from_rows(rows)), u_nom
    yield "u_nom speed=nan", inp, Command(u_nom.target_lane, math.nan)


def _same_number(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _same_command(a: Command, b: Command) -> bool:
    return a.target_lane == b.target_lane and _same_number(a.target_speed, b.target_speed)


def same_decision(a: Decision, b: Decision) -> bool:
    """Equal decisions, timing aside (NaNs count as equal to NaNs)."""
    if a.accepted != b.accepted:
        return False
    if not _same_command(a.nominal, b.nominal):
        return False
    if a.replacement is None or b.replacement is None:
        if (a.replacement is None) != (b.replacement is None):
            return False
    elif not _same_command(a.replacement, b.replacement):
        return False
    if a.violation is None or b.violation is None:
        if (a.violation is None) != (b.violation is None):
            return False
    else:
        va, vb = a.violation, b.violation
        if (va.predicate, va.region, va.step) != (vb.predicate, vb.region, vb.step):
            return False
        if not _same_number(va.margin, vb.margin):
            return False
    if a.successors is None or b.successors is None:
        return a.successors is None and b.successors is None
    return bool(np.array_equal(a.successors, b.successors, equal_nan=True))


def _fail(name: str, message: str) -> MonitorCheckError:
    return MonitorCheckError(f"monitor {name!r}: {message}")


def _check_decision(
    name: str, where: str, decision: object, u_nom: Command, mission: Mission
) -> None:
    if not isinstance(decision, Decision):
        raise _fail(name, f"{where}: decide returned {type(decision).__name__}, not a Decision")
    if not _same_command(decision.nominal, u_nom):
        raise _fail(name, f"{where}: judged {decision.nominal}, but u_nom was {u_nom}")
    if decision.accepted:
        if decision.replacement is not None or decision.violation is not None:
            raise _fail(name, f"{where}: accepted, but replaces it by {decision.replacement} "
                              f"with violation {decision.violation} (u_nom {u_nom})")
        return
    if decision.violation is None:
        raise _fail(name, f"{where}: rejected without naming a violation")
    if decision.replacement is not None:
        _check_safe_command(name, where, decision.replacement, mission)


def _check_safe_command(name: str, where: str, command: Command, mission: Mission) -> None:
    on_road = 0 <= command.target_lane < mission.road.lanes
    if not (command.is_finite() and on_road):
        raise _fail(name, f"{where}: rejected, but proposes {command} (needs a finite target "
                          f"speed and a lane in 0..{mission.road.lanes - 1})")


def _run(name: str, monitor: Monitor, mission: Mission) -> list[Decision]:
    decisions = []
    for k, (inp, u_nom) in enumerate(scripted_episode(mission)):
        decision = monitor.decide(inp, u_nom)
        _check_decision(name, f"step {k}", decision, u_nom, mission)
        _check_held_plan(name, f"step {k}", monitor, inp, u_nom, decision)
        decisions.append(decision)
    return decisions


def _check_held_plan(
    name: str, where: str, monitor: Monitor, inp: MonitorInput, u_nom: Command,
    decision: Decision,
) -> None:
    checked = monitor.check_plan(inp, CommandPlan.held(u_nom))
    if checked is None:
        return
    if not isinstance(checked, Decision):
        raise _fail(name, f"{where}: check_plan returned {type(checked).__name__}, "
                          "not a Decision or None")
    if not same_decision(dataclasses.replace(checked, elapsed=0.0),
                         dataclasses.replace(decision, elapsed=0.0)):
        raise _fail(name, f"{where}: check_plan of {u_nom} held gave {checked.reason}, "
                          f"but decide gave {decision.reason}")


def _compare(name: str, what: str, expected: list[Decision], found: list[Decision]) -> None:
    for k, (a, b) in enumerate(zip(expected, found, strict=True)):
        if not same_decision(a, b):
            raise _fail(name, f"{what}: step {k} gave {b.reason} → {b.replacement}, "
                              f"expected {a.reason} → {a.replacement}")


def check_monitor(monitor_cls: type[Monitor], mission: Mission) -> None:
    """Raise `MonitorCheckError` unless `monitor_cls` keeps the monitor contract on `mission`."""
    name = monitor_cls.name
    if not name or MONITORS.get(name) is not monitor_cls:
        raise _fail(name or monitor_cls.__name__, "is not registered under its name "
                    f"(registered: {', '.join(sorted(MONITORS))})")
    if not (monitor_cls.__doc__ or "").strip():
        raise _fail(name, "has no docstring")
    # Two instances in all: monitors may compile their prediction on construction.
    monitor = make_monitor(name, mission)
    if not isinstance(monitor, monitor_cls):
        raise _fail(name, f"make_monitor built a {type(monitor).__name__}")
    first = _run(name, monitor, mission)
    _compare(name, "a second instance", first, _run(name, monitor_cls(mission), mission))
    monitor.reset()
    _compare(name, "after reset()", first, _run(name, monitor, mission))
    if name in FAIL_SAFE_EXEMPT:
        return
    for k, (inp, u_nom) in enumerate(scripted_episode(mission)):
        for what, bad_inp, bad_u in _corrupted(inp, u_nom):
            decision = monitor.decide(bad_inp, bad_u)
            where = f"step {k} with {what}"
            _check_decision(name, where, decision, bad_u, mission)
            if decision.accepted:
                raise _fail(name, f"{where}: accepted a non-finite input")
    monitor.reset()
    _compare(name, "reset() after non-finite inputs", first, _run(name, monitor, mission))
