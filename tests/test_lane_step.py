"""One lane per decision: the world, the CasADi model and the numpy reference agree."""

from __future__ import annotations

import numpy as np
import pytest

from rtaa.model import ModelConfig, VehicleModel
from rtaa.model.command import Command, executable_lane
from rtaa.model.reference import reference_successors
from rtaa.sim.env import MissionEnv
from rtaa.spec.mission import Goal, Mission, Road, StartState


@pytest.mark.parametrize(
    ("target", "current", "expected"), [(3, 0, 1), (0, 3, 2), (2, 2, 2), (-4, 0, 0), (9, 3, 3)]
)
def test_executable_lane_moves_at_most_one_lane_and_stays_on_the_road(target, current, expected):
    assert executable_lane(target, current, lanes=4) == expected


def test_model_and_reference_execute_a_far_lane_one_lane_per_period():
    config = ModelConfig.from_simulation(15, 1.0, lanes=4)
    start = np.array([0.0, 0.0, 0.0, 25.0, 0.0])
    casadi = np.array(VehicleModel(config).successors(4)(start, np.array([3.0, 25.0]))).T
    numpy = reference_successors(start, [3.0, 25.0], 4, config)[0]
    np.testing.assert_allclose(casadi, numpy, rtol=0, atol=1e-9)
    lanes = np.floor(casadi[:, 1] / 4.0 + 0.5)
    assert list(lanes) == [1, 2, 3, 3]  # one lane per decision period, not three at once


@pytest.mark.sim
def test_world_executes_a_far_lane_command_one_lane_at_a_time():
    mission = Mission(
        name="wide",
        road=Road(lanes=4, length=600.0, speed_limit=25.0),
        start=StartState(lane=0, position=10.0, speed=25.0),
        goal=Goal(start=550.0),
    )
    env = MissionEnv(mission=mission, seed=0)
    env.reset(seed=0)
    env.step(Command(3, 25.0))
    assert env.world_state().target_lane == 1
    env.step(Command(3, 25.0))
    assert env.world_state().target_lane == 2
