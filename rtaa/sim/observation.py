"""The flat observation vector of `MissionEnv` and its inverse.

Layout (float64, K = `neighbours`, C = number of checkpoints):

========================  =====================================================
slice                     fields
========================  =====================================================
``[0:7]``                 ego: x, y, heading, speed, lane, target lane, target
                          speed (the command being held)
``[7:7+6K]``              the K nearest other vehicles by distance, nearest
                          first, each: presence (1/0), dx, dy, dvx, heading,
                          lane; dx, dy, dvx relative to the ego; absent rows 0
``[7+6K:9+6K]``           mission time (s), fuel used (L)
``[9+6K:9+6K+C]``         visited flag (1/0) per checkpoint, declaration order
``[9+6K+C]``              goal reached (1/0)
========================  =====================================================

Headings are wrapped to [-π, π]; every entry is clipped into the Box bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from rtaa.sim.state import OtherVehicles, WorldState
from rtaa.sim.world import SPEED_CAP
from rtaa.spec.mission import Mission

__all__ = ["EGO_FIELDS", "VEHICLE_FIELDS", "ObservationLayout"]

EGO_FIELDS = ("x", "y", "heading", "speed", "lane", "target_lane", "target_speed")
"""Names of the ego block's entries."""
VEHICLE_FIELDS = ("presence", "dx", "dy", "dvx", "heading", "lane")
"""Names of each neighbour row's entries."""

_SPEED_BOUND = SPEED_CAP  # highway-env's speeds stay within ±40 m/s


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class ObservationLayout:
    """Where each quantity sits in the observation of one mission's env."""

    neighbours: int
    checkpoints: tuple[str, ...]
    lanes: int
    lane_width: float
    road_length: float
    time_bound: float
    """Largest mission time the Box admits, s."""
    fuel_bound: float
    """Largest fuel use the Box admits, L."""

    @classmethod
    def for_mission(cls, mission: Mission, neighbours: int, duration: float) -> ObservationLayout:
        """The layout for `mission` with `neighbours` rows and a step limit of `duration` s."""
        top_fuel = mission.vehicle.fuel_rate(_SPEED_BOUND, 10.0) * duration
        return cls(
            neighbours=neighbours,
            checkpoints=tuple(c.name for c in mission.checkpoints),
            lanes=mission.road.lanes,
            lane_width=mission.road.lane_width,
            road_length=mission.road.length,
            time_bound=duration + 10.0,
            fuel_bound=max(top_fuel, mission.budget.fuel or 0.0) * 2.0,
        )

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return len(EGO_FIELDS) + len(VEHICLE_FIELDS) * self.neighbours + 3 + len(self.checkpoints)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        length, top_lane = self.road_length, float(self.lanes - 1)
        width = self.lanes * self.lane_width
        ego_low = [-length, -width, -math.pi, -_SPEED_BOUND, 0.0, 0.0, 0.0]
        ego_high = [2 * length, 2 * width, math.pi, _SPEED_BOUND, top_lane, top_lane, _SPEED_BOUND]
        row_low = [0.0, -3 * length, -3 * width, -2 * _SPEED_BOUND, -math.pi, 0.0]
        row_high = [1.0, 3 * length, 3 * width, 2 * _SPEED_BOUND, math.pi, top_lane]
        flags = len(self.checkpoints) + 1
        low = ego_low + row_low * self.neighbours + [0.0, 0.0] + [0.0] * flags
        high = ego_high + row_high * self.neighbours + [self.time_bound, self.fuel_bound]
        high += [1.0] * flags
        return np.array(low), np.array(high)

    def space(self) -> spaces.Box:
        """The observation space (float64 Box)."""
        low, high = self._bounds()
        return spaces.Box(low=low, high=high, dtype=np.float64)

    def encode(self, world: WorldState) -> np.ndarray:
        """The observation of `world` (a new array)."""
        ego = [world.x, world.y, world.heading, world.speed, world.lane,
               world.target_lane, world.target_speed]
        rows = np.zeros((self.neighbours, len(VEHICLE_FIELDS)))
        others = world.others
        if len(others) and self.neighbours:
            dx, dy = others.x - world.x, others.y - world.y
            nearest = np.argsort(np.hypot(dx, dy), kind="stable")[: self.neighbours]
            n = nearest.size
            rows[:n, 0] = 1.0
            rows[:n, 1] = dx[nearest]
            rows[:n, 2] = dy[nearest]
            rows[:n, 3] = others.vx[nearest] - world.speed * math.cos(world.heading)
            rows[:n, 4] = others.heading[nearest]
            rows[:n, 5] = others.lane[nearest]
        flags = [float(name in world.visited) for name in self.checkpoints]
        obs = np.concatenate(
            [ego, rows.ravel(), [world.time, world.fuel], flags, [float(world.goal_reached)]]
        )
        obs[2] = _wrap(obs[2])
        heading_cols = slice(len(EGO_FIELDS) + 4, len(EGO_FIELDS) + 6 * self.neighbours, 6)
        obs[heading_cols] = _wrap(obs[heading_cols])
        low, high = self._bounds()
        return np.clip(obs, low, high)

    def decode(self, obs: np.ndarray) -> WorldState:
        """The `WorldState` an observation describes: only the K nearest vehicles, and no
        automaton state (`mission_state` is None)."""
        ego = obs[: len(EGO_FIELDS)]
        start = len(EGO_FIELDS)
        rows = obs[start : start + 6 * self.neighbours].reshape(self.neighbours, 6)
        rows = rows[rows[:, 0] > 0.5]
        x, y, heading, speed = (float(v) for v in ego[:4])
        vx_ego = speed * math.cos(heading)
        others = OtherVehicles.from_rows(
            [
                (x + r[1], y + r[2], vx_ego + r[3], (vx_ego + r[3]) / max(math.cos(r[4]), 1e-6),
                 r[4], round(r[5]))
                for r in rows
            ]
        )
        tail = obs[start + 6 * self.neighbours :]
        flags = tail[2 : 2 + len(self.checkpoints)]
        return WorldState(
            time=float(tail[0]),
            fuel=float(tail[1]),
            x=x,
            y=y,
            heading=heading,
            speed=speed,
            lane=round(ego[4]),
            target_lane=round(ego[5]),
            target_speed=float(ego[6]),
            others=others,
            visited=frozenset(n for n, f in zip(self.checkpoints, flags, strict=True) if f > 0.5),
            goal_reached=bool(tail[-1] > 0.5),
        )
