"""The model's prediction against what highway-env 1.12 actually does, with no traffic.

Tolerance: 1e-9 on x, y (m), heading (rad) and speed (m/s) at every checked
instant. The model repeats highway-env's operations except for the slip angle,
which it takes from the commanded slip without the steering's round trip
(`rtaa.model.tracking`), and the angle-sum formulas for cos/sin(heading + β);
both are exact in real arithmetic, so the error is rounding: measured ≤ 3e-14
(on positions of a few hundred metres).
"""

from __future__ import annotations

import gymnasium
import highway_env  # noqa: F401  (registers highway-v0)
import numpy as np
import pytest
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from hypothesis import given, settings
from hypothesis import strategies as st

from rtaa.model import Command, FuelModel, ModelConfig, VehicleModel, lane_index
from rtaa.spec.mission import VehicleParams

pytestmark = pytest.mark.sim

FUEL = FuelModel.of(VehicleParams())
"""The documented fuel model, as a mission's model has it."""

TOLERANCE = 1e-9
FRAME = 1 / 15


def _straight_road(lanes: int, lane_width: float) -> Road:
    """highway-env's straight road, lane i centred at y = i · lane_width."""
    network = RoadNetwork()
    for lane in range(lanes):
        network.add_lane(
            "0", "1",
            StraightLane(
                [0.0, lane * lane_width], [10000.0, lane * lane_width], width=lane_width,
                line_types=(LineType.CONTINUOUS_LINE, LineType.CONTINUOUS_LINE),
            ),
        )
    return Road(network, np_random=np.random.RandomState(0), record_history=False)


def _ego(road: Road, lane: int, x: float, speed: float, heading: float = 0.0) -> ControlledVehicle:
    position = road.network.get_lane(("0", "1", lane)).position(x, 0.0)
    ego = ControlledVehicle(road, position, heading, speed)
    road.vehicles.append(ego)
    return ego


def _command(ego: ControlledVehicle, command: Command) -> None:
    ego.target_lane_index = ("0", "1", command.target_lane)
    ego.target_speed = command.target_speed


def _state(ego: ControlledVehicle) -> list[float]:
    return [*ego.position, ego.heading, ego.speed]


def _plan(commands: list[Command]) -> np.ndarray:
    return np.array([[c.target_lane, c.target_speed] for c in commands], float).T


def test_prediction_matches_highway_v0_over_8_s_with_lane_and_speed_changes():
    env = gymnasium.make(
        "highway-v0",
        config={
            "vehicles_count": 0, "simulation_frequency": 15, "policy_frequency": 1,
            "initial_lane_id": 1, "duration": 60,
        },
    )
    env.reset(seed=0)
    ego = env.unwrapped.vehicle
    start = np.array([*_state(ego), 0.0])
    commands = [Command(1, 25.0), Command(2, 30.0), Command(2, 30.0), Command(0, 20.0),
                Command(0, 20.0), Command(0, 33.0), Command(3, 33.0), Command(3, 33.0)]
    observed = []
    for command in commands:
        _command(ego, command)
        env.step(1)  # IDLE: the targets we set are kept, controls computed every frame
        observed.append(_state(ego))
    env.close()
    model = VehicleModel(ModelConfig.from_simulation(15, 1.0, fuel=FUEL))
    predicted = np.array(model.rollout(8)(start, _plan(commands))).T[:, :4]
    np.testing.assert_allclose(predicted, observed, rtol=0, atol=TOLERANCE)
    assert observed[-1][1] == pytest.approx(12.0, abs=0.1)  # it did reach lane 3


def test_prediction_matches_controlled_vehicle_on_narrow_lanes_through_every_clip():
    # 5 m/s and three lanes to go saturate the heading reference and the steering;
    # a 45 m/s target drives the speed past MAX_SPEED, where clip_actions limits it.
    lane_width = 3.5
    road = _straight_road(4, lane_width)
    ego = _ego(road, lane=0, x=50.0, speed=5.0)
    commands = [Command(3, 5.0), Command(3, 5.0), Command(3, 45.0), Command(1, 45.0),
                Command(1, 45.0), Command(1, 45.0), Command(2, 45.0), Command(2, 0.0)]
    start = np.array([*_state(ego), 0.0])
    observed, fuel, max_speed, max_steering = [], 0.0, 0.0, 0.0
    for command in commands:
        _command(ego, command)
        for _ in range(15):
            speed = ego.speed
            road.act()
            road.step(FRAME)
            # After step, action holds the controls highway-env applied (clipped).
            fuel += VehicleParams().fuel_rate(speed, ego.action["acceleration"]) * FRAME
            max_speed = max(max_speed, ego.speed)
            max_steering = max(max_steering, abs(ego.action["steering"]))
        observed.append([*_state(ego), fuel])
    model = VehicleModel(ModelConfig(lane_width=lane_width, fuel=FUEL))
    predicted = np.array(model.rollout(8)(start, _plan(commands))).T
    np.testing.assert_allclose(predicted, observed, rtol=0, atol=TOLERANCE)
    assert max_speed > ControlledVehicle.MAX_SPEED
    assert max_steering == pytest.approx(ControlledVehicle.MAX_STEERING_ANGLE)


@settings(max_examples=12)
@given(
    lane=st.integers(0, 3),
    speed=st.floats(0.5, 40),
    heading=st.floats(-0.2, 0.2),
    plan=st.lists(st.tuples(st.integers(0, 3), st.floats(0, 40)), min_size=3, max_size=3),
)
def test_prediction_matches_controlled_vehicle_from_random_states(lane, speed, heading, plan):
    road = _straight_road(4, 4.0)
    ego = _ego(road, lane, x=20.0, speed=speed, heading=heading)
    commands = [Command(*c) for c in plan]
    start = np.array([*_state(ego), 0.0])
    observed = []
    for command in commands:
        _command(ego, command)
        for _ in range(15):
            road.act()
            road.step(FRAME)
        observed.append(_state(ego))
    model = VehicleModel(ModelConfig(fuel=FUEL))
    predicted = np.array(model.rollout(3)(start, _plan(commands))).T[:, :4]
    np.testing.assert_allclose(predicted, observed, rtol=0, atol=TOLERANCE)


@settings(max_examples=25)
@given(
    speed=st.floats(-45, 45),
    heading=st.floats(-3.0, 3.0),
    controls=st.lists(st.tuples(st.floats(-8, 8), st.floats(-1.0, 1.0)), min_size=5, max_size=5),
)
def test_bicycle_frame_matches_vehicle_step_under_given_controls(speed, heading, controls):
    road = _straight_road(4, 4.0)
    vehicle = Vehicle(road, np.array([30.0, 2.0]), heading, speed)
    model = VehicleModel(ModelConfig(fuel=FUEL))
    state = np.array([30.0, 2.0, heading, speed, 0.0])
    for acceleration, steering in controls:
        vehicle.act({"acceleration": acceleration, "steering": steering})
        vehicle.step(FRAME)
        state = np.array(model.bicycle(state, [acceleration, steering])).ravel()
        np.testing.assert_allclose(state[:4], _state(vehicle), rtol=0, atol=TOLERANCE)


def _lane_change(speed: float) -> tuple[int, int, int, int]:
    """Frames until the lane index changes and until |y − target| < 0.1 m: (highway-env, model)."""
    road = _straight_road(4, 4.0)
    ego = _ego(road, lane=1, x=0.0, speed=speed)
    _command(ego, Command(2, speed))
    model = VehicleModel(ModelConfig(fuel=FUEL))
    state, command = np.array([*_state(ego), 0.0]), np.array([2, speed])
    env_index = env_done = model_index = model_done = 0
    for frame in range(1, 120):
        road.act()
        road.step(FRAME)
        state = np.array(model.frame(state, command)[0]).ravel()
        assert lane_index(state[1], 4.0, 4) == ego.lane_index[2]
        env_index = env_index or (frame if ego.lane_index[2] == 2 else 0)
        env_done = env_done or (frame if abs(ego.position[1] - 8.0) < 0.1 else 0)
        model_index = model_index or (frame if lane_index(state[1], 4.0, 4) == 2 else 0)
        model_done = model_done or (frame if abs(state[1] - 8.0) < 0.1 else 0)
    return env_index, env_done, model_index, model_done


@pytest.mark.parametrize("speed", [20.0, 25.0, 30.0])
def test_model_predicts_the_lane_change_frame_by_frame(speed):
    env_index, env_done, model_index, model_done = _lane_change(speed)
    assert (model_index, model_done) == (env_index, env_done)
    assert 0 < env_index < env_done


@pytest.mark.parametrize("speed", [7.0, 20.0, 25.0, 30.0])
def test_lane_index_changes_no_sooner_than_documented_lane_change_time(speed):
    env_index, _done, _model_index, _model_done = _lane_change(speed)
    assert env_index * FRAME >= VehicleParams().lane_change_time
