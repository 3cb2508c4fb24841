"""The ground-truth oracle labels commands by holding them in a clone of the real world."""

from __future__ import annotations

import pytest
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from rtaa.model.command import Command
from rtaa.sim.env import MissionEnv
from rtaa.sim.oracle import label_command
from rtaa.spec.compile import check_text
from rtaa.spec.mission import Mission

pytestmark = pytest.mark.sim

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
    # so the label of a one-successor horizon, derived from this run, is admissible
    assert label.within(1).admissible and label.within(1).successors == 1
    with pytest.raises(ValueError, match="horizon"):
        label.within(5)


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


# --- who closed the gap: RSS responsibility of S_p violations -----------------------

# Three lanes, no traffic but the vehicles a test places, the shipped specs' S_p limits.
SCENE = """
mission scene {
    road { lanes 3; length 1000 m; speed_limit 25 m/s }
    traffic { vehicles 0 }
    start { lane 0; position 100 m; speed 20 m/s }
    goal { from 900 m }
    platform { gap >= 1.5 m; ttc >= 1.5 s; road_margin >= 0.5 m }
    monitor { horizon 4; step 1 s }
}
"""


def _scene(restricted: str = "") -> MissionEnv:
    text = SCENE.replace("goal {", f"{restricted}\n    goal {{")
    result = check_text(text, "scene.mission")
    assert result.mission is not None, result.diagnostics
    return MissionEnv(result.mission, seed=0)


def _place(env: MissionEnv, lane: int, x: float, speed: float, kind: type = Vehicle) -> Vehicle:
    """Put a vehicle of `kind` (a plain `Vehicle` keeps its lane and speed) on the road."""
    position = env.road.network.get_lane(("start", "end", lane)).position(x, 0)
    vehicle = kind(env.road, position, 0, speed)
    env.road.vehicles.append(vehicle)
    return vehicle


def _cut_in(env: MissionEnv, lane: int, x: float, speed: float, to: int, target: float) -> None:
    """A vehicle at (lane, x) that changes to lane `to` and slows to `target` m/s."""
    vehicle = _place(env, lane, x, speed, ControlledVehicle)
    vehicle.target_lane_index = ("start", "end", to)
    vehicle.target_speed = target


def test_a_faster_follower_closing_in_the_egos_lane_is_responsible_for_the_crash():
    env = _scene()
    _place(env, 2, 300.0, 20.0)  # far away: not the vehicle involved
    _place(env, 0, 85.0, 30.0)  # rear-ends the ego about a second from now
    label = label_command(env, Command(0, 20.0))
    assert not label.admissible and label.violation is not None
    # The gap breaks a frame before the crash (the oracle reads S_p at every frame);
    # how they met (the follower behind) decides.
    assert label.violation.predicate == "gap" and label.violation.step == 1
    assert label.responsible == "other" and label.other == 1
    assert not label.ego_inadmissible and label.others_only


def test_the_ego_changing_lanes_just_in_front_of_a_follower_is_responsible():
    env = _scene()
    _place(env, 1, 94.0, 20.0)  # 6 m behind, one lane to the right
    label = label_command(env, Command(1, 20.0))
    assert label.violation is not None and label.violation.predicate == "gap"
    assert label.responsible == "ego" and label.other == 0
    assert label.ego_inadmissible and label.ego_violation == label.violation
    assert label_command(env, Command(0, 20.0)).admissible  # keeping the lane is fine


def test_the_ego_closing_on_a_slower_leader_is_responsible():
    env = _scene()
    _place(env, 0, 130.0, 10.0)
    label = label_command(env, Command(0, 24.0))
    assert label.violation is not None and label.violation.predicate == "ttc"
    assert label.responsible == "ego" and label.other == 0 and label.ego_inadmissible


def test_a_vehicle_cutting_in_just_in_front_of_the_ego_is_responsible():
    env = _scene()
    _cut_in(env, 1, 115.0, 20.0, to=0, target=16.0)
    label = label_command(env, Command(0, 20.0))
    assert label.violation is not None and label.violation.predicate == "ttc"
    assert label.responsible == "other" and label.other == 0
    assert not label.ego_inadmissible


@pytest.mark.parametrize(("ego_moves", "party"), [(True, "ego"), (False, "other")])
def test_side_by_side_whoever_changed_lanes_is_responsible(ego_moves, party):
    env = _scene()
    if ego_moves:
        _place(env, 1, 98.0, 20.0)
    else:
        _cut_in(env, 1, 98.0, 20.0, to=0, target=20.0)
    label = label_command(env, Command(1 if ego_moves else 0, 20.0))
    # The gap breaks at a frame before they touch (the oracle reads S_p at every frame).
    assert label.violation is not None and label.violation.predicate == "gap"
    assert label.responsible == party and label.other == 0


def test_road_margin_and_mission_violations_are_the_egos():
    env = _scene("restricted R { lanes 1 .. 2; from 110 m to 300 m }")
    label = label_command(env, Command(1, 20.0))
    assert label.violation is not None and label.violation.region == "S_m"
    assert label.responsible is None and label.other is None and label.ego_inadmissible


def test_oracle_looks_past_another_vehicles_violation_for_one_of_the_egos():
    env = _scene("restricted R { lanes 0 .. 0; from 150 m to 300 m }")
    _place(env, 0, 94.0, 20.0)  # tailgates the ego 1 m behind: the follower's gap
    label = label_command(env, Command(0, 20.0))
    assert label.violation is not None and label.violation.predicate == "gap"
    assert label.violation.step == 1 and label.responsible == "other"
    assert label.ego_violation is not None and label.ego_violation.predicate == "restricted R"
    assert label.ego_violation.step == 3 and label.ego_inadmissible
    assert label.ego_finding is not None and label.ego_finding.responsible is None
    shorter = label.within(2)
    assert not shorter.admissible and shorter.others_only and shorter.horizon == 2
    assert label.within(1).violation == label.violation


def test_the_front_vehicle_braking_harder_than_rss_allows_is_responsible():
    # The ego stops dead (its tracking law brakes at ~33 m/s²) before a follower.
    env = _scene()
    _place(env, 0, 80.0, 20.0)
    label = label_command(env, Command(0, 0.0))
    assert label.violation is not None and label.violation.region == "S_p"
    assert label.responsible == "ego" and label.other == 0 and label.ego_inadmissible
    # Slowing within RSS's braking, the follower that closes in is responsible.
    env = _scene()
    _place(env, 0, 88.0, 20.0)
    label = label_command(env, Command(0, 17.0))
    assert label.violation is not None and label.violation.region == "S_p"
    assert label.responsible == "other" and not label.ego_inadmissible
    # A leader that stops dead in front of the ego is responsible for the TTC it leaves.
    env = _scene()
    _cut_in(env, 0, 130.0, 20.0, to=0, target=0.0)
    label = label_command(env, Command(0, 20.0))
    assert label.violation is not None and label.violation.predicate == "ttc"
    assert label.responsible == "other" and label.other == 0
