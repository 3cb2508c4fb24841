"""`MonitorInput`: the world at a decision instant as plain numbers and arrays.

This is what planners, monitors, fallbacks and the ground-truth oracle read; it
holds no simulator object, so a monitor built on it can guard highway-env,
another simulator or a real vehicle. Lanes are indices (0 = leftmost);
positions in m, speeds in m/s, headings in rad, time in s, fuel in L.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np

__all__ = ["MonitorInput", "OtherVehicles"]


def _frozen(values: np.ndarray, dtype: type) -> np.ndarray:
    array: np.ndarray = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class OtherVehicles:
    """The other vehicles, one array entry per vehicle (arrays are read-only)."""

    x: np.ndarray
    """Longitudinal position of the centre, m."""
    y: np.ndarray
    """Lateral position of the centre, m."""
    vx: np.ndarray
    """Longitudinal velocity, m/s."""
    speed: np.ndarray
    """Speed along the heading, m/s."""
    heading: np.ndarray
    """rad, 0 along +x."""
    lane: np.ndarray
    """Lane index (int)."""

    @classmethod
    def from_rows(cls, rows: list[tuple[float, float, float, float, float, int]]) -> OtherVehicles:
        """Build from (x, y, vx, speed, heading, lane) rows."""
        table = np.array(rows, dtype=float).reshape(-1, 6)
        return cls(
            x=_frozen(table[:, 0], float),
            y=_frozen(table[:, 1], float),
            vx=_frozen(table[:, 2], float),
            speed=_frozen(table[:, 3], float),
            heading=_frozen(table[:, 4], float),
            lane=_frozen(table[:, 5], int),
        )

    def __len__(self) -> int:
        return int(self.x.shape[0])


@dataclass(frozen=True)
class MonitorInput:
    """(x_t, z_t): ego state, other vehicles and mission progress at one instant."""

    time: float
    """Mission time since the start, s."""
    fuel: float
    """Fuel used since the start, L."""
    x: float
    y: float
    heading: float
    speed: float
    lane: int
    """The ego's current lane index."""
    target_lane: int
    """Lane of the command being held (differs from `lane` during a lane change)."""
    target_speed: float
    """Speed of the command being held, m/s."""
    others: OtherVehicles
    visited: frozenset[str]
    """Checkpoints visited so far."""
    goal_reached: bool
    mission_state: Hashable | None = None
    """The mission automaton's state (`rtaa.spec.automaton.MissionState`);
    None when rebuilt from an observation."""

    def ego_array(self) -> np.ndarray:
        """The ego as ``[x, y, heading, speed]``."""
        return np.array([self.x, self.y, self.heading, self.speed])
