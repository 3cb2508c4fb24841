"""`WorldState`: the world at a decision instant, as `MissionEnv.world_state` returns it.

It is the monitor's own input type, `rtaa.model.state.MonitorInput` (ego
state, `OtherVehicles` arrays, mission progress z_t): the world hands monitors,
planners and the oracle exactly what a monitor reads, with no conversion.
"""

from __future__ import annotations

from typing import TypeAlias

from rtaa.model.state import MonitorInput, OtherVehicles

__all__ = ["OtherVehicles", "WorldState"]

WorldState: TypeAlias = MonitorInput
"""Ego state, other vehicles and mission progress at one instant."""
