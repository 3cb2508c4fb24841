"""`MissionRoad`: highway-env's `Road`, with its two quadratic loops made cheap, exactly.

Profiling a campaign rollout with 30 vehicles put 95 % of its time in
highway-env's `Road.act` and `Road.step`, and most of that in two loops over
all vehicle pairs:

- `Road.neighbour_vehicles` (each IDM/MOBIL vehicle asks it for its leader and
  follower, in its lane and in the lanes it considers) projects every vehicle on
  the searched lane (`lane.local_coordinates`, `lane.on_lane`) at every call.
  Within one frame the positions do not change, so `MissionRoad` computes each
  (lane, vehicle) projection once per frame, with the same lane methods, and
  runs highway-env's search over the stored values: the same floats, the same
  comparisons, the same result.
- `Road.step` calls `handle_collisions` for every pair, whose first test
  (`_is_colliding`'s "spherical pre-check") returns at once when the centres are
  farther apart than (diagonal_i + diagonal_j) / 2 + speed_i · dt. `MissionRoad`
  computes all pair distances at once and calls `handle_collisions`, in
  highway-env's order, for every pair that is not farther apart than that bound
  by more than a micrometre; the pairs it skips are ones highway-env's own
  pre-check returns on, so no collision, impact or crash flag can differ.

`tests/test_road.py` holds the two roads to the same trajectories, bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.objects import Landmark

__all__ = ["MissionRoad"]

_SKIP_MARGIN = 1e-6
"""m: a pair is skipped only when farther apart than highway-env's bound by this much
(far above the rounding difference of two ways of computing a distance)."""


class MissionRoad(Road):
    """highway-env's `Road` with per-frame lane projections and a vectorized collision
    pre-check; every result equals `Road`'s."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._projections: dict[tuple[int, int], tuple[float, float, bool]] = {}

    def __getstate__(self) -> dict[str, Any]:
        """A copy (`MissionEnv.clone`) starts with no stored projections."""
        state = self.__dict__.copy()
        state["_projections"] = {}
        return state

    def act(self) -> None:
        """Decide every vehicle's action (positions are fixed from here to `step`)."""
        self._projections.clear()
        super().act()

    def step(self, dt: float) -> None:
        """Step every vehicle, then handle the pairs that may collide, in `Road`'s order."""
        self._projections.clear()
        vehicles = self.vehicles
        for vehicle in vehicles:
            vehicle.step(dt)
        n = len(vehicles)
        near = np.zeros((n, n), dtype=bool)
        if n > 1:
            position = np.array([v.position for v in vehicles], dtype=float)
            half_diagonal = np.array([v.diagonal for v in vehicles], dtype=float) / 2
            reach = np.array([v.speed for v in vehicles], dtype=float) * dt
            gap = np.hypot(*(position[:, None, :] - position[None, :, :]).transpose(2, 0, 1))
            bound = half_diagonal[:, None] + half_diagonal[None, :] + reach[:, None]
            near = gap <= bound + _SKIP_MARGIN
        for i, vehicle in enumerate(vehicles):
            for j in range(i + 1, n):
                if near[i, j]:
                    vehicle.handle_collisions(vehicles[j], dt)
            for other in self.objects:
                vehicle.handle_collisions(other, dt)

    def _projection(self, lane: Any, vehicle: Any) -> tuple[float, float, bool]:
        """(s, lateral, on the lane with a 1 m margin) of `vehicle` on `lane`, once a frame."""
        key = (id(lane), id(vehicle))
        found = self._projections.get(key)
        if found is None:
            s, lateral = lane.local_coordinates(vehicle.position)
            on = lane.on_lane(vehicle.position, s, lateral, margin=1)
            found = self._projections[key] = (s, lateral, on)
        return found

    def neighbour_vehicles(self, vehicle: Any, lane_index: Any = None) -> tuple[Any, Any]:
        """`Road.neighbour_vehicles` over the frame's stored projections."""
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        if self.neighbour_vehicles_connected_lanes:  # not used by rtaa's one-segment road
            return super().neighbour_vehicles(vehicle, lane_index)
        lane = self.network.get_lane(lane_index)
        s = lane.local_coordinates(vehicle.position)[0]
        s_front = s_rear = None
        v_front = v_rear = None
        for v in self.vehicles + self.objects:
            if v is vehicle or isinstance(v, Landmark):
                continue
            s_v, _, on = self._projection(lane, v)
            if not on:
                continue
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front, v_front = s_v, v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear, v_rear = s_v, v
        return v_front, v_rear
