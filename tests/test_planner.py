"""The rule-based mission planner: completes missions, keeps out of restricted lanes,
keeps its distance, plans the same from observations as from world states."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shared import SPECS, ordered_world

from rtaa.model.command import Command
from rtaa.sim import MissionEnv, OtherVehicles, WorldState
from rtaa.sim.planner import PLANNERS, RulePlanner
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import (
    Goal,
    Mission,
    Traffic,
)


def run(env: MissionEnv, planner: RulePlanner, seed: int) -> tuple[dict, list[WorldState]]:
    """One planned episode: the last info and the world state at every decision."""
    env.reset(seed=seed)
    planner.reset()
    states = []
    for _ in range(200):
        states.append(env.world_state())
        _, _, terminated, truncated, info = env.step(planner.plan(states[-1]))
        if terminated or truncated:
            return info, states
    raise AssertionError("episode did not end")


def state(**changes: object) -> WorldState:
    """The ego alone in lane 1 at 100 m, 20 m/s, settled."""
    base = WorldState(
        time=5.0, fuel=0.01, x=100.0, y=4.0, heading=0.0, speed=20.0, lane=1,
        target_lane=1, target_speed=20.0, others=OtherVehicles.from_rows([]),
        visited=frozenset(), goal_reached=False,
    )
    return dataclasses.replace(base, **changes)


@pytest.mark.sim
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rule_planner_completes_a_small_mission_in_traffic(ordered: Mission, seed: int) -> None:
    mission = ordered
    info, states = run(MissionEnv(mission=mission), RulePlanner(mission), seed)
    assert info["cause"] == "success"
    assert info["visited"] == ("A", "B")
    # It stayed out of lanes 1..2 over R's stretch at every decision, too.
    for s in states:
        if 180.0 <= s.x <= 260.0:
            assert s.lane in (0, 3)


@pytest.mark.sim
def test_rule_planner_completes_the_shipped_adjacent_early_layout() -> None:
    mission = load_mission(SPECS / "adjacent_early.mission")
    info, _ = run(MissionEnv(mission=mission), PLANNERS["rule"](mission), seed=0)
    assert info["cause"] == "success"


@pytest.mark.sim
def test_plans_the_same_from_an_observation_as_from_the_world_state() -> None:
    mission = ordered_world(traffic=Traffic(vehicles=5))
    env = MissionEnv(mission=mission, seed=3, neighbours=5)
    layout = env.observation_type.layout
    by_state, by_obs = RulePlanner(mission), RulePlanner(mission, layout=layout)
    obs, _ = env.reset(seed=3)
    for _ in range(12):
        from_state = by_state.plan(env.world_state())
        from_obs = by_obs.plan(obs)
        assert from_obs.target_lane == from_state.target_lane
        assert from_obs.target_speed == pytest.approx(from_state.target_speed, abs=1e-6)
        obs, _, terminated, truncated, _ = env.step(from_state)
        if terminated or truncated:
            break


def test_rejects_planning_from_an_observation_without_a_layout(ordered: Mission) -> None:
    with pytest.raises(ValueError, match="layout"):
        RulePlanner(ordered).plan(np.zeros(40))


def test_heads_for_the_next_checkpoint_lane_before_its_range() -> None:
    command = RulePlanner(ordered_world(restricted=())).plan(state(x=20.0))
    assert command.target_lane == 0


def test_leaves_a_restricted_lane_before_its_stretch() -> None:
    mission = ordered_world(checkpoints=(), order=(), goal=Goal(430.0))
    command = RulePlanner(mission).plan(state(x=130.0))  # R starts 50 m ahead on lanes 1..2
    assert command.target_lane == 0


def test_slows_down_before_a_restricted_stretch_when_boxed_in() -> None:
    # Lane 0 is occupied right beside the ego: it cannot leave lane 1 yet.
    mission = ordered_world(checkpoints=(), order=(), goal=Goal(430.0))
    beside = OtherVehicles.from_rows([(141.0, 0.0, 20.0, 20.0, 0.0, 0)])
    command = RulePlanner(mission).plan(state(x=140.0, others=beside))
    assert command.target_lane == 1
    assert command.target_speed < 20.0


def test_keeps_its_distance_to_a_slow_leader() -> None:
    mission = ordered_world(checkpoints=(), order=(), restricted=(), goal=Goal(430.0))
    lanes = [(125.0, 4.0, 10.0, 10.0, 0.0, 1), (110.0, 0.0, 10.0, 10.0, 0.0, 0),
             (110.0, 8.0, 10.0, 10.0, 0.0, 2)]
    command = RulePlanner(mission).plan(state(others=OtherVehicles.from_rows(lanes)))
    assert command.target_lane == 1  # both neighbours are blocked
    assert command.target_speed < 12.0


def test_overtakes_a_slow_leader_when_a_neighbour_lane_is_free() -> None:
    mission = ordered_world(checkpoints=(), order=(), restricted=(), goal=Goal(430.0))
    leader = OtherVehicles.from_rows([(130.0, 4.0, 12.0, 12.0, 0.0, 1)])
    command = RulePlanner(mission).plan(state(others=leader))
    assert command.target_lane in (0, 2)


def test_cruises_just_under_the_speed_limit_on_a_free_road() -> None:
    mission = ordered_world(checkpoints=(), order=(), restricted=(), goal=Goal(430.0))
    planner = RulePlanner(mission)
    command = planner.plan(state(speed=24.0))
    assert command == Command(1, mission.road.speed_limit - planner.settings.speed_margin)


def test_rule_planner_is_registered(ordered: Mission) -> None:
    assert isinstance(PLANNERS["rule"](ordered), RulePlanner)
