"""Hand-built missions and samples shared by the automaton and reference-evaluator tests.

The two test files pin the same meaning from two sides, so they judge the very
same regions and traces.
"""

from __future__ import annotations

from typing import Any

from rtaa.spec.formula import AtRegion, Sample
from rtaa.spec.mission import Checkpoint, Goal, Mission, RestrictedRegion, Road, StartState

ROAD = Road(lanes=4, length=1500.0, speed_limit=30.0)
A = Checkpoint("A", lane=0, start=300.0, end=360.0)
B = Checkpoint("B", lane=1, start=500.0, end=560.0, deadline=30.0)
R1 = RestrictedRegion("R1", lanes=(2, 3), start=600.0, end=800.0)
AT_A = AtRegion("A", 0, 0, 300.0, 360.0)
AT_B = AtRegion("B", 1, 1, 500.0, 560.0)


def mission(**parts: Any) -> Mission:
    """A mission with only the given parts (goal far away unless given)."""
    defaults: dict[str, Any] = {"goal": Goal(start=1400.0)}
    return Mission("m", ROAD, StartState(1, 0.0, 20.0), **{**defaults, **parts})


def at(time: float, position: float, lane: int, *, dy: float = 0.0, **other: Any) -> Sample:
    """The vehicle at `position` in `lane` (y = lane centre + dy) at `time`."""
    values: dict[str, Any] = {"speed": 20.0, **other}
    return Sample(time, position, lane, lane * ROAD.lane_width + dy, **values)
