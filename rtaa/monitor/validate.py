"""The monitor's input validated, not trusted: types, shapes and ranges.

Every registered monitor (except ``none``, which by definition accepts
anything) calls `reject_malformed` first: for a malformed (x_t, z_t) or u_nom
it returns a rejection with an ``input`` violation (the assurance loop then
runs the emergency law), and never raises. Non-finite numbers are the
existing fail-safe check's (`rtaa.fallback.base.input_is_finite`); this is
what that check cannot see: a command lane of 1.5 or ``"1"``, an ego ``x``
given as a string, a lane off the road, a ``visited`` set naming a checkpoint
the mission does not have, other-vehicle arrays of different lengths, or no
input at all.
"""

from __future__ import annotations

import math
import numbers
import operator
from typing import Any

import numpy as np

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Decision, Violation
from rtaa.spec.mission import Mission

__all__ = ["input_problem", "reject_malformed"]

_NUMBERS = ("time", "fuel", "x", "y", "heading", "speed", "target_speed")
_OTHER_ARRAYS = ("x", "y", "vx", "speed", "heading", "lane")

# The decision path calls this every period: the usual types are decided by an
# exact type test, and only the rest go through the slower ABC check.
_GET_NUMBERS = operator.attrgetter(*_NUMBERS)
_PLAIN_NUMBERS = frozenset({float, int, np.float64, np.float32, np.int64, np.int32})
_PLAIN_INTS = frozenset({int, np.int64, np.int32})
_NAMES: dict[int, tuple[Mission, frozenset[str]]] = {}


def _is_number(value: Any) -> bool:
    if type(value) in _PLAIN_NUMBERS:
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _checkpoint_names(mission: Mission) -> frozenset[str]:
    kept = _NAMES.get(id(mission))
    if kept is None or kept[0] is not mission:
        kept = _NAMES[id(mission)] = (mission, frozenset(c.name for c in mission.checkpoints))
    return kept[1]


def _is_lane(value: Any, lanes: int) -> bool:
    if type(value) in _PLAIN_INTS:
        return 0 <= value < lanes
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
    table = others.table  # present exactly when the five float arrays are 1-D of one length
    if table is not None and np.shape(others.lane) == (table.shape[1],):
        return None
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
    values = _GET_NUMBERS(inp)
    for name, value in zip(_NUMBERS, values, strict=True):
        if type(value) not in _PLAIN_NUMBERS and not _is_number(value):
            return f"ego {name} {value!r} is not a number"
    for name, value in (("lane", inp.lane), ("target_lane", inp.target_lane)):
        if not _is_lane(value, lanes):
            return _lane_problem(f"ego {name}", value, lanes)
    if type(inp.goal_reached) is not bool and not isinstance(inp.goal_reached, np.bool_):
        return f"goal_reached {inp.goal_reached!r} is not a bool"
    if not isinstance(inp.visited, set | frozenset):
        return f"visited is a {type(inp.visited).__name__}, not a set of checkpoint names"
    names = _checkpoint_names(mission)
    if not inp.visited <= names:
        unknown = set(inp.visited) - names
        return f"visited names checkpoints the mission does not have: {sorted(map(str, unknown))}"
    return _others_problem(inp.others)


def reject_malformed(inp: Any, u_nom: Any, mission: Mission) -> Decision | None:
    """A rejection (``input`` violation) when the input is malformed; None when it is
    well formed. Never raises."""
    try:
        why = input_problem(inp, u_nom, mission)
    except Exception as error:  # a value whose own methods fail is malformed too
        why = f"{type(error).__name__}: {error}"
    if why is None:
        return None
    nominal = u_nom if isinstance(u_nom, Command) else Command(mission.start.lane, 0.0)
    violation = Violation(f"input: {why}", "input", 0, math.nan)
    return Decision(False, nominal, violation)
