"""Reachable sets of other vehicles: the formulas; real highway-env traffic stays inside.

The responsibility-aware model (`TRAFFIC_MODELS["rss"]`) is checked against its
numbered assumptions on sampled rollouts of highway-env's own IDM/MOBIL traffic:
the longitudinal bounds over the committed period, lane keepers first and then
every vehicle, and the lateral clause (only a lane changer leaves its lateral
position). ≥ 500 rollouts run under the slow marker, a smaller sample by default.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from shared import SPECS

from rtaa.model.command import Command
from rtaa.model.reachable import (
    TRAFFIC_MODELS,
    ReachableSets,
    TrafficBounds,
    reachable_sets,
    traffic_bounds,
)
from rtaa.model.state import OtherVehicles
from rtaa.sim.env import MissionEnv
from rtaa.sim.world import ROAD_NODES
from rtaa.spec.compile import load_mission

pytestmark = pytest.mark.sim

SHIPPED = [load_mission(p) for p in sorted(SPECS.glob("*.mission"))]


def one_vehicle(x: float, y: float, vx: float) -> OtherVehicles:
    return OtherVehicles.from_rows([(x, y, vx, vx, 0.0, 0)])


def test_braking_bound_stops_at_standstill_instead_of_reversing():
    lane_keeping = TrafficBounds(lateral_control_speed=0.0)
    sets = reachable_sets(one_vehicle(100.0, 0.0, 12.0), [1.0, 4.0], 30.0, lane_keeping)
    # 12 m/s braking at 6 m/s²: 12 − 3 = 9 m after 1 s; stopped after 2 s, at 12 m.
    np.testing.assert_allclose(sets.x_low[:, 0], [109.0, 112.0])
    np.testing.assert_allclose(sets.speed_low[:, 0], [6.0, 0.0])


def test_a_vehicle_that_may_change_lanes_progresses_at_its_course_share():
    # Within one 1 s period the rss model's vehicle at 25 m/s may slow to 19 m/s and
    # steer sideways at s = 4/0.6 m/s: its x-progress is at least √(1 − (s/19)²) of it.
    bounds = TRAFFIC_MODELS["rss"]
    sets = reachable_sets(one_vehicle(100.0, 0.0, 25.0), [1.0], 30.0, bounds, period=1.0)
    share = math.sqrt(1 - (bounds.lateral_control_speed / 19.0) ** 2)
    np.testing.assert_allclose(sets.x_low[0, 0], 100.0 + share * 22.0)
    np.testing.assert_allclose(sets.speed_low[0, 0], share * 19.0)
    np.testing.assert_allclose(sets.x_high[0, 0], 100.0 + 25.0 + 1.5)  # the speed bounds it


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


# --- the responsibility-aware model against highway-env's own traffic -------------------
#
# A rollout is one committed period (one decision period Δ, the `bounded_time` of
# TRAFFIC_MODELS["rss"]) of a world as rtaa spawns it, watched at every frame; each
# of its vehicles is checked against its set from the period's start. The sample mixes
# the four shipped layouts at their traffic and at twice the vehicles, and three scenes:
# the world as spawned, a stopped car in a lane (the vehicles behind it brake at IDM's
# 6 m/s² clip), and a fast vehicle behind a slow one with MOBIL's timer due (it starts
# a lane change at the first frame, as early as MOBIL ever does).

RSS = TRAFFIC_MODELS["rss"]
LATERAL_TOLERANCE = 0.05
"""m: how far a lane-keeping vehicle may drift from where it was (2.5 % of a car's width)."""
SETTLED = LATERAL_TOLERANCE / 2
"""m: a vehicle this near its lane's centre has finished its last lane change."""
PERIODS_PER_EPISODE = 6
ROLLOUTS = 72
"""Rollouts of the default suite (about 7 s); the slow marker runs `SLOW_ROLLOUTS`."""
SLOW_ROLLOUTS = 520


@dataclass(frozen=True)
class Watched:
    """One vehicle over one committed period of one rollout."""

    where: str
    """Layout, episode seed, scene, period and vehicle index: enough to replay it."""
    lane_change: str | None
    """Which lane change it is in: "starting" when its target lane differs from its
    lane at the period's start (at the start or at some frame), "completing" when it
    started one earlier and was still more than `SETTLED` from its new lane's centre
    at the period's start, None when it keeps its lane."""
    outside: dict[str, float]
    """Per bound, the most the vehicle was outside it over the period (m or m/s;
    ≤ 0: inside at every frame)."""
    lateral: float
    """The most it moved sideways from where it was at the period's start, m."""
    braked_at_limit: bool
    """IDM's acceleration clip (−ACC_MAX = −6 m/s²) was applied at some frame."""
    exception: str | None
    """A case the model's docstring leaves out: "crashed" or "reversing" (vx < 0)."""

    @property
    def changing(self) -> bool:
        """It has started a lane change and not finished it."""
        return self.lane_change is not None


def _stopped_car(env: MissionEnv, rng: np.random.Generator) -> None:
    """A stopped car (a plain highway-env `Vehicle`, which never acts) 25–45 m ahead
    of a random traffic vehicle, in its lane."""
    traffic = [v for v in env.road.vehicles if v is not env.vehicle]
    ahead_of = traffic[int(rng.integers(len(traffic)))]
    lane = ahead_of.lane_index[2]
    x = ahead_of.position[0] + rng.uniform(25.0, 45.0)
    env.road.vehicles.append(Vehicle(env.road, [x, lane * env.mission.road.lane_width], 0.0, 0.0))


def _mobil_overtaker(
    env: MissionEnv, rng: np.random.Generator, lane: int | None = None, fast: float = 1.0,
    slow: float = 0.4, gap: float = 20.0,
) -> IDMVehicle:
    """A fast IDM vehicle (`fast` × the speed limit) `gap` m behind a slow one (`slow` ×
    the limit), 80 m ahead of all traffic, with MOBIL's timer due: MOBIL decides at the
    first frame, and the IDM of both lanes brakes it. Random lane and speeds by default
    (as a scene); returns the fast vehicle."""
    road, limit = env.road, env.mission.road.speed_limit
    if lane is None:
        lane = int(rng.integers(env.mission.road.lanes))
        fast, slow, gap = rng.uniform(0.7, 1.0), rng.uniform(0.3, 0.6), rng.uniform(15.0, 35.0)
    y, x = lane * env.mission.road.lane_width, max(v.position[0] for v in road.vehicles) + 80.0
    overtaker = IDMVehicle(road, [x, y], 0.0, fast * limit,
                           target_lane_index=(*ROAD_NODES, lane), target_speed=limit)
    leader = IDMVehicle(road, [x + gap, y], 0.0, slow * limit,
                        target_lane_index=(*ROAD_NODES, lane), target_speed=slow * limit)
    overtaker.timer = IDMVehicle.LANE_CHANGE_DELAY + 1e-6  # due: MOBIL runs once it exceeds it
    road.vehicles += [overtaker, leader]
    return overtaker


SCENES: dict[str, Callable[[MissionEnv, np.random.Generator], object] | None] = {
    "as spawned": None,
    "stopped car": _stopped_car,
    "MOBIL overtaker": _mobil_overtaker,
}


class _Frames:
    """Records every other vehicle after each of highway-env's frames (Road.step)."""

    def __init__(self, env: MissionEnv) -> None:
        self.env = env
        self.rows: list[list[tuple[float, ...]]] = []
        self._step = env.road.step
        env.road.step = self.step

    def step(self, dt: float) -> None:
        self._step(dt)
        self.rows.append([_row(v) for v in self.env.road.vehicles if v is not self.env.vehicle])


def _row(v: Vehicle) -> tuple[float, ...]:
    """x, y, vx, lane, target lane, crashed, applied acceleration of vehicle v."""
    target = getattr(v, "target_lane_index", v.lane_index)
    return (float(v.position[0]), float(v.position[1]), float(v.velocity[0]),
            v.lane_index[2], target[2], float(v.crashed), float(v.action["acceleration"]))


def _watch_period(
    env: MissionEnv, command: Command, frames: _Frames, changed_before: set[int], where: str
) -> tuple[list[Watched], bool]:
    """Step one decision period, checking every other vehicle at every frame against
    its "rss" set; returns them and whether the episode ended."""
    mission = env.mission
    vehicles = [v for v in env.road.vehicles if v is not env.vehicle]
    start = env.world_state().others
    at_start = np.array([_row(v) for v in vehicles])
    frames.rows.clear()
    _, _, terminated, truncated, _ = env.step(command)
    rows = np.array(frames.rows)  # (frames, vehicles, 7); fewer frames if the episode ended
    period, dt = mission.monitor.step, 1 / mission.simulation.frequency
    assert RSS.bounded_time(period) == period
    assert len(rows) * dt <= period + 1e-9
    sets = reachable_sets(start, dt * np.arange(1, len(rows) + 1), mission.road.speed_limit,
                          RSS, period=period)
    x, y, vx, target, crashed, acceleration = (rows[..., i] for i in (0, 1, 2, 4, 5, 6))
    lane0 = start.lane
    centre = lane0 * mission.road.lane_width
    outside = {
        "x below x_low": np.max(sets.x_low - x, axis=0),
        "x above x_high": np.max(x - sets.x_high, axis=0),
        "vx below speed_low": np.max(sets.speed_low - vx, axis=0),
        "vx above speed_high": np.max(vx - sets.speed_high, axis=0),
    }
    started = (at_start[:, 4] != lane0) | np.any(target != lane0, axis=0)
    changed = np.array([id(v) in changed_before for v in vehicles])
    completing = ~started & changed & (np.abs(start.y - centre) > SETTLED)
    changed_before.update(id(v) for v, s in zip(vehicles, started, strict=True) if s)
    crashed_any = (at_start[:, 5] > 0) | np.any(crashed > 0, axis=0)
    reversing = (start.vx < 0) | np.any(vx < 0, axis=0)
    watched = [
        Watched(
            where=f"{where}, vehicle {j}",
            lane_change="starting" if started[j] else "completing" if completing[j] else None,
            outside={name: float(value[j]) for name, value in outside.items()},
            lateral=float(np.max(np.abs(y[:, j] - start.y[j]))),
            braked_at_limit=bool(np.any(acceleration[:, j] <= -IDMVehicle.ACC_MAX)),
            exception="crashed" if crashed_any[j] else "reversing" if reversing[j] else None,
        )
        for j in range(len(vehicles))
    ]
    return watched, terminated or truncated


@functools.cache
def traffic_rollouts(count: int) -> tuple[Watched, ...]:
    """`count` rollouts of highway-env traffic (see above), every vehicle of each."""
    rng = np.random.default_rng(count)
    watched: list[Watched] = []
    rollouts, episode = 0, 0
    while rollouts < count:
        scene = list(SCENES)[episode % len(SCENES)]
        mission = SHIPPED[(episode // len(SCENES)) % len(SHIPPED)]
        dense = (episode // (len(SCENES) * len(SHIPPED))) % 2 == 1
        config = {"vehicles_count": 2 * mission.traffic.vehicles} if dense else None
        seed = 1000 + episode
        env = MissionEnv(mission, seed=seed, config=config)
        add = SCENES[scene]
        if add is not None:
            add(env, rng)
        frames, changed_before = _Frames(env), set[int]()
        for period in range(PERIODS_PER_EPISODE):
            lanes = mission.road.lanes
            lane = int(np.clip(env.vehicle.lane_index[2] + rng.integers(-1, 2), 0, lanes - 1))
            command = Command(lane, float(rng.uniform(15.0, mission.road.speed_limit)))
            traffic = "twice the traffic" if dense else "its traffic"
            where = f"{mission.name} seed {seed} ({traffic}, {scene}), period {period}"
            more, ended = _watch_period(env, command, frames, changed_before, where)
            watched += more
            rollouts += 1
            if ended or rollouts == count:
                break
        episode += 1
    return tuple(watched)


def _worst(vehicles: list[Watched], bound: str) -> str:
    worst = max(vehicles, key=lambda w: w.outside[bound])
    return f"{bound} by {worst.outside[bound]:.3g} at {worst.where}"


def _outside(vehicles: list[Watched]) -> str:
    """The vehicles outside a longitudinal bound, as a failure message (empty: none)."""
    lines = []
    for bound in vehicles[0].outside if vehicles else ():
        out = [w for w in vehicles if w.outside[bound] > 1e-9]
        if out:
            changers = sum(w.changing for w in out)
            lines.append(f"{len(out)} outside ({changers} changing lanes), worst "
                         + _worst(out, bound))
    return "; ".join(lines)


SIZES = [ROLLOUTS, pytest.param(SLOW_ROLLOUTS, marks=pytest.mark.slow)]


@pytest.mark.parametrize("rollouts", SIZES)
def test_lane_keeping_traffic_stays_inside_its_rss_sets_over_the_committed_period(rollouts):
    """Assumption 1 for every vehicle that keeps its lane: braking ≤ 6 m/s² (IDM's
    clip, reached here), acceleration ≤ 3 m/s², position and vx in the set at every
    frame of the period; crashed and reversing vehicles are the documented exceptions."""
    sample = traffic_rollouts(rollouts)
    keeping = [w for w in sample if not w.changing and w.exception is None]
    outside = _outside(keeping)
    if outside:
        pytest.fail(outside)
    assert len(keeping) > 10 * rollouts
    assert sum(w.braked_at_limit for w in keeping) > 0  # a vehicle braked at its limit


@pytest.mark.parametrize("rollouts", SIZES)
def test_every_vehicle_stays_inside_its_rss_longitudinal_sets_over_the_committed_period(rollouts):
    """Assumption 1 for every vehicle, lane changers included (a leader leaving the
    ego's lane is still one the ego must not run into); the documented exceptions
    (crashed, reversing) left out."""
    sample = traffic_rollouts(rollouts)
    vehicles = [w for w in sample if w.exception is None]
    assert sum(w.changing for w in vehicles) > 0
    outside = _outside(vehicles)
    if outside:
        pytest.fail(outside)


@pytest.mark.parametrize("rollouts", SIZES)
def test_only_a_lane_changer_leaves_its_lateral_position_during_the_committed_period(rollouts):
    """Assumption 2: lateral reach 0 except for a vehicle that has started a lane
    change (`Watched.changing`), which is the one responsible for the gap it leaves."""
    sample = [w for w in traffic_rollouts(rollouts) if w.exception is None]
    drifting = [w for w in sample if not w.changing and w.lateral > LATERAL_TOLERANCE]
    assert not drifting, (f"{len(drifting)} lane keepers moved sideways, the most "
                          f"{max(w.lateral for w in drifting):.3g} m at "
                          f"{max(drifting, key=lambda w: w.lateral).where}")
    # Both kinds of lane changer were drawn, among them ones that crossed most of a
    # lane in one period.
    assert sum(w.lane_change == "starting" and w.lateral > 3.0 for w in sample) > 0
    assert sum(w.lane_change == "completing" and w.lateral > 1.0 for w in sample) > 0


def test_a_vehicle_changing_lanes_at_mobils_fastest_stays_inside_its_rss_sets():
    """MOBIL's fastest lane change, braked at IDM's limit: a vehicle at the speed limit
    20 m behind one at 40 % of it, MOBIL's timer due, the lanes beside it free (the
    scene `_mobil_overtaker` draws at random in the sample, here fixed)."""
    mission = load_mission(SPECS / "adjacent_early.mission")
    env = MissionEnv(mission, seed=0)
    overtaker = _mobil_overtaker(env, np.random.default_rng(0), lane=1)
    j = [v for v in env.road.vehicles if v is not env.vehicle].index(overtaker)
    frames = _Frames(env)
    watched, _ = _watch_period(env, Command(mission.start.lane, 22.0), frames, set(), "MOBIL")
    assert frames.rows[0][j][4] != 1  # its target lane changed at the very first frame
    w = watched[j]
    assert w.lane_change == "starting" and w.lateral > 3.0 and w.braked_at_limit
    assert w.exception is None
    outside = _outside([w])
    if outside:
        pytest.fail(outside)
