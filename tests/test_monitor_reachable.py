"""Reachable sets of other vehicles: the formulas; real highway-env traffic stays inside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtaa.model.command import Command
from rtaa.model.reachable import ReachableSets, TrafficBounds, reachable_sets, traffic_bounds
from rtaa.model.state import OtherVehicles
from rtaa.sim.env import MissionEnv
from rtaa.spec.compile import load_mission

SPECS = Path(__file__).resolve().parents[1] / "specs"


def one_vehicle(x: float, y: float, vx: float) -> OtherVehicles:
    return OtherVehicles.from_rows([(x, y, vx, vx, 0.0, 0)])


def test_braking_bound_stops_at_standstill_instead_of_reversing():
    sets = reachable_sets(one_vehicle(100.0, 0.0, 12.0), [1.0, 4.0], speed_limit=30.0)
    # 12 m/s braking at 6 m/s²: 12 − 3 = 9 m after 1 s; stopped after 2 s, at 12 m.
    np.testing.assert_allclose(sets.x_low[:, 0], [109.0, 112.0])
    np.testing.assert_allclose(sets.speed_low[:, 0], [6.0, 0.0])


def test_acceleration_bound_is_capped_at_the_speed_limit():
    sets = reachable_sets(one_vehicle(0.0, 0.0, 24.0), [1.0, 4.0], speed_limit=30.0)
    # 24 m/s at 3 m/s²: 25.5 m after 1 s; the limit (30 m/s) is reached at 2 s.
    np.testing.assert_allclose(sets.x_high[:, 0], [25.5, 30.0 * 4.0 - 36.0 / 6.0])
    np.testing.assert_allclose(sets.speed_high[:, 0], [27.0, 30.0])


def test_a_vehicle_above_the_limit_may_keep_its_speed_but_not_gain():
    sets = reachable_sets(one_vehicle(0.0, 0.0, 35.0), [2.0], speed_limit=30.0)
    assert sets.x_high[0, 0] == pytest.approx(70.0)
    assert sets.speed_high[0, 0] == pytest.approx(35.0)


def test_lateral_reach_grows_by_the_lateral_speed_from_its_offset():
    bounds = TrafficBounds(lateral_speed=4.0, lateral_offset=1.0)
    sets = reachable_sets(one_vehicle(0.0, 8.0, 20.0), [1.0, 2.0], 30.0, bounds)
    np.testing.assert_allclose(sets.y_low[:, 0], [3.0, -1.0])
    np.testing.assert_allclose(sets.y_high[:, 0], [13.0, 17.0])


def test_exact_sets_are_the_vehicles_themselves():
    rows = [(10.0, 4.0, 20.0, 21.0, 0.0, 1), (-5.0, 0.0, 0.0, 0.0, 0.0, 0)]
    others = OtherVehicles.from_rows(rows)
    sets = ReachableSets.exact(others)
    assert len(sets) == 1
    np.testing.assert_array_equal(sets.x_low, sets.x_high)
    np.testing.assert_array_equal(sets.x_low[0], others.x)
    np.testing.assert_array_equal(sets.speed_low[0], others.vx)


def test_rejects_negative_or_infinite_bounds():
    with pytest.raises(ValueError, match="max_braking"):
        TrafficBounds(max_braking=-1.0)
    with pytest.raises(ValueError, match="lateral_speed"):
        TrafficBounds(lateral_speed=float("inf"))


def test_nominal_model_is_constant_velocity_in_the_lane():
    sets = reachable_sets(
        one_vehicle(50.0, 4.0, 20.0), [1.0, 3.0], 30.0, traffic_bounds("nominal")
    )
    np.testing.assert_array_equal(sets.x_low, sets.x_high)
    np.testing.assert_allclose(sets.x_low[:, 0], [70.0, 110.0])
    np.testing.assert_array_equal(sets.y_low[:, 0], [4.0, 4.0])
    np.testing.assert_array_equal(sets.speed_low, sets.speed_high)


def test_unknown_traffic_model_names_the_known_ones():
    with pytest.raises(KeyError, match="highway-env, nominal"):
        traffic_bounds("aggressive")


def test_highway_env_traffic_stays_inside_its_reachable_sets_for_eight_periods():
    """Real IDM/MOBIL vehicles of a shipped world, watched for H = 8 decisions from
    several instants: every non-crashed vehicle's position and speed stay in the box."""
    mission = load_mission(SPECS / "adjacent_early.mission")
    env = MissionEnv(mission, seed=3)
    period, limit, horizon = mission.monitor.step, mission.road.speed_limit, 8
    ego_lane = mission.start.lane
    checked = 0
    for window in range(3):
        start = env.world_state()
        sets = reachable_sets(start.others, period * np.arange(1, horizon + 1), limit)
        for k in range(horizon):
            # The ego drifts between lanes so that traffic reacts to it.
            lane = ego_lane + (1 if (window + k) % 4 == 0 else 0)
            _, _, terminated, truncated, _ = env.step(Command(lane, 22.0))
            if terminated or truncated:
                break  # the world stopped mid-period: not a whole period to compare
            now = env.world_state().others
            crashed = np.array([v.crashed for v in env.road.vehicles if v is not env.vehicle])
            ok = ~crashed
            assert np.all(now.x[ok] >= sets.x_low[k, ok] - 1e-9)
            assert np.all(now.x[ok] <= sets.x_high[k, ok] + 1e-9)
            assert np.all(now.y[ok] >= sets.y_low[k, ok] - 1e-9)
            assert np.all(now.y[ok] <= sets.y_high[k, ok] + 1e-9)
            assert np.all(now.vx[ok] >= sets.speed_low[k, ok] - 1e-9)
            assert np.all(now.vx[ok] <= sets.speed_high[k, ok] + 1e-9)
            checked += int(ok.sum())
        if terminated or truncated:
            break
    assert checked > 100
