"""`MonitorInput`: the world at a decision instant as plain numbers and arrays.

This is what planners, monitors, fallbacks and the ground-truth oracle read; it
holds no simulator object, so a monitor built on it can guard highway-env,
another simulator or a real vehicle. Lanes are indices (0 = leftmost);
positions in m, speeds in m/s, headings in rad, time in s, fuel in L.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = ["MonitorInput", "OtherVehicles", "input_is_finite", "physical_state_is_finite"]


_TABLE_ROWS = ("x", "y", "vx", "speed", "heading")


def _frozen(values: npt.ArrayLike, dtype: type) -> np.ndarray:
    array: np.ndarray = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class OtherVehicles:
    """The other vehicles, one array entry per vehicle (arrays are read-only).

    The five numbers of each vehicle are also kept as one contiguous table,
    `table`, whose rows the named arrays are: a monitor copies all of them with
    one block copy.
    """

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
    table: np.ndarray | None = field(init=False, repr=False, compare=False)
    """(5, n) read-only float table with rows x, y, vx, speed, heading (the named
    arrays are views of it); None when those arrays are not all of one length n."""

    def __post_init__(self) -> None:
        rows = [getattr(self, name) for name in _TABLE_ROWS]
        one_length = len({np.shape(row) for row in rows}) == 1 and np.ndim(rows[0]) == 1
        table = _frozen(rows, float) if one_length else None
        # The named arrays become the table's rows (views), or stay apart without one.
        for name, row in zip(_TABLE_ROWS, rows if table is None else table, strict=True):
            object.__setattr__(self, name, _frozen(row, float) if table is None else row)
        object.__setattr__(self, "lane", _frozen(self.lane, int))
        object.__setattr__(self, "table", table)

    def __reduce__(self) -> tuple[type[OtherVehicles], tuple[np.ndarray, ...]]:
        # Rebuilt through the constructor, so that a copy's arrays are again rows of its table.
        return OtherVehicles, (self.x, self.y, self.vx, self.speed, self.heading, self.lane)

    @classmethod
    def from_rows(cls, rows: list[tuple[float, float, float, float, float, int]]) -> OtherVehicles:
        """Build from (x, y, vx, speed, heading, lane) rows."""
        table = np.array(rows, dtype=float).reshape(-1, 6)
        x, y, vx, speed, heading, lane = table.T
        return cls(x=x, y=y, vx=vx, speed=speed, heading=heading, lane=lane)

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


def physical_state_is_finite(inp: MonitorInput) -> bool:
    """True when the ego's state, its held command and every other vehicle are finite numbers."""
    ego = (inp.x, inp.y, inp.heading, inp.speed, inp.target_speed)
    if not all(math.isfinite(value) for value in ego):
        return False
    others = inp.others
    if others.table is not None:  # the five arrays as one block
        return bool(np.isfinite(others.table).all())
    arrays = (others.x, others.y, others.vx, others.speed, others.heading)
    return all(bool(np.all(np.isfinite(values))) for values in arrays)


def input_is_finite(inp: MonitorInput) -> bool:
    """True when the physical state and the mission progress (time, fuel) are finite.

    The fail-safe rule of every monitor and fallback: any non-finite number is a
    reason to reject, whether or not the reader uses that field.
    """
    return math.isfinite(inp.time) and math.isfinite(inp.fuel) and physical_state_is_finite(inp)
