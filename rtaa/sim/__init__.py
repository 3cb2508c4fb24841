"""The highway-env world of a mission, and planners that drive it.

Importing this package registers the gymnasium env ``rtaa/Mission-v0``
(kwargs: ``mission=`` a compiled `Mission` or ``spec=`` a ``.mission`` path).
"""

from __future__ import annotations

import gymnasium

from rtaa.sim.env import MissionEnv
from rtaa.sim.observation import ObservationLayout
from rtaa.sim.progress import Cause, MissionStatus
from rtaa.sim.state import OtherVehicles, WorldState

__all__ = [
    "ENV_ID",
    "Cause",
    "MissionEnv",
    "MissionStatus",
    "ObservationLayout",
    "OtherVehicles",
    "WorldState",
]

ENV_ID = "rtaa/Mission-v0"
"""The gymnasium id of `MissionEnv`."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="rtaa.sim.env:MissionEnv")
