"""The ground-truth oracle labels commands by holding them in a clone of the real world."""

from __future__ import annotations

import pytest
from highway_env.vehicle.kinematics import Vehicle

from rtaa.model.command import Command
from rtaa.sim.env import MissionEnv
from rtaa.sim.oracle import label_command
from rtaa.spec.compile import check_text
from rtaa.spec.mission import Mission

# The ego alone at 20 m/s in lane 0, 30 m before a restricted band over lanes 2..3;
# the goal is reachable in 30 s only without dawdling (700 m at ≤ 25 m/s needs 28 s).
WORLD = """
mission small {
    road { lanes 4; length 1000 m; speed_limit 25 m/s }
    traffic { vehicles 0 }
    start { lane 0; position 100 m; speed 20 m/s }
    restricted R { lanes 2 .. 3; from 130 m to 400 m }
    goal { from 800 m }
    budget { time 30 s }
    platform { gap >= 5 m; ttc >= 1.5 s; road_margin >= 0.5 m }
    monitor { horizon 4; step 1 s }
}
"""


def _mission() -> Mission:
    result = check_text(WORLD, "small.mission")
    assert result.mission is not None, result.diagnostics
    return result.mission


@pytest.fixture
def env() -> MissionEnv:
    return MissionEnv(_mission(), seed=0)


def test_labels_nominal_lane_keep_admissible(env):
    label = label_command(env, Command(0, 24.0))
    assert label.admissible
    assert label.violation is None
    assert label.successors == label.horizon == 4


def test_labels_restricted_traversal_inadmissible_with_the_region_as_first_violation(env):
    label = label_command(env, Command(2, 24.0))
    assert not label.admissible
    assert label.violation is not None
    assert label.violation.predicate == "restricted R"
    assert label.violation.region == "S_m"
    assert 1 <= label.violation.step <= 4


def test_labels_crawl_inadmissible_once_the_time_budget_cannot_be_met(env):
    label = label_command(env, Command(0, 0.0))
    assert not label.admissible
    assert label.violation is not None
    assert label.violation.region == "S_m"
    assert label.violation.predicate.startswith("feasibility")
    assert label.violation.margin < 0
    # the first two seconds of braking still leave time to make it
    assert label.violation.step >= 2


def test_labels_closing_on_a_stopped_vehicle_inadmissible_as_a_platform_violation(env):
    stopped = Vehicle(
        env.road, env.road.network.get_lane(("start", "end", 0)).position(170, 0), 0, 0
    )
    env.road.vehicles.append(stopped)
    label = label_command(env, Command(0, 24.0))
    assert not label.admissible
    assert label.violation is not None
    assert label.violation.region == "S_p"
    assert label.violation.predicate in ("gap", "ttc", "collision")
    # slowing to a stop well before it keeps the platform safe for the first successor
    assert label_command(env, Command(0, 0.0), horizon=1).admissible


def test_oracle_leaves_the_world_it_labels_untouched(env):
    before = env.world_state()
    label_command(env, Command(2, 24.0))
    label_command(env, Command(0, 0.0))
    after = env.world_state()
    assert (after.time, after.x, after.y, after.speed) == (
        before.time, before.x, before.y, before.speed,
    )  # fmt: skip
    _, _, _, _, info = env.step(Command(0, 24.0))
    assert info["cause"] is None


def test_horizon_one_checks_a_single_successor(env):
    label = label_command(env, Command(0, 0.0), horizon=1)
    assert label.admissible and label.successors == 1 and label.horizon == 1


def test_rejects_a_horizon_below_one(env):
    with pytest.raises(ValueError, match="horizon"):
        label_command(env, Command(0, 24.0), horizon=0)
