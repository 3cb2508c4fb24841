"""The highway-env world of a mission: its config dict, road, ego and traffic.

This module is the boundary to highway-env. `highway_config` is the one place
where a typed `Mission` becomes highway-env's config dict; everything that
builds the scene (`build_road`, `place_ego`, `spawn_traffic`) reads that dict,
as highway-env's own environments do, so a campaign can override a key (e.g.
``vehicles_count``) through ``reset(options={"config": ...})``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.graphics import VehicleGraphics
from highway_env.vehicle.kinematics import Vehicle

from rtaa.model.vehicle import frames_per_period
from rtaa.sim.road import MissionRoad
from rtaa.spec.mission import Mission

__all__ = [
    "ROAD_NODES",
    "SPEED_CAP",
    "build_road",
    "default_decisions",
    "frames_per_decision",
    "highway_config",
    "max_decisions",
    "place_ego",
    "spawn_traffic",
]

ROAD_NODES = ("start", "end")
"""The two nodes of the single straight road segment."""

SPEED_CAP = Vehicle.MAX_SPEED
"""Highest speed a command may ask for, m/s: highway-env's own cap."""

_STEP_LIMIT_SLACK = 1.5
"""Step limit as a multiple of the time budget (or of the time at a quarter of
the speed limit when there is none): the budget normally ends a slow episode
first, the limit only guards against an endless one."""


def frames_per_decision(mission: Mission) -> int:
    """Simulation frames in one decision period (`mission.monitor.step`).

    Raises `ConfigError` when the period is not a whole number of frames, since a
    command would otherwise be held for a period that drifts from the monitor's.
    """
    return frames_per_period(mission.simulation.frequency, mission.monitor.step)


def highway_config(mission: Mission) -> dict[str, Any]:
    """highway-env's config dict for `mission`: the only Mission → dict translation.

    Keys beyond highway-env's own describe the road and the ego's start, in SI
    units; `MissionEnv.default_config` lists every accepted key.
    """
    road, start = mission.road, mission.start
    if mission.budget.time is not None:
        duration = _STEP_LIMIT_SLACK * mission.budget.time
    else:
        duration = _STEP_LIMIT_SLACK * road.length / (0.25 * road.speed_limit)
    return {
        "simulation_frequency": mission.simulation.frequency,
        "policy_frequency": 1.0 / mission.monitor.step,
        "frames_per_decision": frames_per_decision(mission),
        "duration": duration,
        "lanes_count": road.lanes,
        "lane_width": road.lane_width,
        "road_length": road.length,
        "speed_limit": road.speed_limit,
        "vehicles_count": mission.traffic.vehicles,
        "vehicles_density": mission.traffic.density,
        "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
        "initial_lane_id": start.lane,
        "initial_position": start.position,
        "initial_speed": start.speed,
    }


def build_road(config: dict[str, Any], np_random: np.random.Generator) -> Road:
    """A straight road of ``lanes_count`` lanes, ``lane_width`` wide, from x = 0 to ``road_length``
    (a `MissionRoad`: highway-env's `Road`, faster, with the same results).

    Lane i is centred at y = i × lane_width (lane 0 leftmost), as in `Mission`.
    """
    lanes, width = int(config["lanes_count"]), float(config["lane_width"])
    length, limit = float(config["road_length"]), float(config["speed_limit"])
    network = RoadNetwork()
    for lane in range(lanes):
        line_types = (
            LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
            LineType.CONTINUOUS_LINE if lane == lanes - 1 else LineType.NONE,
        )
        network.add_lane(
            *ROAD_NODES,
            StraightLane(
                [0.0, lane * width],
                [length, lane * width],
                width=width,
                line_types=line_types,
                speed_limit=limit,
            ),
        )
    return MissionRoad(network=network, np_random=np_random, record_history=False)


def place_ego(road: Road, config: dict[str, Any]) -> ControlledVehicle:
    """The ego: a `ControlledVehicle` at the mission start, holding its lane and speed.

    highway-env's lane and speed controllers track `target_lane_index` and
    `target_speed`, which `MissionEnv` sets from each command.
    """
    lane_index = (*ROAD_NODES, int(config["initial_lane_id"]))
    lane = road.network.get_lane(lane_index)
    x0 = float(config["initial_position"])
    ego = ControlledVehicle(
        road,
        lane.position(x0, 0.0),
        heading=lane.heading_at(x0),
        speed=float(config["initial_speed"]),
        target_lane_index=lane_index,
    )
    # Not an MDPVehicle, so highway-env would not paint it as the ego by itself.
    ego.color = VehicleGraphics.EGO_COLOR
    road.vehicles.append(ego)
    return ego


def spawn_traffic(road: Road, config: dict[str, Any]) -> None:
    """``vehicles_count`` IDM/MOBIL vehicles ahead of the ego, highway-env style.

    Each vehicle is placed by `create_random` behind-to-front with spacing
    1/``vehicles_density``, on a random lane at 70–80 % of the speed limit,
    all drawn from ``road.np_random`` so the scene is fixed by the seed.
    """
    vehicle_type = utils.class_from_path(config["other_vehicles_type"])
    for _ in range(int(config["vehicles_count"])):
        vehicle = vehicle_type.create_random(road, spacing=1.0 / config["vehicles_density"])
        vehicle.randomize_behavior()
        road.vehicles.append(vehicle)


def max_decisions(config: dict[str, Any]) -> int:
    """The step limit: decisions in ``duration`` seconds."""
    return max(1, math.ceil(config["duration"] * config["policy_frequency"] - 1e-9))


def default_decisions(mission: Mission) -> int:
    """The decisions an episode of `mission` may take when no limit is given: the
    world's own step limit, from the time budget (`max_decisions`)."""
    return max_decisions(highway_config(mission))
