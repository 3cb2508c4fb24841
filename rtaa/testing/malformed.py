"""Hypothesis strategies for malformed monitor input: wrong types, shapes, ranges.

`malformed_decisions(mission)` draws a well-formed (x_t, z_t) and command from
`rtaa.testing.monitor`, then breaks exactly one thing about them, and says what
(`kind`): a monitor must reject every one of them with an ``input`` violation,
and never raise. The kinds:

- the command: lane 1.5, ``"1"``, ``None``, −1, the road's lane count (one past
  the last lane) or 99; speed ``"fast"``; not a `Command` at all;
- the ego: ``x`` as a string or ``None``; lane −1, 99 or 1.5; target lane 99;
  ``goal_reached`` as a string;
- the progress: ``visited`` naming a checkpoint the mission lacks, or a list;
- the others: arrays of different lengths, or not `OtherVehicles`;
- no input at all (``None``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from hypothesis import strategies as st

from rtaa.errors import UnknownName
from rtaa.model.command import Command
from rtaa.model.state import OtherVehicles
from rtaa.spec.mission import Mission
from rtaa.testing.monitor import commands, monitor_inputs

__all__ = ["MALFORMED_KINDS", "malformed", "malformed_decisions"]

MALFORMED_KINDS = (
    "command lane 1.5", "command lane str", "command lane None", "command lane -1",
    "command lane lanes", "command lane 99", "command speed str", "command not a Command",
    "ego x str", "ego x None", "ego lane -1", "ego lane 99", "ego lane 1.5",
    "target lane 99", "goal_reached str", "visited unknown", "visited list",
    "others lengths", "others not OtherVehicles", "input None",
)
"""Every way `malformed_decisions` breaks an input."""


def _uneven() -> OtherVehicles:
    two, one = np.array([10.0, 20.0]), np.array([0.0])
    return OtherVehicles(x=two, y=one, vx=two, speed=two, heading=np.zeros(2),
                         lane=np.zeros(2, dtype=int))


def malformed(kind: str, inp: Any, u: Command, mission: Mission) -> tuple[Any, Any]:
    """(`inp`, `u`) broken in the way `kind` (one of `MALFORMED_KINDS`) names."""
    lanes = mission.road.lanes
    command_lanes: dict[str, Any] = {
        "command lane 1.5": 1.5, "command lane str": "1", "command lane None": None,
        "command lane -1": -1, "command lane lanes": lanes, "command lane 99": 99,
    }
    if kind in command_lanes:
        return inp, Command(command_lanes[kind], u.target_speed)
    ego: dict[str, dict[str, Any]] = {
        "ego x str": {"x": "12.0"}, "ego x None": {"x": None}, "ego lane -1": {"lane": -1},
        "ego lane 99": {"lane": 99}, "ego lane 1.5": {"lane": 1.5},
        "target lane 99": {"target_lane": 99}, "goal_reached str": {"goal_reached": "no"},
        "visited unknown": {"visited": frozenset({"NO_SUCH_CHECKPOINT"})},
        "visited list": {"visited": []}, "others lengths": {"others": _uneven()},
        "others not OtherVehicles": {"others": [(10.0, 0.0, 20.0, 20.0, 0.0, 0)]},
    }
    if kind in ego:
        return dataclasses.replace(inp, **ego[kind]), u
    if kind == "command speed str":
        return inp, Command(u.target_lane, "fast")  # type: ignore[arg-type]
    if kind == "command not a Command":
        return inp, (u.target_lane, u.target_speed)
    if kind == "input None":
        return None, u
    raise UnknownName("malformed kind", kind, MALFORMED_KINDS, "known")


@st.composite
def malformed_decisions(draw: st.DrawFn, mission: Mission) -> tuple[Any, Any, str]:
    """(input, command, kind): a drawn decision for `mission` broken in one way."""
    inp = draw(monitor_inputs(mission, max_vehicles=3))
    u = draw(commands(mission))
    kind = draw(st.sampled_from(MALFORMED_KINDS))
    broken_inp, broken_u = malformed(kind, inp, u, mission)
    return broken_inp, broken_u, kind
