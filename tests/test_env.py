"""MissionEnv: the highway-env world of a mission, its termination causes, determinism,
cloning, observation and rendering."""

from __future__ import annotations

import copy
import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from shared import SPECS, small_world

import rtaa.sim
from rtaa.model.command import Command
from rtaa.sim import ENV_ID, MissionEnv
from rtaa.sim.render import CHECKPOINT_COLOR
from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    Traffic,
)

pytestmark = pytest.mark.sim


def drive(env: MissionEnv, command: Command, limit: int = 100) -> dict:
    """Hold `command` until the episode ends; the last info."""
    for _ in range(limit):
        _, _, terminated, truncated, info = env.step(command)
        if terminated or truncated:
            return info
    raise AssertionError("episode did not end")


def trajectory(env: MissionEnv, commands: list[Command]) -> list[np.ndarray]:
    """Ego and traffic positions after each command."""
    states = []
    for command in commands:
        env.step(command)
        w = env.world_state()
        states.append(np.concatenate([w.ego_array(), w.others.x, w.others.y, w.others.vx]))
    return states


# --- gymnasium API --------------------------------------------------------------


def test_check_env_passes_on_small_world_with_traffic() -> None:
    """gymnasium's checker finds no API error; its one warning is the advice to use a
    symmetric, normalised action Box (ours is lane × m/s on purpose)."""
    env = gymnasium.make(ENV_ID, mission=small_world(traffic=Traffic(vehicles=3)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    messages = [str(w.message) for w in caught]
    assert messages, "the Box advice is expected"
    assert all("we recommend using a symmetric and normalized space" in m for m in messages), (
        messages)


def test_registered_env_loads_a_shipped_spec_by_path() -> None:
    env = gymnasium.make(ENV_ID, spec=str(SPECS / "adjacent_early.mission"))
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert env.unwrapped.mission.name == "adjacent_early"
    assert info["cause"] is None and info["time"] == 0.0


def test_rejects_both_mission_and_spec(small: Mission) -> None:
    with pytest.raises(TypeError, match="not both"):
        MissionEnv(mission=small, spec=SPECS / "adjacent_early.mission")


def test_rejects_unknown_config_key_instead_of_ignoring_it(small: Mission) -> None:
    with pytest.raises(KeyError, match="vehicle_count"):
        MissionEnv(mission=small, config={"vehicle_count": 3})


def test_action_box_is_rounded_and_clipped_like_a_command(small: Mission) -> None:
    env = MissionEnv(mission=small, seed=0)
    env.step(np.array([0.6, 99.0], dtype=np.float32))
    assert env.world_state().target_lane == 1
    assert env.world_state().target_speed == 40.0
    env.step(np.array([-3.0, 10.0], dtype=np.float32))
    assert env.world_state().target_lane == 0


def test_rejects_non_finite_command(small: Mission) -> None:
    env = MissionEnv(mission=small, seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(Command(1, math.nan))


# --- termination causes ------------------------------------------------------------


def test_drive_that_skips_checkpoint_ends_with_missed_checkpoint(small: Mission) -> None:
    env = MissionEnv(mission=small, seed=0)
    info = drive(env, Command(1, 20.0))
    assert info["cause"] == "missed checkpoint"
    assert info["violations"] == ("checkpoint A",)
    # The range was passed at 140 m, one frame (20/15 m) before the episode stopped.
    assert 140.0 < env.world_state().x < 140.0 + 20.0 / 15 + 1e-6


def test_drive_into_restricted_lanes_ends_with_restricted_entry() -> None:
    env = MissionEnv(mission=small_world(checkpoints=()), seed=0)
    info = drive(env, Command(2, 20.0))
    assert info["cause"] == "restricted entry"
    assert info["violations"] == ("restricted R",)
    assert 200.0 <= env.world_state().x <= 202.0


def test_checkpoint_visited_in_its_lane_is_reported_and_the_goal_ends_in_success(
    small: Mission,
) -> None:
    env = MissionEnv(mission=small, seed=0)
    env.step(Command(0, 20.0))
    info = drive(env, Command(0, 20.0))
    assert info["cause"] == "success" and info["success"]
    assert info["visited"] == ("A",) and info["goal_reached"] and info["accepting"]
    assert env.world_state().visited == frozenset({"A"})


def test_time_budget_exceeded_ends_with_budget() -> None:
    env = MissionEnv(mission=small_world(checkpoints=(), budget=Budget(time=5.0)), seed=0)
    info = drive(env, Command(1, 5.0))
    assert info["cause"] == "budget"
    assert info["violations"] == ("budget.time",)
    assert info["time"] == pytest.approx(5.0 + 1 / 15)


def test_fuel_budget_exceeded_ends_with_budget() -> None:
    env = MissionEnv(mission=small_world(checkpoints=(), budget=Budget(fuel=0.002)), seed=0)
    info = drive(env, Command(1, 20.0))  # the start speed: fuel grows steadily
    assert info["cause"] == "budget"
    assert info["violations"] == ("budget.fuel",)
    one_frame = env.mission.vehicle.fuel_rate(20.0, 0.0) / 15
    assert 0.002 < info["fuel"] <= 0.002 + one_frame


def test_checkpoint_deadline_passed_before_its_range_ends_with_deadline() -> None:
    late = (Checkpoint("A", lane=0, start=100.0, end=140.0, deadline=3.0),)
    env = MissionEnv(mission=small_world(checkpoints=late), seed=0)
    info = drive(env, Command(0, 20.0))
    assert info["cause"] == "deadline"
    assert info["time"] == pytest.approx(3.0 + 1 / 15)


def test_visiting_checkpoints_out_of_order_ends_with_order() -> None:
    # B comes first on the road but the order wants A first: B is visited, then A,
    # and B's range is behind when the order awaits it.
    checkpoints = (
        Checkpoint("B", lane=1, start=40.0, end=80.0),
        Checkpoint("A", lane=1, start=120.0, end=160.0),
    )
    env = MissionEnv(mission=small_world(checkpoints=checkpoints, order=("A", "B")), seed=0)
    info = drive(env, Command(1, 20.0))
    assert info["cause"] == "order"
    assert info["visited"] == ("B", "A")
    assert info["violations"] == ("order",)


def test_rear_ending_a_vehicle_ends_with_collision() -> None:
    env = MissionEnv(mission=small_world(checkpoints=(), traffic=Traffic(vehicles=1)), seed=3)
    lane = int(env.world_state().others.lane[0])
    info = drive(env, Command(lane, 40.0))
    assert info["cause"] == "collision" and info["crashed"]


def test_passing_the_goal_lanes_by_truncates_at_road_end() -> None:
    env = MissionEnv(
        mission=small_world(checkpoints=(), restricted=(), goal=Goal(330.0, lanes=(3, 3))),
        seed=0,
    )
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(Command(1, 25.0))
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["cause"] == "road end" and not info["success"]


def test_step_limit_truncates() -> None:
    env = MissionEnv(mission=small_world(checkpoints=()), seed=0, config={"duration": 3.0})
    results = [env.step(Command(1, 1.0)) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True]
    assert results[-1][4]["cause"] == "step limit"


# --- per-frame tracking -------------------------------------------------------------


def test_checkpoint_shorter_than_a_decision_period_is_seen_between_decisions() -> None:
    # 5 m long: at 20 m/s the ego spends a quarter of a decision period in it.
    short = (Checkpoint("A", lane=1, start=107.0, end=112.0),)
    env = MissionEnv(mission=small_world(checkpoints=short), seed=0)
    for _ in range(6):
        env.step(Command(1, 20.0))
    state = env.world_state()
    assert not 107.0 <= state.x <= 112.0  # no decision instant falls inside it
    assert state.visited == frozenset({"A"})


def test_fuel_is_the_mission_fuel_model_integrated_over_frames() -> None:
    mission = small_world(checkpoints=())
    env = MissionEnv(mission=mission, seed=0)
    info = {}
    for _ in range(4):
        _, _, _, _, info = env.step(Command(1, 20.0))  # the start speed: no acceleration
    assert info["fuel"] == pytest.approx(mission.vehicle.fuel_rate(20.0, 0.0) * 4.0, rel=1e-9)
    assert info["time"] == 4.0


# --- determinism, clones, world state -------------------------------------------------


def test_same_seed_gives_the_same_trajectory_and_another_seed_a_different_one() -> None:
    mission = small_world(checkpoints=(), traffic=Traffic(vehicles=6))
    commands = [Command(1, 22.0), Command(0, 24.0), Command(0, 18.0), Command(1, 20.0)]
    first = trajectory(MissionEnv(mission=mission, seed=7), commands)
    second = trajectory(MissionEnv(mission=mission, seed=7), commands)
    other = trajectory(MissionEnv(mission=mission, seed=8), commands)
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    assert not np.array_equal(first[0], other[0])


def test_clone_continues_exactly_like_the_original_and_independently() -> None:
    env = MissionEnv(mission=small_world(traffic=Traffic(vehicles=6)), seed=1)
    env.step(Command(0, 22.0))
    twin = env.clone()
    moves = [Command(0, 24.0), Command(1, 20.0)]
    assert all(
        np.array_equal(a, b)
        for a, b in zip(trajectory(twin, moves), trajectory(env, moves), strict=True)
    )
    fork = copy.deepcopy(env)
    fork.step(Command(0, 5.0))
    assert fork.world_state().time == env.world_state().time + 1.0
    assert fork.world_state().x != env.world_state().x


def test_world_state_holds_the_automaton_state_and_plain_arrays() -> None:
    env = MissionEnv(mission=small_world(traffic=Traffic(vehicles=4)), seed=2)
    env.step(Command(0, 20.0))
    w = env.world_state()
    automaton = env.automaton
    assert automaton.visited(w.mission_state) == w.visited
    assert len(w.others) == 4
    assert w.others.x.dtype == float and w.others.lane.dtype.kind == "i"
    assert (w.lane, w.target_lane, w.target_speed) == (0, 0, 20.0)


# --- observation and rendering -----------------------------------------------------------


def test_observation_lists_ego_nearest_vehicles_and_progress_and_decodes_back() -> None:
    mission = small_world(traffic=Traffic(vehicles=5))
    env = MissionEnv(mission=mission, seed=4, neighbours=3)
    for _ in range(7):
        obs, _, _, _, _ = env.step(Command(0, 20.0))
    assert obs in env.observation_space and obs.shape == (7 + 6 * 3 + 2 + 1 + 1,)
    w = env.world_state()
    layout = env.observation_type.layout
    back = layout.decode(obs)
    assert (back.x, back.lane, back.time, back.visited) == (w.x, w.lane, w.time, w.visited)
    nearest = np.sort(np.hypot(w.others.x - w.x, w.others.y - w.y))[:3]
    assert np.allclose(np.sort(np.hypot(back.others.x - w.x, back.others.y - w.y)), nearest)


def test_render_draws_the_checkpoint_over_the_road() -> None:
    env = MissionEnv(mission=small_world(checkpoints=(
        Checkpoint("A", lane=0, start=20.0, end=60.0),
    )), seed=0, render_mode="rgb_array")
    image = env.render()
    assert image is not None
    assert image.shape == (150, 600, 3) and image.dtype == np.uint8
    viewer = env.viewer
    col, row = viewer.pixel_of(45.0, 0.0)  # inside A, on lane 0's centre line
    road_col, road_row = viewer.pixel_of(45.0, 8.0)  # same stretch, lane 2
    inside, road = image[row, col].astype(int), image[road_row, road_col].astype(int)
    tint = np.array(CHECKPOINT_COLOR) - road
    assert np.dot(inside - road, tint) > 0.3 * np.dot(tint, tint)  # pulled towards the colour


def test_importing_rtaa_sim_registers_the_env_once() -> None:
    assert rtaa.sim.ENV_ID in gymnasium.registry
    assert gymnasium.registry[ENV_ID].entry_point == "rtaa.sim.env:MissionEnv"
