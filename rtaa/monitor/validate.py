"""The monitor's input validated, not trusted: types, shapes and ranges.

Every registered monitor (except ``none``, which by definition accepts
anything) calls `reject_malformed` first: for a malformed (x_t, z_t) or u_nom
it returns a rejection with an ``input`` violation and the emergency command
(brake in the best-known lane), and never raises. Non-finite numbers are the
existing fail-safe check's (`rtaa.fallback.base.input_is_finite`); this is
what that check cannot see: a command lane of 1.5 or ``"1"``, an ego ``x``
given as a string, a lane off the road, a ``visited`` set naming a checkpoint
the mission does not have, other-vehicle arrays of different lengths, or no
input at all.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Decision, Violation
from rtaa.spec.mission import Mission

__all__ = ["input_problem", "reject_malformed"]

_NUMBERS = ("time", "fuel", "x", "y", "heading", "speed", "target_speed")
_OTHER_ARRAYS = ("x", "y", "vx", "speed", "heading", "lane")


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_lane(value: Any, lanes: int) -> bool:
    if not _is_number(value):
        return False
    if isinstance(value, numbers.Integral):
        return 0 <= int(value) < lanes
    return math.isfinite(value) and float(value).is_integer() and 0 <= value < lanes


def _lane_problem(what: str, value: Any, lanes: int) -> str | None:
    if _is_lane(value, lanes):
        return None
    return f"{what} {value!r} is not a lane of the road (0 .. {lanes - 1})"


def _others_problem(others: Any) -> str | None:
    if not isinstance(others, OtherVehicles):
        return f"others is a {type(others).__name__}, not OtherVehicles"
    shapes = {name: np.shape(getattr(others, name)) for name in _OTHER_ARRAYS}
    if len(set(shapes.values())) != 1 or len(next(iter(shapes.values()))) != 1:
        listed = ", ".join(f"{k} {v}" for k, v in shapes.items())
        return f"other-vehicle arrays must be 1-D of one length, found {listed}"
    return None


def input_problem(inp: Any, u_nom: Any, mission: Mission) -> str | None:
    """Why (`inp`, `u_nom`) is not a well-formed monitor input for `mission`, or None."""
    lanes = mission.road.lanes
    if not isinstance(u_nom, Command):
        return f"the command is a {type(u_nom).__name__}, not a Command"
    if (why := _lane_problem("command lane", u_nom.target_lane, lanes)) is not None:
        return why
    if not _is_number(u_nom.target_speed):
        return f"command speed {u_nom.target_speed!r} is not a number"
    if not isinstance(inp, MonitorInput):
        return f"the input is a {type(inp).__name__}, not a MonitorInput"
    for name in _NUMBERS:
        if not _is_number(getattr(inp, name)):
            return f"ego {name} {getattr(inp, name)!r} is not a number"
    for name in ("lane", "target_lane"):
        if (why := _lane_problem(f"ego {name}", getattr(inp, name), lanes)) is not None:
            return why
    if not isinstance(inp.goal_reached, bool | np.bool_):
        return f"goal_reached {inp.goal_reached!r} is not a bool"
    if not isinstance(inp.visited, set | frozenset):
        return f"visited is a {type(inp.visited).__name__}, not a set of checkpoint names"
    unknown = set(inp.visited) - {c.name for c in mission.checkpoints}
    if unknown:
        return f"visited names checkpoints the mission does not have: {sorted(map(str, unknown))}"
    return _others_problem(inp.others)


def _emergency(inp: Any, u_nom: Any, mission: Mission) -> Command:
    """Brake in the best-known lane: the ego's, else its target's, else the start's."""
    lanes = mission.road.lanes
    for name in ("lane", "target_lane"):
        value: Any = getattr(inp, name, None)
        if _is_lane(value, lanes):
            return Command(int(value), 0.0)
    return Command(mission.start.lane, 0.0)


def reject_malformed(inp: Any, u_nom: Any, mission: Mission) -> Decision | None:
    """A rejection (``input`` violation, emergency command) when the input is
    malformed; None when it is well formed. Never raises."""
    try:
        why = input_problem(inp, u_nom, mission)
    except Exception as error:  # a value whose own methods fail is malformed too
        why = f"{type(error).__name__}: {error}"
    if why is None:
        return None
    nominal = u_nom if isinstance(u_nom, Command) else Command(mission.start.lane, 0.0)
    violation = Violation(f"input: {why}", "input", 0, math.nan)
    return Decision(False, _emergency(inp, u_nom, mission), nominal, violation)
