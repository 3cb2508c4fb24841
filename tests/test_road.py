"""`MissionRoad` drives exactly as highway-env's `Road`: the same trajectories, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from highway_env.road.road import Road
from shared import SPECS

import rtaa.sim.world as world
from rtaa.sim.runner import Episode, RunSettings
from rtaa.spec.compile import load_mission

pytestmark = pytest.mark.sim


def _frames(mission, settings: RunSettings) -> list[np.ndarray]:
    """Every vehicle's (x, y, heading, speed, crashed) after every decision."""
    episode = Episode(mission, settings)
    frames = []

    def on_step(_record: object) -> None:
        road = episode.world.road
        frames.append(np.array([[*v.position, v.heading, v.speed, v.crashed]
                                for v in road.vehicles]))

    episode.run(on_step)
    return frames


@pytest.mark.parametrize(
    ("layout", "vehicles", "seed", "schedule"),
    [("adjacent_early", 30, 3, "restricted_persistent"),
     ("opposite_late", 15, 11, None),
     ("staggered_mid", 40, 5, "checkpoint_partial")],
)
def test_mission_road_gives_highway_envs_trajectories(
    monkeypatch: pytest.MonkeyPatch, layout: str, vehicles: int, seed: int, schedule: str | None
) -> None:
    mission = load_mission(SPECS / f"{layout}.mission")
    mission = dataclasses.replace(
        mission, traffic=dataclasses.replace(mission.traffic, vehicles=vehicles, density=2.0))
    settings = RunSettings(schedule=schedule, seed=seed, steps=25)
    fast = _frames(mission, settings)
    monkeypatch.setattr(world, "MissionRoad", Road)
    stock = _frames(mission, settings)
    assert len(fast) == len(stock) > 5
    for a, b in zip(fast, stock, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_clone_of_the_world_forgets_the_stored_projections() -> None:
    mission = load_mission(SPECS / "adjacent_early.mission")
    episode = Episode(mission, RunSettings(seed=0, steps=2))
    episode.run()
    road = episode.world.road
    road.neighbour_vehicles(road.vehicles[1])
    assert road._projections  # filled by the search
    assert episode.world.clone().road._projections == {}


@pytest.mark.parametrize("gap", [0.0, 2.0, 4.9, 5.0, 5.3, 8.0, 30.0])
def test_mission_road_handles_collisions_as_highway_env(gap: float) -> None:
    """Two cars `gap` m apart (centre to centre), the rear one fast: the same crash and
    impact flags on both roads, at distances around the pre-check's bound."""
    from highway_env.vehicle.kinematics import Vehicle

    mission = load_mission(SPECS / "adjacent_early.mission")
    flags = []
    for road_class in (world.MissionRoad, Road):
        network = world.build_road(world.highway_config(mission), np.random.default_rng(0)).network
        road = road_class(network=network, np_random=np.random.default_rng(0))
        lane = road.network.get_lane((*world.ROAD_NODES, 1))
        rear = Vehicle(road, lane.position(100.0, 0.0), speed=30.0)
        front = Vehicle(road, lane.position(100.0 + gap, 0.0), speed=0.0)
        road.vehicles += [rear, front]
        road.step(1 / 15)
        flags.append([(v.crashed, tuple(np.atleast_1d(v.impact if v.impact is not None else 0)))
                      for v in road.vehicles])
    assert flags[0] == flags[1]
